# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The rotor fault observer and the re-allocation every law shares (docs/FAULTS.md).

The controller knows the squared rotor speeds its inputs ask for (the nominal mixing of the
inputs it sent, within the speed limits) and the model (mass, inertia, drag, rotor
coefficients). Between two odometry samples the measured generalized force, ``J dw/dt + w x Jw
+ k w`` and the thrust along body z, minus the force the model makes of the commanded speeds
is, for one rotor ``i`` that produces ``w_i^2 + delta_i`` instead of ``w_i^2``, the mixing
matrix's column ``i`` times ``delta_i``. :func:`observe_rotors` low-passes that residual,
fits it rotor by rotor (weighted least squares of one rotor's column: single-fault
isolation), estimates the isolated rotor's effectiveness and decides: nominal, degraded,
lost or stuck, with a confirmation time and a hysteresis to return.

:func:`reallocate` then changes the law's inputs: nominal leaves them as they are (bit for
bit); degraded, lost or stuck scales the faulty rotor's command by the inverse of its
effectiveness (the inverse of ``A diag(eta)``, the effectiveness floored). With
``fault_three_rotor_flight`` a lost rotor instead makes the vehicle give up yaw and fly the
thrust direction on the three rotors left while it spins (after Mueller and D'Andrea, ICRA
2014: the LQR about the relaxed hover, core.controllers.spin).
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.controllers import spin
from anfitsmc_ros.core.controllers.spin import (SCHEDULE_POINTS, SPIN_INPUTS, SPIN_STATES,
                                                spin_speeds)
from anfitsmc_ros.core.internals import AT
from anfitsmc_ros.core.jit import kernel
from anfitsmc_ros.core.mixer import hover_motor_speed_radps, mixing_matrix
from anfitsmc_ros.core.vehicle import VehicleParams

#: Decisions (the ``fault_decision`` internals field).
NOMINAL, DEGRADED, LOST, STUCK = 0, 1, 2, 3
DECISIONS = ('nominal', 'degraded', 'lost', 'stuck')
#: Rows of the ring of squared speeds sent: an odometry delay of up to 0.1 s at 250 Hz.
SENT_ROWS = 32
#: Time constant of the residual's low-pass (s): averages the odometry's noise over about
#: eight samples at 250 Hz, short against the 0.3 s an isolation may take.
RESIDUAL_TIME_CONSTANT_S = 0.03
#: Weights of the residual's channels (thrust, roll, pitch, yaw) in the rotor fit, in units
#: of one rotor's squared speed: the thrust channel carries the odometry's velocity noise and
#: any mass error, so it only breaks ties.
CHANNEL_WEIGHTS = (0.05, 1.0, 1.0, 1.0)
#: Time a fault must persist before it is declared, and a recovery before it is withdrawn (s).
CONFIRM_S = 0.02
RECOVER_S = 0.5
#: How far the motors' true lag may be from the believed one (s): the campaigns' plants lag
#: 0-20 ms, the controller believes 12.5 ms. A command that moves makes the speeds the
#: observer believes flown uncertain by this times their rate; the fault must exceed that.
LAG_UNCERTAINTY_S = 0.0125
#: Time constant over which that uncertainty is remembered (s).
MARGIN_TIME_CONSTANT_S = 0.05
#: A rotor within this share of its command counts as recovered.
RECOVERED_LOSS = 0.08
#: Share of the residual's weighted energy one rotor's column must explain before a fault is
#: counted: an external torque (the paper's disturbances act on roll, pitch and yaw at once)
#: is explained by no single rotor of the "+" frame (at most 0.65 of it for equal torques).
FIT_SHARE = 0.85

