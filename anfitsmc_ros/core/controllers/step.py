# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""One control update of any of the four laws, compiled (core.jit): :func:`controller_step`.

``ControllerBase.update`` calls it, and so can a compiled closed loop (numba calling numba)::

    status = controller_step(*controller.kernel_args(), t_s, state, reference, step_s,
                             out_row, out_quat)

``kernel_args()`` is ``(law, axis_gains, constants, filter_coefficients, integral, k_hat,
sigma_hat, filters, counters, history, observer)``: the law code (laws.ANFITSMC ...), the
(6, GAIN_COLUMNS) gain table, the CONSTANT_NAMES vector (``layout``), the command filters'
(2, 9) coefficient rows, and the states the kernel mutates in place: the error integrals (6),
the estimates (6, 6; zeros for a law that does not adapt), the two filters (2, 4: roll,
pitch), ``counters`` (int64, COUNTERS_SIZE: steps held, the history's fill and next row,
whether the observer has a sample), ``history`` (rows, 4: a ring of the last inputs sent) and
``observer`` (OBSERVER_ROWS, 6), which ``prediction`` flies the odometry forward with when
``odometry_delay_s`` > 0.
``state`` (13) is position, velocity (world, as odometry carries it), quaternion wxyz, body
rates; ``reference`` (12) is position, velocity, acceleration, yaw, yaw rate, yaw acceleration;
``step_s`` the time since the last update (the period for a first update). It writes the
internals row of ``core.internals.pack(t_s, reference, command)`` into ``out_row`` and the
attitude command into ``out_quat`` (4); it returns :data:`OK` or the status of a refusal, and
then no state has changed (it computes into scratch and commits only on success).
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.controllers import laws
from anfitsmc_ros.core.controllers.allocation import allocate, limit_torques
from anfitsmc_ros.core.controllers.command_filter import filter_step
from anfitsmc_ros.core.controllers.layout import (CONSTANT_NAMES, COUNTERS_SIZE, C_DELAY, C_EPS,
                                                  C_GRAVITY, C_GYRO_PITCH, C_GYRO_ROLL,
                                                  C_GYRO_YAW, C_HEADING_LEAD, C_MASS, C_MAX_STEP,
                                                  C_PERIOD, C_PER_CHANNEL, C_ROBUST,
                                                  C_ROTOR_AZIMUTH, C_ROTOR_C, C_ROTOR_D,
                                                  C_ROTOR_K, C_SCALE_PITCH, C_SCALE_ROLL,
                                                  C_SCALE_YAW, C_THRUST_MAX, C_THRUST_MIN,
                                                  C_TILT_MAX, C_VERTICAL_FLOOR, C_W2_MAX,
                                                  C_W2_MIN, N_HELD)
from anfitsmc_ros.core.controllers.prediction import (OBSERVER_ROWS, delay_periods,
                                                      observe_bias, predict_state, remember)
from anfitsmc_ros.core.frames import (euler_of_quat, euler_rates_of_body_rates, quat_of_euler,
                                      wrap_angle)
from anfitsmc_ros.core.internals import INTERNALS_LAYOUT, INTERNALS_SIZE
from anfitsmc_ros.core.jit import kernel

#: Return codes of :func:`controller_step`. Every one but OK leaves the states untouched.
OK = 0
STEP_INVALID = 1            # step_s is not a finite number > 0
STATE_NONFINITE = 2         # the state holds NaN or Inf
REFERENCE_NONFINITE = 3     # the reference holds NaN or Inf
LAW_NONFINITE = 4           # an output or surface of the law is NaN or Inf
POWER_OVERFLOW = laws.POWER_OVERFLOW                # a power of finite numbers overflows
POWER_ZERO_DIVISION = laws.POWER_ZERO_DIVISION      # 0 to a negative power
STATES_OVERFLOW = 7         # the integrated states are not finite
FILTER_STEP_UNKNOWN = 8     # no filter coefficients for step_s (CommandFilter.prepare)

#: Offsets of the internals fields (core.internals.INTERNALS_LAYOUT), compile-time constants.
_OFFSETS = {}
_offset = 0
for _name, _size in INTERNALS_LAYOUT:
    _OFFSETS[_name] = _offset
    _offset += _size
