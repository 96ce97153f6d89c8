# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Flight on three rotors after the complete loss of one (docs/FAULTS.md, "three rotors").

After Mueller and D'Andrea ("Stability and control of a quadrocopter despite the complete loss
of one, two, or three propellers", ICRA 2014): the vehicle gives up yaw and spins at a constant
rate about an axis fixed in the body (the *relaxed hover*); the thrust direction is controlled
as a reduced attitude, the world direction asked for seen in the body, ``n``, by an LQR about
that periodic solution, which is an equilibrium of the body-frame dynamics.

Designed once per vehicle in numpy (:func:`design`, at configuration time), flown by the
compiled :func:`spin_speeds`:

- :func:`relaxed_hover`: the body rates ``(p, q, r)``, the thrust of the rotor opposite the
  lost one and the pair's thrusts at which the torques balance the gyroscopic ``w x Jw`` and the
  body's damping at the spin rate ``r``, with the pair's thrusts equal (the free choice of the
  paper's ratio) and the thrust along the spin axis equal to the weight;
- the *spin-up family*: for a rate ``r`` short of the set one, the same spin axis in the body
  and the same total thrust, with the opposite rotor's thrust and the pair's difference that
  balance roll and pitch at ``r`` (the gyroscopic torque grows as ``r^2``, so does the opposite
  rotor's thrust). Below the set rate the pair's yaw torque exceeds the opposite rotor's and
  spins the vehicle up along the family; above it the opposite rotor's brakes it. At ``r = 0``
  the opposite rotor is off: the vehicle flies as a bicopter on the pair while it spins up, the
  one state the fault observer's 20-60 ms leave it in that it can be entered from;
- the LQR: the family linearised at a schedule of rates (states: the deviations of ``p, q, r``,
  of ``n_x, n_y`` and of the two inputs the believed motor lag has not yet delivered; inputs:
  the opposite rotor's thrust and the pair's difference, the total thrust fixed by the position
  stage), discretised at the control period and solved by the doubling algorithm of the
  discrete Riccati equation; the update interpolates the gains in the measured spin rate.
"""
from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from anfitsmc_ros.core.controllers.command_filter import matrix_exponential
from anfitsmc_ros.core.jit import kernel
from anfitsmc_ros.core.mixer import mixing_matrix
from anfitsmc_ros.core.vehicle import VehicleParams

#: Rates of the spin-up family the gains are designed at, 0 to the set rate evenly.
SCHEDULE_POINTS = 9
#: LQR states: p, q, r (rad/s), n_x, n_y (-), the opposite rotor's thrust and the pair's
#: difference not yet delivered through the motor lag (N).
SPIN_STATES = 7
#: LQR inputs: the opposite rotor's thrust and the pair's difference (N).
SPIN_INPUTS = 2
#: LQR weights: the thrust direction first (it is what the position needs), the rates lightly
#: (they carry the nutation the direction's control excites), the spin rate so that the set
#: rate holds against the yaw torques the direction's control makes; per N^2 of input.
WEIGHT_DIRECTION = 100.0
WEIGHT_RATES = 0.02
WEIGHT_SPIN = 0.05
WEIGHT_INPUT = 0.02
#: The schedule's first point (no spin) is linearised at this share of the set rate: without
#: spin the axis across the pair is uncontrollable, and in the X frame the LQR would reach it
#: through the body's anisotropic damping with gains that tip the vehicle over in 50 ms.
LEAST_DESIGN_SHARE = 0.0625


@dataclasses.dataclass(frozen=True)
class RelaxedHover:
    """The relaxed hover with rotor ``motor`` lost, in the body frame (FLU)."""

    motor: int                      # the lost rotor, 0..3
    opposite: int                   # the rotor across from it
    pair: tuple[int, int]           # the two beside it, (a, b): the difference is b - a
    rates_radps: np.ndarray         # (3,) body rates p, q, r
    axis: np.ndarray                # (3,) world up seen in the body (the spin axis), unit
    opposite_thrust_n: float
    pair_difference_n: float        # b's thrust minus a's (0: the free choice)
    total_thrust_n: float


@dataclasses.dataclass(frozen=True)
class SpinDesign:
    """The spin-up family and its LQR gains for one lost rotor (:func:`design`)."""

    hover: RelaxedHover
    spin_rate_radps: float                  # signed: the direction the pair's torque spins
    opposite_thrust_n: np.ndarray           # (SCHEDULE_POINTS,) along the family
    pair_difference_n: np.ndarray           # (SCHEDULE_POINTS,)
    gains: np.ndarray                       # (SCHEDULE_POINTS, SPIN_INPUTS, SPIN_STATES)
    closed_loop_radius: np.ndarray          # (SCHEDULE_POINTS,) largest |eigenvalue|
    continuous_a: np.ndarray                # (SCHEDULE_POINTS, 7, 7) the linearisations
    continuous_b: np.ndarray                # (SCHEDULE_POINTS, 7, 2)


def rotor_roles(vehicle: VehicleParams, motor: int) -> tuple[int, int, int]:
    """Return ``(opposite, a, b)`` of lost rotor ``motor``: ``b`` is 90 degrees on (CCW)."""
    mixing = mixing_matrix(vehicle)
    x, y = -mixing[2] / mixing[0], mixing[1] / mixing[0]
    arm = math.hypot(x[motor], y[motor])
    cx, cy = x[motor] / arm, y[motor] / arm
    opposite, a, b = -1, -1, -1
    for i in range(4):
        if i == motor:
            continue
        if cx * x[i] + cy * y[i] < -0.5 * arm:
            opposite = i
        elif -cy * x[i] + cx * y[i] < 0.0:
            a = i
        else:
            b = i
    return opposite, a, b


def _torque_per_thrust(vehicle: VehicleParams) -> np.ndarray:
    """Return the body torque (3 x 4: roll, pitch, yaw; N m) of 1 N of each rotor's thrust."""
    return mixing_matrix(vehicle)[1:] / vehicle.thrust_coeff_n_s2


def _thrusts(total_n: float, opposite_n: float, difference_n: float,
             roles: tuple[int, int, int]) -> np.ndarray:
    opposite, a, b = roles
    f = np.zeros(4)
    f[opposite] = opposite_n
    f[a] = 0.5 * (total_n - opposite_n - difference_n)
    f[b] = 0.5 * (total_n - opposite_n + difference_n)
    return f


def _rates_derivative(vehicle: VehicleParams, rates: np.ndarray, thrusts_n: np.ndarray,
                      torque_per_thrust: np.ndarray) -> np.ndarray:
    """Return ``J dw/dt`` of Euler's equations with the body's damping (the believed model)."""
    inertia = np.asarray(vehicle.inertia_kgm2)
    damping = np.asarray(vehicle.drag_angular_nm_s_per_rad)
    return (torque_per_thrust @ thrusts_n - np.cross(rates, inertia * rates)
            - damping * rates)


def relaxed_hover(vehicle: VehicleParams, motor: int, spin_rate_radps: float) -> RelaxedHover:
    """Solve the relaxed hover with rotor ``motor`` lost at yaw rate ``spin_rate_radps`` (signed).

    Unknowns ``p, q``, the opposite rotor's thrust and the total; the pair's difference is 0.
    Equations: the three torque balances (constant rates) and the thrust along the spin axis
    equal to the weight. Newton's method from the hover; ValueError if it does not converge.
    """
    roles = rotor_roles(vehicle, motor)
    torque_per_thrust = _torque_per_thrust(vehicle)
    weight_n = vehicle.mass_kg * vehicle.gravity_mps2
    r = float(spin_rate_radps)

    def residual(z: np.ndarray) -> np.ndarray:
        p, q, opposite_n, total_n = z
        rates = np.array([p, q, r])
        balance = _rates_derivative(vehicle, rates, _thrusts(total_n, opposite_n, 0.0, roles),
                                    torque_per_thrust)
        return np.append(balance, total_n * abs(r) / np.linalg.norm(rates) - weight_n)

    z = np.array([0.0, 0.0, 0.5 * weight_n, weight_n])
    for _ in range(60):
        value = residual(z)
        if np.max(np.abs(value)) < 1e-12 * weight_n:
            break
        jacobian = np.empty((4, 4))
        for j in range(4):
            step = 1e-7 * max(1.0, abs(z[j]))
            shifted = z.copy()
            shifted[j] += step
            jacobian[:, j] = (residual(shifted) - value) / step
        z = z - np.linalg.solve(jacobian, value)
    else:
        raise ValueError(f'no relaxed hover with rotor {motor + 1} lost at {r:g} rad/s')
    p, q, opposite_n, total_n = z
    rates = np.array([p, q, r])
    return RelaxedHover(motor, roles[0], roles[1:], rates,
                        rates * math.copysign(1.0, r) / np.linalg.norm(rates),
                        float(opposite_n), 0.0, float(total_n))


def discrete_lqr(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Return the gain ``K`` of ``u = -K x`` minimising ``sum x'Qx + u'Ru``, ``x+ = Ax + Bu``.

    The structure-preserving doubling algorithm of the discrete Riccati equation (quadratic
    convergence; no scipy in the runtime dependencies). ValueError if it does not converge.
    """
    n = a.shape[0]
    a_k, g_k, h_k = a.copy(), b @ np.linalg.solve(r, b.T), q.copy()
    for _ in range(100):
        w = np.linalg.inv(np.eye(n) + g_k @ h_k)
        a_next = a_k @ w @ a_k
        g_next = g_k + a_k @ w @ g_k @ a_k.T
        h_next = h_k + a_k.T @ h_k @ w @ a_k
        done = np.max(np.abs(h_next - h_k)) <= 1e-12 * max(1.0, np.max(np.abs(h_next)))
        a_k, g_k, h_k = a_next, g_next, h_next
        if done:
            break
    else:
        raise ValueError('the discrete Riccati equation did not converge')
    return np.linalg.solve(r + b.T @ h_k @ b, b.T @ h_k @ a)


def _linearise(vehicle: VehicleParams, hover: RelaxedHover, rates: np.ndarray,
               inputs: np.ndarray, motor_time_constant_s: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """Linearise the reduced attitude about ``rates``, ``hover.axis`` and ``inputs``.

    Central differences; the believed motor lag adds two states (none: the inputs act at once).
    """
    roles = (hover.opposite,) + hover.pair
    torque_per_thrust = _torque_per_thrust(vehicle)
    inertia = np.asarray(vehicle.inertia_kgm2)

    def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        w = x[:3]
        n = np.array([x[3], x[4], math.sqrt(max(1.0 - x[3] ** 2 - x[4] ** 2, 0.0))])
        thrusts = _thrusts(hover.total_thrust_n, u[0], u[1], roles)
        # n is fixed in the world: seen in the body it turns as -w x n.
        return np.concatenate([_rates_derivative(vehicle, w, thrusts, torque_per_thrust)
                               / inertia, -np.cross(w, n)[:2]])

    x0 = np.concatenate([rates, hover.axis[:2]])
    a, b = np.zeros((5, 5)), np.zeros((5, 2))
    h = 1e-6
    for j in range(5):
        dx = np.zeros(5)
        dx[j] = h
        a[:, j] = (f(x0 + dx, inputs) - f(x0 - dx, inputs)) / (2.0 * h)
    for j in range(2):
        du = np.zeros(2)
        du[j] = h
        b[:, j] = (f(x0, inputs + du) - f(x0, inputs - du)) / (2.0 * h)
    a_full, b_full = np.zeros((7, 7)), np.zeros((7, 2))
    a_full[:5, :5] = a
    if motor_time_constant_s > 0.0:
        # The inputs in effect lag the commands: x+ of the two last states, B from the command.
        a_full[:5, 5:] = b
        a_full[5:, 5:] = -np.eye(2) / motor_time_constant_s
        b_full[5:] = np.eye(2) / motor_time_constant_s
    else:
        a_full[5:, 5:] = -np.eye(2)     # unused states, decoupled and stable
        b_full[:5] = b
    return a_full, b_full


@functools.lru_cache(maxsize=32)
def design(vehicle: VehicleParams, motor: int, spin_rate_radps: float,
           motor_time_constant_s: float, period_s: float) -> SpinDesign:
    """Design the spin-up family and the LQR schedule of lost rotor ``motor``.

    Cached: a campaign builds one controller per flight, all with the same believed model.
    """
    yaw_sign = math.copysign(1.0, mixing_matrix(vehicle)[3, motor])
    # The pair beside the lost rotor turns the other way: its yaw torque, unbalanced while the
    # opposite rotor is low, spins the vehicle against the lost rotor's sense.
    signed = -yaw_sign * abs(float(spin_rate_radps))
    hover = relaxed_hover(vehicle, motor, signed)
    top_n = vehicle.thrust_coeff_n_s2 * vehicle.motor_speed_max_radps ** 2
    pair_n = hover.total_thrust_n - hover.opposite_thrust_n
    if hover.opposite_thrust_n > top_n or pair_n > 2.0 * top_n:
        raise ValueError(f'allocation.fault_spin_rate_radps = {spin_rate_radps:g}: the relaxed '
                         f'hover with rotor {motor + 1} lost needs more thrust than the rotors '
                         f'have ({hover.opposite_thrust_n:.1f} N of {top_n:.1f} N opposite)')
    roles = (hover.opposite,) + hover.pair
    torque_per_thrust = _torque_per_thrust(vehicle)
    rate_share = hover.rates_radps / signed
    points = SCHEDULE_POINTS
    opposite_n, difference_n = np.zeros(points), np.zeros(points)
    gains = np.zeros((points, SPIN_INPUTS, SPIN_STATES))
    radius = np.zeros(points)
    a_all = np.zeros((points, SPIN_STATES, SPIN_STATES))
    b_all = np.zeros((points, SPIN_STATES, SPIN_INPUTS))
    q = np.diag([WEIGHT_RATES, WEIGHT_RATES, WEIGHT_SPIN, WEIGHT_DIRECTION, WEIGHT_DIRECTION,
                 0.0, 0.0])
    r = WEIGHT_INPUT * np.eye(SPIN_INPUTS)
    for k in range(points):
        rates = rate_share * signed * k / (points - 1)

        def roll_pitch(u: np.ndarray) -> np.ndarray:
            thrusts = _thrusts(hover.total_thrust_n, u[0], u[1], roles)
            return _rates_derivative(vehicle, rates, thrusts, torque_per_thrust)[:2]

        # Roll and pitch balance are linear in the two inputs.
        base = roll_pitch(np.zeros(2))
        columns = np.column_stack([roll_pitch(np.eye(2)[j]) - base for j in range(2)])
        inputs = -np.linalg.solve(columns, base)
        opposite_n[k], difference_n[k] = inputs
        design_share = max(k / (points - 1), LEAST_DESIGN_SHARE)
        a, b = _linearise(vehicle, hover, rate_share * signed * design_share, inputs,
                          motor_time_constant_s)
        a_all[k], b_all[k] = a, b
        block = np.zeros((SPIN_STATES + SPIN_INPUTS, SPIN_STATES + SPIN_INPUTS))
        block[:SPIN_STATES, :SPIN_STATES] = a * period_s
        block[:SPIN_STATES, SPIN_STATES:] = b * period_s
        exponential = matrix_exponential(block)
        a_d = exponential[:SPIN_STATES, :SPIN_STATES]
        b_d = exponential[:SPIN_STATES, SPIN_STATES:]
        gains[k] = discrete_lqr(a_d, b_d, q, r)
        radius[k] = np.max(np.abs(np.linalg.eigvals(a_d - b_d @ gains[k])))
    return SpinDesign(hover, signed, opposite_n, difference_n, gains, radius, a_all, b_all)


def fill(f: np.void, vehicle: VehicleParams, spin_rate_radps: float,
         motor_time_constant_s: float, period_s: float) -> None:
    """Write the designs of every rotor into the ``spin_*`` settings of a fault record."""
    for motor in range(4):
        d = design(vehicle, motor, float(spin_rate_radps), float(motor_time_constant_s),
                   float(period_s))
        f['spin_signed_rate_radps'][motor] = d.spin_rate_radps
        f['spin_rate_share'][motor] = d.hover.rates_radps / d.spin_rate_radps
        f['spin_axis'][motor] = d.hover.axis
        f['spin_opposite_n'][motor] = d.opposite_thrust_n
        f['spin_difference_n'][motor] = d.pair_difference_n
        f['spin_gain'][motor] = d.gains
        f['spin_roles'][motor] = (d.hover.opposite,) + d.hover.pair
    f['spin_lag_decay'] = (math.exp(-period_s / motor_time_constant_s)
                           if motor_time_constant_s > 0.0 else 0.0)
    f['thrust_max_n'] = vehicle.thrust_coeff_n_s2 * vehicle.motor_speed_max_radps ** 2


@kernel
def spin_speeds(f, state: np.void, accel: np.ndarray, w2: np.ndarray) -> None:
    """Write into ``w2`` the squared speeds of the flight on three rotors (the lost one at 0).

    ``accel`` (3) is the position stage's acceleration (without g): its direction with g is
    the thrust direction asked for (tilt limited, never inverted), its size the thrust.
    """
    m = f.motor
    g = f.gravity_mps2
    ux, uy, uz = accel[0], accel[1], accel[2] + g
    if uz < f.vertical_floor_mps2:
        uz = f.vertical_floor_mps2
    horizontal = math.sqrt(ux * ux + uy * uy)
    limit = uz * math.tan(f.tilt_max_rad)
    if horizontal > limit:
        ux, uy = ux * limit / horizontal, uy * limit / horizontal
    norm = math.sqrt(ux * ux + uy * uy + uz * uz)
    nx, ny, nz = ux / norm, uy / norm, uz / norm
    # The direction asked for seen in the body, R^T n.
    quat, rates = state.quaternion_wxyz, state.body_rates_radps
    qw, qx, qy, qz = quat[0], quat[1], quat[2], quat[3]
    body_x = ((1.0 - 2.0 * (qy * qy + qz * qz)) * nx + 2.0 * (qx * qy + qw * qz) * ny
              + 2.0 * (qx * qz - qw * qy) * nz)
    body_y = (2.0 * (qx * qy - qw * qz) * nx + (1.0 - 2.0 * (qx * qx + qz * qz)) * ny
              + 2.0 * (qy * qz + qw * qx) * nz)
    axis = f.spin_axis[m]
    # The spin axis carries the thrust on average: its share of the thrust is axis_z.
    total_n = f.mass_kg * norm / axis[2]
    # Where on the spin-up family the vehicle is: its spin rate's share of the set one.
    spin = f.spin_signed_rate_radps[m]
    share = _clip(rates[2] / spin, 0.0, 1.0)
    position = share * (SCHEDULE_POINTS - 1)
    k = int(position)
    if k > SCHEDULE_POINTS - 2:
        k = SCHEDULE_POINTS - 2
    t = position - k
    # Below the set rate the family's own rate is the measured one (no spin error: the
    # family spins itself up); at it the set rate.
    r_ref = rates[2] if share < 1.0 else spin
    error = np.empty(SPIN_STATES)
    for j in range(3):
        error[j] = rates[j] - f.spin_rate_share[m, j] * r_ref
    error[3] = body_x - axis[0]
    error[4] = body_y - axis[1]
    feedforward = np.empty(SPIN_INPUTS)
    feedforward[0] = (1.0 - t) * f.spin_opposite_n[m, k] + t * f.spin_opposite_n[m, k + 1]
    feedforward[1] = (1.0 - t) * f.spin_difference_n[m, k] + t * f.spin_difference_n[m, k + 1]
    if f.spin_entered == 0:
        # The inputs in effect start at the family's: the law's last ones are not on it.
        f.spin_entered = 1
        for i in range(SPIN_INPUTS):
            f.spin_lagged_n[i] = feedforward[i]
    for i in range(SPIN_INPUTS):
        error[5 + i] = f.spin_lagged_n[i] - feedforward[i]
    command = np.empty(SPIN_INPUTS)
    for i in range(SPIN_INPUTS):
        value = feedforward[i]
        for j in range(SPIN_STATES):
            gain = (1.0 - t) * f.spin_gain[m, k, i, j] + t * f.spin_gain[m, k + 1, i, j]
            value -= gain * error[j]
        command[i] = value
    top = f.thrust_max_n
    opposite_n = _clip(command[0], 0.0, top)
    pair_n = total_n - opposite_n
    difference_n = _clip(command[1], -top, top)
    low_n = _clip(0.5 * (pair_n - difference_n), 0.0, top)
    high_n = _clip(0.5 * (pair_n + difference_n), 0.0, top)
    # What the motors will deliver, through the believed lag, of what they are sent.
    delivered_opposite = opposite_n
    delivered_difference = high_n - low_n
    decay = f.spin_lag_decay
    f.spin_lagged_n[0] = delivered_opposite + (f.spin_lagged_n[0] - delivered_opposite) * decay
    f.spin_lagged_n[1] = (delivered_difference
                          + (f.spin_lagged_n[1] - delivered_difference) * decay)
    c = f.thrust_coeff
    roles = f.spin_roles[m]
    w2[m] = 0.0
    w2[roles[0]] = opposite_n / c
    w2[roles[1]] = low_n / c
    w2[roles[2]] = high_n / c


@kernel
def _clip(value: float, low: float, high: float) -> float:
    return low if value < low else (high if value > high else value)