FAULT = np.dtype([
    # settings
    ('enabled', np.int64), ('degraded_loss', np.float64), ('lost_effectiveness', np.float64),
    ('filter_gain', np.float64), ('delay_periods', np.int64), ('lag_decay', np.float64),
    ('lag_mean', np.float64), ('mass_kg', np.float64), ('gravity_mps2', np.float64),
    ('inertia', np.float64, (3,)), ('drag_linear', np.float64, (3,)),
    ('drag_angular', np.float64, (3,)), ('mixing', np.float64, (4, 4)),
    ('unmixing', np.float64, (4, 4)), ('row_scale', np.float64, (4,)),
    ('rotor_x_m', np.float64, (4,)), ('rotor_y_m', np.float64, (4,)),
    ('yaw_sign', np.float64, (4,)), ('arm_m', np.float64), ('thrust_coeff', np.float64),
    ('torque_coeff', np.float64), ('w2_min', np.float64), ('w2_max', np.float64),
    ('w2_hover', np.float64), ('tilt_max_rad', np.float64),
    ('vertical_floor_mps2', np.float64), ('three_rotor', np.int64),
    # the three-rotor flight per lost rotor (core.controllers.spin.fill)
    ('spin_signed_rate_radps', np.float64, (4,)), ('spin_rate_share', np.float64, (4, 3)),
    ('spin_axis', np.float64, (4, 3)), ('spin_opposite_n', np.float64, (4, SCHEDULE_POINTS)),
    ('spin_difference_n', np.float64, (4, SCHEDULE_POINTS)),
    ('spin_gain', np.float64, (4, SCHEDULE_POINTS, SPIN_INPUTS, SPIN_STATES)),
    ('spin_roles', np.int64, (4, 3)), ('spin_lag_decay', np.float64),
    ('thrust_max_n', np.float64),
    # memory
    ('decision', np.int64), ('motor', np.int64), ('candidate', np.int64),
    ('timer_s', np.float64), ('observed', np.int64), ('residual', np.float64, (4,)),
    ('prev_rates', np.float64, (3,)), ('prev_velocity', np.float64, (3,)),
    ('lag_w2', np.float64, (4,)), ('sent', np.float64, (SENT_ROWS, 4)),
    ('sent_next', np.int64), ('sent_count', np.int64), ('effectiveness', np.float64, (4,)),
    ('produced_w2', np.float64), ('best', np.int64), ('margin_w2', np.float64),
    ('rate_w2', np.float64, (4,)), ('spin_entered', np.int64),
    ('spin_lagged_n', np.float64, (SPIN_INPUTS,))], align=True)
#: The fields of :data:`FAULT` that are memory (the rest are settings).
FAULT_MEMORY = FAULT.names[FAULT.names.index('decision'):]


def configure_fault(record: np.ndarray, vehicle: VehicleParams, alloc: dict,
                    period_s: float) -> None:
    """Fill the settings of a controller's (1,) :data:`FAULT` record and reset its memory."""
    f = record[0]
    f['enabled'] = 1 if alloc.get('fault_tolerance', False) else 0
    f['degraded_loss'] = alloc.get('fault_degraded_loss', 0.2)
    f['lost_effectiveness'] = alloc.get('fault_lost_effectiveness', 0.4)
    f['filter_gain'] = 1.0 - math.exp(-period_s / RESIDUAL_TIME_CONSTANT_S)
    f['delay_periods'] = int(round(float(alloc.get('odometry_delay_s', 0.0)) / period_s))
    tau = float(alloc.get('motor_time_constant_s', 0.0))
    decay = math.exp(-period_s / tau) if tau > 0.0 else 0.0
    f['lag_decay'] = decay
    f['lag_mean'] = tau / period_s * (1.0 - decay) if tau > 0.0 else 0.0
    f['mass_kg'], f['gravity_mps2'] = vehicle.mass_kg, vehicle.gravity_mps2
    f['inertia'] = vehicle.inertia_kgm2
    f['drag_linear'] = vehicle.drag_linear_n_s_per_m
    f['drag_angular'] = vehicle.drag_angular_nm_s_per_rad
    mixing = mixing_matrix(vehicle)
    f['mixing'] = mixing
    f['unmixing'] = np.linalg.inv(mixing)
    f['row_scale'] = np.abs(mixing).max(axis=1)
    # Rotor positions from the mixing's columns: roll torque y F, pitch torque -x F.
    f['rotor_x_m'] = -mixing[2] / mixing[0]
    f['rotor_y_m'] = mixing[1] / mixing[0]
    f['yaw_sign'] = np.sign(mixing[3])
    f['arm_m'] = vehicle.arm_length_m
    f['thrust_coeff'] = vehicle.thrust_coeff_n_s2
    f['torque_coeff'] = vehicle.torque_coeff_nm_s2
    f['w2_min'] = vehicle.motor_speed_min_radps ** 2
    f['w2_max'] = vehicle.motor_speed_max_radps ** 2
    f['w2_hover'] = hover_motor_speed_radps(vehicle) ** 2
    f['tilt_max_rad'] = math.radians(float(alloc.get('tilt_max_deg', 35.0)))
    f['vertical_floor_mps2'] = float(alloc.get('vertical_accel_floor_mps2', 1.0))
    f['three_rotor'] = 1 if alloc.get('fault_three_rotor_flight', False) else 0
    if f['enabled'] == 1 and f['three_rotor'] == 1:
        spin.fill(f, vehicle, float(alloc.get('fault_spin_rate_radps', 30.0)), tau, period_s)
    reset_fault(record)