O_STAMP = _OFFSETS['stamp_s']
O_POSITION_DESIRED = _OFFSETS['position_desired_m']
O_VELOCITY_DESIRED = _OFFSETS['velocity_desired_mps']
O_POSITION = _OFFSETS['position_m']
O_EULER_DESIRED = _OFFSETS['euler_desired_rad']
O_EULER = _OFFSETS['euler_rad']
O_VIRTUAL = _OFFSETS['virtual_accel_mps2']
O_SURFACE = _OFFSETS['surface']
O_K_HAT = _OFFSETS['k_hat']
O_SIGMA_HAT = _OFFSETS['sigma_hat']
O_SATURATED = _OFFSETS['saturated']
O_INPUTS = _OFFSETS['inputs']


@kernel
def _axis(law: int, g: np.ndarray, i: int, e: float, de: float, dd_ref: float, rate: float,
          integral: np.ndarray, k_hat: np.ndarray, sigma_hat: np.ndarray, eps: float
          ) -> tuple[float, float, float, int]:
    """Return (a, s, tanh(s/b) or 0, status) of channel ``i`` under law ``law``."""
    if law == laws.ANFITSMC:
        return laws.anfitsmc_axis(g, i, e, de, dd_ref, rate, integral[i], k_hat[i],
                                  sigma_hat[i], eps)
    if law == laws.TSMC:
        a, s, status = laws.tsmc_axis(g, i, e, de, dd_ref, rate, eps)
        return a, s, 0.0, status
    if law == laws.FTSMC:
        a, s, status = laws.ftsmc_axis(g, i, e, de, dd_ref, rate, eps)
        return a, s, 0.0, status
    return laws.pid_axis(g, i, e, de, dd_ref, rate, integral[i]), 0.0, 0.0, 0