def describe(decision: int, motor: int, effectiveness: float) -> tuple[int, str]:
    """Return ``(severity, text)`` of a decision: 0 nominal, 1 degraded (warn), 2 lost or stuck.

    ``motor`` is 1..4 (0: none), ``effectiveness`` the isolated rotor's estimate.
    """
    if decision == NOMINAL:
        return 0, 'rotors nominal'
    severity = 1 if decision == DEGRADED else 2
    return severity, (f'motor {motor} {DECISIONS[decision]}: estimated effectiveness '
                      f'{effectiveness:.2f}')


def reset_fault(record: np.ndarray) -> None:
    """Forget what the observer saw and decided (a new flight)."""
    f = record[0]
    for name in FAULT_MEMORY:
        f[name] = 0
    f['motor'] = -1
    f['candidate'] = -1
    f['effectiveness'] = 1.0


@kernel
def _clip(value: float, low: float, high: float) -> float:
    return low if value < low else (high if value > high else value)


@kernel
def observe_rotors(f, state: np.void, one_period: bool, period_s: float) -> None:
    """Update the residual, the rotor fit and the decision from one odometry ``state``.

    ``f`` is the :data:`FAULT` record (a scratch copy the caller commits). The interval since
    the previous odometry was flown with the speeds sent ``delay_periods + 1`` updates ago
    (through the believed motor lag); a sample that is not one period after the previous one
    holds everything.
    """
    if f.enabled == 0:
        return
    velocity, rates = state.velocity_mps, state.body_rates_radps
    age = f.delay_periods + 1
    ready = one_period and f.observed == 1 and f.sent_count >= age and age <= SENT_ROWS
    if ready:
        row = (f.sent_next - age) % SENT_ROWS
        acted = np.empty(4)
        for i in range(4):
            command = f.sent[row, i]
            if f.lag_decay > 0.0:
                acted[i] = command + (f.lag_w2[i] - command) * f.lag_mean
                f.lag_w2[i] = command + (f.lag_w2[i] - command) * f.lag_decay
            else:
                acted[i] = command
        quat = state.quaternion_wxyz
        qw, qx, qy, qz = quat[0], quat[1], quat[2], quat[3]
        b3x = 2.0 * (qx * qz + qw * qy)
        b3y = 2.0 * (qy * qz - qw * qx)
        b3z = 1.0 - 2.0 * (qx * qx + qy * qy)
        m = f.mass_kg
        ax = (velocity[0] - f.prev_velocity[0]) / period_s
        ay = (velocity[1] - f.prev_velocity[1]) / period_s
        az = (velocity[2] - f.prev_velocity[2]) / period_s
        vx = 0.5 * (velocity[0] + f.prev_velocity[0])
        vy = 0.5 * (velocity[1] + f.prev_velocity[1])
        vz = 0.5 * (velocity[2] + f.prev_velocity[2])
        fx = m * ax + f.drag_linear[0] * vx
        fy = m * ay + f.drag_linear[1] * vy
        fz = m * (az + f.gravity_mps2) + f.drag_linear[2] * vz
        measured = np.empty(4)
        measured[0] = fx * b3x + fy * b3y + fz * b3z
        w = np.empty(3)
        jw = np.empty(3)
        for j in range(3):
            w[j] = 0.5 * (rates[j] + f.prev_rates[j])
            jw[j] = f.inertia[j] * w[j]
        gyro = (w[1] * jw[2] - w[2] * jw[1], w[2] * jw[0] - w[0] * jw[2],
                w[0] * jw[1] - w[1] * jw[0])
        for j in range(3):
            measured[1 + j] = (f.inertia[j] * (rates[j] - f.prev_rates[j]) / period_s
                               + gyro[j] + f.drag_angular[j] * w[j])
        for j in range(4):
            model = 0.0
            for i in range(4):
                model += f.mixing[j, i] * acted[i]
            normalized = (measured[j] - model) / f.row_scale[j]
            f.residual[j] += f.filter_gain * (normalized - f.residual[j])
        newer = f.sent[(f.sent_next - 1) % SENT_ROWS]
        older = f.sent[(f.sent_next - 2) % SENT_ROWS]
        # The rates go through the residual's own low-pass: a command that chatters about a
        # mean moves the residual little, one that ramps (a start-up transient) moves it much.
        moved = 0.0
        for i in range(4):
            rate = (newer[i] - older[i]) / period_s
            f.rate_w2[i] += f.filter_gain * (rate - f.rate_w2[i])
            moved += abs(f.rate_w2[i])
        margin = moved * LAG_UNCERTAINTY_S
        decayed = f.margin_w2 * math.exp(-period_s / MARGIN_TIME_CONSTANT_S)
        f.margin_w2 = margin if margin > decayed else decayed
        _fit(f, acted, period_s)
    f.observed = 1
    for j in range(3):
        f.prev_rates[j] = rates[j]
        f.prev_velocity[j] = velocity[j]


@kernel
def _fit(f, acted: np.ndarray, period_s: float) -> None:
    """Fit the residual rotor by rotor, estimate the isolated rotor's effectiveness, decide."""
    deltas = np.empty(4)
    best, best_explained = 0, -1.0
    energy = 0.0
    for j in range(4):
        energy += CHANNEL_WEIGHTS[j] * f.residual[j] * f.residual[j]
    for i in range(4):
        num, den = 0.0, 0.0
        for j in range(4):
            column = f.mixing[j, i] / f.row_scale[j]
            num += CHANNEL_WEIGHTS[j] * column * f.residual[j]
            den += CHANNEL_WEIGHTS[j] * column * column
        deltas[i] = num / den
        explained = num * num / den
        if explained > best_explained:
            best, best_explained = i, explained
    floor = 0.05 * f.w2_hover
    motor = f.motor if f.decision != NOMINAL else best
    commanded = acted[motor] if acted[motor] > floor else floor
    produced = acted[motor] + deltas[motor]
    eta = _clip(produced / commanded, 0.0, 3.0)
    f.best = best
    f.produced_w2 = produced
    for i in range(4):
        f.effectiveness[i] = 1.0
    f.effectiveness[motor] = eta
    if f.decision == NOMINAL:
        if (abs(produced - acted[motor]) > f.degraded_loss * commanded + f.margin_w2
                and best_explained >= FIT_SHARE * energy):
            if f.candidate == best:
                f.timer_s += period_s
            else:
                f.candidate, f.timer_s = best, period_s
            if f.timer_s >= CONFIRM_S - 1e-12:
                f.motor, f.timer_s = best, 0.0
                if eta > 1.0 + f.degraded_loss:
                    # More than its command: a loss cannot do that, a stuck rotor can.
                    f.decision = STUCK
                elif eta < f.lost_effectiveness:
                    f.decision = LOST
                else:
                    f.decision = DEGRADED
        else:
            f.candidate, f.timer_s = -1, 0.0
        return
    if f.decision == DEGRADED:
        # Once its command is scaled, what the rotor produces says nothing of the law's ask:
        # the estimate alone escalates (a degraded rotor giving more than asked is stuck).
        if eta < f.lost_effectiveness:
            f.decision, f.timer_s = LOST, 0.0
            return
        if eta > 1.0 + f.degraded_loss:
            f.decision, f.timer_s = STUCK, 0.0
            return
    if spinning(f):
        # Flown at zero while the vehicle spins, the rotor says nothing of its health: the
        # decision holds (a vehicle returned to the law with a rotor still lost is lost).
        f.timer_s = 0.0
        return
    if abs(1.0 - eta) < RECOVERED_LOSS:
        f.timer_s += period_s
        if f.timer_s >= RECOVER_S - 1e-12:
            f.decision, f.motor, f.candidate, f.timer_s = NOMINAL, -1, -1, 0.0
    else:
        f.timer_s = 0.0