@kernel
def law_step(law: int, g: np.ndarray, c: np.ndarray, filter_coefficients: np.ndarray,
             integral: np.ndarray, k_hat: np.ndarray, sigma_hat: np.ndarray,
             filters: np.ndarray, t_s: float, state: np.ndarray, reference: np.ndarray,
             dt_s: float, filter_row: int, commit: bool, out_row: np.ndarray,
             out_quat: np.ndarray) -> int:
    """Run the update proper, integrating over ``dt_s`` (may be 0), no step rules.

    ``filter_row`` is the coefficient row the filters step by, -1 for a step of length 0;
    ``commit`` False computes the answer and leaves every state as it was (a held step).
    :func:`controller_step` is the entry point; this one serves ``ControllerBase._update``.
    """
    px, py, pz = state[0], state[1], state[2]
    vx, vy, vz = state[3], state[4], state[5]
    qw, qx, qy, qz = state[6], state[7], state[8], state[9]
    bp, bq, br = state[10], state[11], state[12]
    rx, ry, rz = reference[0], reference[1], reference[2]
    rvx, rvy, rvz = reference[3], reference[4], reference[5]
    rax, ray, raz = reference[6], reference[7], reference[8]
    yaw_d, dyaw_d, ddyaw_d = reference[9], reference[10], reference[11]
    # A sum of finite floats is finite; one NaN/Inf anywhere makes it NaN/Inf.
    if not math.isfinite(px + py + pz + vx + vy + vz + (qw + qx + qy + qz) + (bp + bq + br)):
        return STATE_NONFINITE
    if not math.isfinite(rx + ry + rz + rvx + rvy + rvz + rax + ray + raz
                         + yaw_d + dyaw_d + ddyaw_d):
        return REFERENCE_NONFINITE
    roll, pitch, yaw = euler_of_quat(qw, qx, qy, qz)
    droll, dpitch, dyaw = euler_rates_of_body_rates(roll, pitch, bp, bq, br)
    eps = c[C_EPS]
    # Scratch: the states as they will be if this update is accepted.
    new_integral = integral.copy()
    new_k_hat = k_hat.copy()
    new_sigma_hat = sigma_hat.copy()
    new_filters = filters.copy()
    tanh_s = np.zeros(6)
    e0, e1, e2 = rx - px, ry - py, rz - pz
    de0, de1, de2 = rvx - vx, rvy - vy, rvz - vz
    ux, s0, tanh_s[0], status = _axis(law, g, 0, e0, de0, rax, vx, integral, k_hat, sigma_hat,
                                      eps)
    if status:
        return status
    uy, s1, tanh_s[1], status = _axis(law, g, 1, e1, de1, ray, vy, integral, k_hat, sigma_hat,
                                      eps)
    if status:
        return status
    uz, s2, tanh_s[2], status = _axis(law, g, 2, e2, de2, raz, vz, integral, k_hat, sigma_hat,
                                      eps)
    if status:
        return status

    # The tilt is realised an attitude-loop lag later; a spinning vehicle turns meanwhile.
    heading = yaw + c[C_HEADING_LEAD] * dyaw
    thrust_n, roll_cmd, pitch_cmd, sat_thrust, sat_tilt = allocate(
        ux, uy, uz, heading, c[C_MASS], c[C_GRAVITY], c[C_THRUST_MIN], c[C_THRUST_MAX],
        c[C_TILT_MAX], c[C_VERTICAL_FLOOR])
    if new_filters[0, 3] == 0.0:
        # Bumpless engagement: the desired attitude starts where the vehicle is and moves to
        # the allocation's command through the filter, so the first update does not put a
        # step of up to tilt_max into the attitude errors.
        new_filters[0, 0], new_filters[0, 1], new_filters[0, 2] = roll, droll, 0.0
        new_filters[1, 0], new_filters[1, 1], new_filters[1, 2] = pitch, dpitch, 0.0
        new_filters[0, 3] = new_filters[1, 3] = 1.0
    move = filter_row >= 0
    row = filter_row if move else 0
    filter_step(new_filters[0], filter_coefficients[row], roll_cmd, move)
    filter_step(new_filters[1], filter_coefficients[row], pitch_cmd, move)
    roll_d, droll_d, ddroll_d = new_filters[0, 0], new_filters[0, 1], new_filters[0, 2]
    pitch_d, dpitch_d, ddpitch_d = new_filters[1, 0], new_filters[1, 1], new_filters[1, 2]

    e3, e4 = roll_d - roll, pitch_d - pitch
    e5 = wrap_angle(yaw_d - yaw)
    de3, de4, de5 = droll_d - droll, dpitch_d - dpitch, dyaw_d - dyaw
    a3, s3, tanh_s[3], status = _axis(law, g, 3, e3, de3, ddroll_d, droll, integral, k_hat,
                                      sigma_hat, eps)
    if status:
        return status
    a4, s4, tanh_s[4], status = _axis(law, g, 4, e4, de4, ddpitch_d, dpitch, integral, k_hat,
                                      sigma_hat, eps)
    if status:
        return status
    a5, s5, tanh_s[5], status = _axis(law, g, 5, e5, de5, ddyaw_d, dyaw, integral, k_hat,
                                      sigma_hat, eps)
    if status:
        return status

    # U = J (a - H qa qb): the model adds H qa qb, the law cancels it.
    roll_t, pitch_t, yaw_t, sat_roll, sat_pitch, sat_yaw = limit_torques(
        thrust_n,
        c[C_SCALE_ROLL] * (a3 - c[C_GYRO_ROLL] * dpitch * dyaw),
        c[C_SCALE_PITCH] * (a4 - c[C_GYRO_PITCH] * droll * dyaw),
        c[C_SCALE_YAW] * (a5 - c[C_GYRO_YAW] * droll * dpitch),
        c[C_ROTOR_C], c[C_ROTOR_D], c[C_ROTOR_K], c[C_ROTOR_AZIMUTH], c[C_W2_MIN],
        c[C_W2_MAX])

    # Every output and surface finite, else nothing is integrated (a refusal).
    if not math.isfinite(thrust_n + roll_t + pitch_t + yaw_t + ux + uy + uz + s0 + s1 + s2
                         + s3 + s4 + s5 + roll_d + pitch_d + droll_d + dpitch_d):
        return LAW_NONFINITE
    horizontal_frozen = sat_thrust or sat_tilt
    # Per channel, z holds on the thrust only: with the tilt clamped the allocation still
    # meets the vertical demand (vertical priority), so z's integral is not winding up.
    vertical_frozen = sat_thrust if c[C_PER_CHANNEL] == 1.0 else horizontal_frozen
    frozen = np.empty(6, np.bool_)
    frozen[0], frozen[1], frozen[2] = horizontal_frozen, horizontal_frozen, vertical_frozen
    frozen[3], frozen[4], frozen[5] = sat_roll, sat_pitch, sat_yaw
    errors = np.empty(6)
    errors[0], errors[1], errors[2], errors[3], errors[4], errors[5] = e0, e1, e2, e3, e4, e5
    rates = np.empty(6)
    rates[0], rates[1], rates[2], rates[3], rates[4], rates[5] = vx, vy, vz, droll, dpitch, dyaw
    surfaces = np.empty(6)
    surfaces[0], surfaces[1], surfaces[2] = s0, s1, s2
    surfaces[3], surfaces[4], surfaces[5] = s3, s4, s5
    if law == laws.ANFITSMC:
        laws.anfitsmc_advance(g, c[C_ROBUST] != 0.0, dt_s, c[C_PERIOD], new_integral,
                              new_k_hat, new_sigma_hat, errors, rates, surfaces, tanh_s,
                              frozen)
    elif law == laws.PID:
        laws.integrate_errors(dt_s, new_integral, errors, frozen)
    # The outputs were checked before the integration; the integrated states are checked
    # here, as sums (a sum of finite floats is finite or overflows, refusing absurd input).
    total = 0.0
    for i in range(6):
        total += new_integral[i]
    if law == laws.ANFITSMC:
        estimates = 0.0
        for i in range(6):
            estimates += new_k_hat[i]
        total += estimates
        estimates = 0.0
        for i in range(6):
            estimates += new_sigma_hat[i]
        total += estimates
    if not math.isfinite(total):
        return STATES_OVERFLOW

    out_row[O_STAMP] = t_s
    for j in range(3):
        out_row[O_POSITION_DESIRED + j] = reference[j]
        out_row[O_VELOCITY_DESIRED + j] = reference[3 + j]
        out_row[O_POSITION + j] = state[j]
    out_row[O_EULER_DESIRED], out_row[O_EULER_DESIRED + 1] = roll_d, pitch_d
    out_row[O_EULER_DESIRED + 2] = yaw_d
    out_row[O_EULER], out_row[O_EULER + 1], out_row[O_EULER + 2] = roll, pitch, yaw
    out_row[O_VIRTUAL], out_row[O_VIRTUAL + 1], out_row[O_VIRTUAL + 2] = ux, uy, uz
    adaptive = law == laws.ANFITSMC
    for j in range(6):
        out_row[O_SURFACE + j] = surfaces[j]
        out_row[O_K_HAT + j] = new_k_hat[j] if adaptive else 0.0
        out_row[O_SIGMA_HAT + j] = new_sigma_hat[j] if adaptive else 0.0
    out_row[O_SATURATED] = 1.0 if sat_thrust else 0.0
    out_row[O_SATURATED + 1] = 1.0 if sat_tilt else 0.0
    out_row[O_SATURATED + 2] = 1.0 if sat_roll else 0.0
    out_row[O_SATURATED + 3] = 1.0 if sat_pitch else 0.0
    out_row[O_SATURATED + 4] = 1.0 if sat_yaw else 0.0
    out_row[O_INPUTS], out_row[O_INPUTS + 1] = thrust_n, roll_t
    out_row[O_INPUTS + 2], out_row[O_INPUTS + 3] = pitch_t, yaw_t
    out_quat[0], out_quat[1], out_quat[2], out_quat[3] = quat_of_euler(roll_d, pitch_d, yaw_d)
    if commit:
        integral[:] = new_integral
        k_hat[:] = new_k_hat
        sigma_hat[:] = new_sigma_hat
        filters[:, :] = new_filters
    return OK


@kernel
def controller_step(law: int, axis_gains: np.ndarray, constants: np.ndarray,
                    filter_coefficients: np.ndarray, integral: np.ndarray, k_hat: np.ndarray,
                    sigma_hat: np.ndarray, filters: np.ndarray, counters: np.ndarray,
                    history: np.ndarray, observer: np.ndarray, t_s: float, state: np.ndarray,
                    reference: np.ndarray, step_s: float, out_row: np.ndarray,
                    out_quat: np.ndarray) -> int:
    """One control update with the step rules (module docstring); returns a status code.

    A step longer than ``max_step_s`` (base.MAX_STEP_PERIODS periods) is answered from the
    states as they are (a step of length 0) and leaves them unchanged; ``counters[N_HELD]``
    (steps held) counts it. With ``odometry_delay_s`` > 0 the law answers
    :func:`predict_state`'s prediction of the state instead of ``state`` itself. The filters
    step by row 0 of ``filter_coefficients`` for the period, by row 1 for the step length in
    its first column, else :data:`FILTER_STEP_UNKNOWN`.
    """
    if not (math.isfinite(step_s) and step_s > 0.0):
        return STEP_INVALID
    held = step_s > constants[C_MAX_STEP]
    if held:
        dt_s, row = 0.0, -1
    elif step_s == constants[C_PERIOD]:
        dt_s, row = step_s, 0
    elif step_s == filter_coefficients[1, 0]:
        dt_s, row = step_s, 1
    else:
        return FILTER_STEP_UNKNOWN
    predicting = constants[C_DELAY] > 0.0
    if predicting:
        if not math.isfinite(state.sum()):
            return STATE_NONFINITE
        bias = np.empty(6)
        observe_bias(constants, axis_gains, counters, history, observer, state,
                     dt_s == constants[C_PERIOD], bias)
        flown = np.empty(13)
        predict_state(constants, axis_gains, counters, history, bias, state, flown)
        if not math.isfinite(flown.sum()):     # finite odometry the model cannot fly
            return LAW_NONFINITE
    else:
        flown = state
    status = law_step(law, axis_gains, constants, filter_coefficients, integral, k_hat,
                      sigma_hat, filters, t_s, flown, reference, dt_s, row, not held, out_row,
                      out_quat)
    if status != OK:
        return status
    if held:
        counters[N_HELD] += 1
    if predicting:
        # The log keeps the odometry as it came (what the vehicle was measured at); the law
        # acted on the prediction.
        for j in range(3):
            out_row[O_POSITION + j] = state[j]
        roll, pitch, yaw = euler_of_quat(state[6], state[7], state[8], state[9])
        out_row[O_EULER], out_row[O_EULER + 1], out_row[O_EULER + 2] = roll, pitch, yaw
        # Every answer, a held one too, is a command the vehicle flies: the next predictions
        # fly it too.
        remember(constants, counters, history, observer, bias, state,
                 out_row[O_INPUTS:O_INPUTS + 4])
    return status