@kernel
def spinning(f) -> bool:
    """Whether the vehicle flies on three rotors (a rotor lost: the law's attitude is off).

    A stuck rotor still produces thrust the relaxed hover of core.controllers.spin does not
    have: it keeps the scaled allocation.
    """
    return f.enabled == 1 and f.three_rotor == 1 and f.decision == LOST


@kernel
def reallocate(f, state: np.void, accel: np.ndarray, inputs: np.ndarray) -> None:
    """Turn the law's ``inputs`` (4: U1..U4) into the ones the faulty vehicle needs, in place.

    ``accel`` (3) is the position stage's acceleration (without g), ``state`` the state
    the law answered. Nominal (or observer off) leaves ``inputs`` untouched; the squared
    speeds the result asks for go into the ring the observer reads.
    """
    if f.enabled == 0:
        return
    w2 = np.empty(4)
    if f.decision == NOMINAL:
        f.spin_entered = 0
        _remember(f, inputs, w2)
        return
    m = f.motor
    if spinning(f):
        spin_speeds(f, state, accel, w2)
    else:
        f.spin_entered = 0
        # The rotor's command scaled by the inverse of its effectiveness (floored), the others
        # keep theirs: the rotors produce what the law asked for while the rotor has the speed.
        # Giving a lost rotor's thrust, roll and pitch to the other three with yaw free was
        # measured worse on the held-out fault campaigns (docs/FAULTS.md).
        _speeds(f, inputs, w2)
        eta = f.effectiveness[m]
        if eta < f.lost_effectiveness:
            eta = f.lost_effectiveness
        w2[m] = w2[m] / eta
    for i in range(4):
        w2[i] = _clip(w2[i], f.w2_min, f.w2_max)
    for j in range(4):
        value = 0.0
        for i in range(4):
            value += f.mixing[j, i] * w2[i]
        inputs[j] = value
    _remember(f, inputs, w2)


@kernel
def _speeds(f, inputs: np.ndarray, w2: np.ndarray) -> None:
    """Write into ``w2`` the squared speeds the nominal mixing makes of ``inputs``, limited."""
    for i in range(4):
        value = 0.0
        for j in range(4):
            value += f.unmixing[i, j] * inputs[j]
        w2[i] = _clip(value, f.w2_min, f.w2_max)


@kernel
def _remember(f, inputs: np.ndarray, w2: np.ndarray) -> None:
    """Put the squared speeds ``inputs`` ask for into the ring (what the plant will fly)."""
    _speeds(f, inputs, w2)
    row = f.sent_next
    first = f.sent_count == 0
    for i in range(4):
        f.sent[row, i] = w2[i]
        if first:
            f.lag_w2[i] = w2[i]
    f.sent_next = (row + 1) % SENT_ROWS
    if f.sent_count < SENT_ROWS:
        f.sent_count += 1


@kernel
def report(f, out_row: np.ndarray) -> None:
    """Write the estimate and the decision into the internals row (ones and zeros when off)."""
    for i in range(4):
        out_row[AT.rotor_effectiveness + i] = f.effectiveness[i] if f.enabled == 1 else 1.0
    out_row[AT.fault_decision] = float(f.decision) if f.enabled == 1 else 0.0
    out_row[AT.fault_motor] = float(f.motor + 1) if f.enabled == 1 else 0.0