def warm_up() -> None:
    """Compile (or load from the cache) every kernel a controller or its callers run from Python.

    A process that must answer in time calls it before it is needed: compiling takes seconds
    once after a change of the source (cached afterwards, see core.jit), and the first
    odometry in lockstep must not wait for that. Calls each entry point once on dummy data.
    """
    from anfitsmc_ros.core.controllers import sliding
    gains = np.zeros((6, laws.GAIN_COLUMNS))
    constants = np.zeros(len(CONSTANT_NAMES))
    coefficients = np.zeros((2, 9))
    integral, k_hat, sigma_hat = np.zeros(6), np.zeros(6), np.zeros(6)
    filters, counters = np.zeros((2, 4)), np.zeros(COUNTERS_SIZE, dtype=np.int64)
    history, observer = np.zeros((2, 4)), np.zeros((OBSERVER_ROWS, 6))
    state, reference = np.zeros(13), np.zeros(12)
    state[6] = 1.0
    row, quat = np.zeros(INTERNALS_SIZE), np.zeros(4)
    controller_step(laws.ANFITSMC, gains, constants, coefficients, integral, k_hat, sigma_hat,
                    filters, counters, history, observer, 0.0, state, reference, 1.0, row,
                    quat)
    law_step(laws.ANFITSMC, gains, constants, coefficients, integral, k_hat, sigma_hat,
             filters, 0.0, state, reference, 0.0, -1, False, row, quat)
    delay_periods(0.0, 1.0)
    filter_step(filters[0], coefficients[0], 0.0, True)
    allocate(0.0, 0.0, 0.0, 0.0, 1.0, 9.81, 0.0, 1.0, 0.5, 1.0)
    limit_torques(1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0)
    euler_of_quat(1.0, 0.0, 0.0, 0.0)
    euler_rates_of_body_rates(0.0, 0.0, 0.0, 0.0, 0.0)
    quat_of_euler(0.0, 0.0, 0.0)
    wrap_angle(0.0)
    sliding.sig(0.5, 0.5)
    sliding.floored_power(0.5, -0.5, 0.1)
    sliding.abs_power(0.5, 0.5)
