# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""One control update of any registered law, compiled (core.jit): :func:`controller_step`.

``ControllerBase.update`` calls it, and so can a compiled closed loop (numba calling numba)::

    status = controller_step(*controller.kernel_args(), t_s, state, reference, step_s,
                             out_row, out_quat)

``kernel_args()`` is ``(gains, constants, filter_coefficients, states, filters, counters,
history, observer)``: the law's gain records (one per channel, its ``registry.Law.dtype``), the
``layout.CONSTANTS`` record, the command filters' (2, 9) coefficient rows, and what the kernel
mutates in place: the ``layout.CHANNEL_STATES`` records, the two filters (2, 4: roll, pitch),
the ``layout.COUNTERS`` record, ``history`` (rows, 4: a ring of the last inputs sent) and
``observer`` (OBSERVER_ROWS, 6), which ``prediction`` flies the odometry forward with when
``odometry_delay_s`` > 0. numba compiles the update once per law, for its gain record.
The position channels run the law's ``axis``; the attitude stage is the law's own
(``registry.Law.attitude``) or the shared per-channel one (``attitude.per_channel_attitude``).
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

from anfitsmc_ros.core.controllers import laws, registry
from anfitsmc_ros.core.controllers.allocation import allocate, limit_torques
from anfitsmc_ros.core.controllers.command_filter import filter_step
from anfitsmc_ros.core.controllers.layout import (ATTITUDE_STAGE, CHANNEL_STATES, CONSTANTS,
                                                  COUNTERS)
from anfitsmc_ros.core.controllers.prediction import (OBSERVER_ROWS, delay_periods,
                                                      observe_bias, predict_state, remember)
from anfitsmc_ros.core.controllers.attitude import attitude_stage
from anfitsmc_ros.core.controllers.registry import advance_states, channel_law
from anfitsmc_ros.core.frames import (euler_rates_from_body_rates_kernel, euler_to_quat_kernel,
                                      quat_to_euler_kernel, wrap_angle)
from anfitsmc_ros.core.internals import AT, INTERNALS_SIZE
from anfitsmc_ros.core.jit import kernel

#: The names of ``ControllerBase.kernel_args()``, in order.
KERNEL_ARGS = ('gains', 'constants', 'filter_coefficients', 'states', 'filters', 'counters',
               'history', 'observer')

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


@kernel
def law_step(gains: np.ndarray, constants: np.ndarray, filter_coefficients: np.ndarray,
             states: np.ndarray, filters: np.ndarray, t_s: float, state: np.ndarray,
             reference: np.ndarray, dt_s: float, filter_row: int, commit: bool,
             out_row: np.ndarray, out_quat: np.ndarray) -> int:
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
    c = constants[0]
    # Scratch: the states as they will be if this update is accepted.
    new_states = states.copy()
    new_filters = filters.copy()
    tanh_s = np.zeros(6)
    errors = np.empty(6)
    rates = np.empty(6)
    surfaces = np.empty(6)
    errors[0], errors[1], errors[2] = rx - px, ry - py, rz - pz
    rates[0], rates[1], rates[2] = vx, vy, vz
    ux, surfaces[0], tanh_s[0], status = channel_law(gains[0], states[0], errors[0], rvx - vx,
                                                     rax, vx)
    if status:
        return status
    uy, surfaces[1], tanh_s[1], status = channel_law(gains[1], states[1], errors[1], rvy - vy,
                                                     ray, vy)
    if status:
        return status
    uz, surfaces[2], tanh_s[2], status = channel_law(gains[2], states[2], errors[2], rvz - vz,
                                                     raz, vz)
    if status:
        return status

    # ``stage`` points into ``scratch`` and holds no reference to it: numba frees an array after
    # the array's own last use, so ``scratch`` is named again below, after the last use of
    # ``stage`` (else every write to the record lands in freed memory).
    scratch = np.zeros(1, ATTITUDE_STAGE)
    stage = scratch[0]
    stage.ux, stage.uy, stage.uz = ux, uy, uz
    stage.roll, stage.pitch, stage.yaw = quat_to_euler_kernel(qw, qx, qy, qz)
    stage.roll_rate, stage.pitch_rate, stage.yaw_rate = euler_rates_from_body_rates_kernel(
        stage.roll, stage.pitch, bp, bq, br)
    status = attitude_stage(gains, states, c, filter_coefficients, filter_row, new_filters,
                            state, reference, stage, errors, rates, surfaces, tanh_s)
    if status:
        return status
    thrust_n = stage.thrust_n
    sat_thrust, sat_tilt = stage.thrust_saturated, stage.tilt_saturated
    roll_d, pitch_d = stage.roll_d, stage.pitch_d
    roll_t, pitch_t, yaw_t, sat_roll, sat_pitch, sat_yaw = limit_torques(
        thrust_n, stage.roll_nm, stage.pitch_nm, stage.yaw_nm, c.thrust_coeff_n_s2,
        c.arm_length_m, c.torque_coeff_nm_s2, c.rotor_azimuth_rad, c.w2_min, c.w2_max)

    # Every output and surface finite, else nothing is integrated (a refusal).
    if not math.isfinite(thrust_n + roll_t + pitch_t + yaw_t + ux + uy + uz + surfaces[0]
                         + surfaces[1] + surfaces[2] + surfaces[3] + surfaces[4] + surfaces[5]
                         + roll_d + pitch_d + stage.roll_rate_d + stage.pitch_rate_d):
        return LAW_NONFINITE
    horizontal_frozen = sat_thrust or sat_tilt
    # Per channel, z holds on the thrust only: with the tilt clamped the allocation still
    # meets the vertical demand (vertical priority), so z's integral is not winding up.
    vertical_frozen = sat_thrust if c.anti_windup_per_channel == 1.0 else horizontal_frozen
    frozen = np.empty(6, np.bool_)
    frozen[0], frozen[1], frozen[2] = horizontal_frozen, horizontal_frozen, vertical_frozen
    frozen[3], frozen[4], frozen[5] = sat_roll, sat_pitch, sat_yaw
    advance_states(gains, dt_s, c.period_s, new_states, errors, rates, surfaces, tanh_s,
                   frozen)
    # The outputs were checked before the integration; the integrated states are checked
    # here, as sums (a sum of finite floats is finite or overflows, refusing absurd input).
    # A state a law does not integrate stays 0 and adds nothing.
    total = 0.0
    for i in range(6):
        total += new_states[i].integral
    estimates = 0.0
    for i in range(6):
        estimates += new_states[i].k_hat
    total += estimates
    estimates = 0.0
    for i in range(6):
        estimates += new_states[i].sigma_hat
    total += estimates
    if not math.isfinite(total):
        return STATES_OVERFLOW

    out_row[AT.stamp_s] = t_s
    for j in range(3):
        out_row[AT.position_desired_m + j] = reference[j]
        out_row[AT.velocity_desired_mps + j] = reference[3 + j]
        out_row[AT.position_m + j] = state[j]
    out_row[AT.euler_desired_rad], out_row[AT.euler_desired_rad + 1] = roll_d, pitch_d
    out_row[AT.euler_desired_rad + 2] = stage.yaw_d
    out_row[AT.euler_rad], out_row[AT.euler_rad + 1] = stage.roll, stage.pitch
    out_row[AT.euler_rad + 2] = stage.yaw
    out_row[AT.virtual_accel_mps2], out_row[AT.virtual_accel_mps2 + 1] = ux, uy
    out_row[AT.virtual_accel_mps2 + 2] = uz
    for j in range(6):
        out_row[AT.surface + j] = surfaces[j]
        out_row[AT.k_hat + j] = new_states[j].k_hat
        out_row[AT.sigma_hat + j] = new_states[j].sigma_hat
    out_row[AT.saturated] = 1.0 if sat_thrust else 0.0
    out_row[AT.saturated + 1] = 1.0 if sat_tilt else 0.0
    out_row[AT.saturated + 2] = 1.0 if sat_roll else 0.0
    out_row[AT.saturated + 3] = 1.0 if sat_pitch else 0.0
    out_row[AT.saturated + 4] = 1.0 if sat_yaw else 0.0
    out_row[AT.inputs], out_row[AT.inputs + 1] = thrust_n, roll_t
    out_row[AT.inputs + 2], out_row[AT.inputs + 3] = pitch_t, yaw_t
    out_quat[0], out_quat[1], out_quat[2], out_quat[3] = euler_to_quat_kernel(
        roll_d, pitch_d, scratch[0].yaw_d)
    if commit:
        states[:] = new_states
        filters[:, :] = new_filters
    return OK


@kernel
def controller_step(gains: np.ndarray, constants: np.ndarray, filter_coefficients: np.ndarray,
                    states: np.ndarray, filters: np.ndarray, counters: np.ndarray,
                    history: np.ndarray, observer: np.ndarray, t_s: float, state: np.ndarray,
                    reference: np.ndarray, step_s: float, out_row: np.ndarray,
                    out_quat: np.ndarray) -> int:
    """One control update with the step rules (module docstring); returns a status code.

    A step longer than ``max_step_s`` (base.MAX_STEP_PERIODS periods) is answered from the
    states as they are (a step of length 0) and leaves them unchanged; ``counters.held``
    counts it. With ``odometry_delay_s`` > 0 the law answers
    :func:`predict_state`'s prediction of the state instead of ``state`` itself. The filters
    step by row 0 of ``filter_coefficients`` for the period, by row 1 for the step length in
    its first column, else :data:`FILTER_STEP_UNKNOWN`.
    """
    if not (math.isfinite(step_s) and step_s > 0.0):
        return STEP_INVALID
    c = constants[0]
    held = step_s > c.max_step_s
    if held:
        dt_s, row = 0.0, -1
    elif step_s == c.period_s:
        dt_s, row = step_s, 0
    elif step_s == filter_coefficients[1, 0]:
        dt_s, row = step_s, 1
    else:
        return FILTER_STEP_UNKNOWN
    predicting = c.odometry_delay_s > 0.0
    if predicting:
        if not math.isfinite(state.sum()):
            return STATE_NONFINITE
        bias = np.empty(6)
        observe_bias(c, gains, counters, history, observer, state, dt_s == c.period_s, bias)
        flown = np.empty(13)
        predict_state(c, gains, counters, history, bias, state, flown)
        if not math.isfinite(flown.sum()):     # finite odometry the model cannot fly
            return LAW_NONFINITE
    else:
        flown = state
    status = law_step(gains, constants, filter_coefficients, states, filters, t_s, flown,
                      reference, dt_s, row, not held, out_row, out_quat)
    if status != OK:
        return status
    if held:
        counters[0].held += 1
    if predicting:
        # The log keeps the odometry as it came (what the vehicle was measured at); the law
        # acted on the prediction.
        for j in range(3):
            out_row[AT.position_m + j] = state[j]
        roll, pitch, yaw = quat_to_euler_kernel(state[6], state[7], state[8], state[9])
        out_row[AT.euler_rad], out_row[AT.euler_rad + 1], out_row[AT.euler_rad + 2] = \
            roll, pitch, yaw
        # Every answer, a held one too, is a command the vehicle flies: the next predictions
        # fly it too.
        remember(c, counters, history, observer, bias, state,
                 out_row[AT.inputs:AT.inputs + 4])
    return status


def warm_up(names: tuple[str, ...] | None = None) -> None:
    """Compile (or load from the cache) every kernel a controller or its callers run from Python.

    A process that must answer in time calls it before it is needed: compiling takes seconds
    once after a change of the source (cached afterwards, see core.jit), and the first
    odometry in lockstep must not wait for that. Calls each entry point once on dummy data,
    the update once for each law of ``names`` (default: every registered law; it is compiled
    per law, for its gain record).
    """
    from anfitsmc_ros.core.controllers import sliding
    constants = np.zeros(1, CONSTANTS)
    coefficients = np.zeros((2, 9))
    states, counters = np.zeros(6, CHANNEL_STATES), np.zeros(1, COUNTERS)
    filters = np.zeros((2, 4))
    history, observer = np.zeros((2, 4)), np.zeros((OBSERVER_ROWS, 6))
    state, reference = np.zeros(13), np.zeros(12)
    state[6] = 1.0
    row, quat = np.zeros(INTERNALS_SIZE), np.zeros(4)
    for name in registry.names() if names is None else names:
        gains = np.zeros(6, registry.get(name).dtype)
        controller_step(gains, constants, coefficients, states, filters, counters, history,
                        observer, 0.0, state, reference, 1.0, row, quat)
        law_step(gains, constants, coefficients, states, filters, 0.0, state, reference, 0.0,
                 -1, False, row, quat)
    delay_periods(0.0, 1.0)
    filter_step(filters[0], coefficients[0], 0.0, True)
    allocate(0.0, 0.0, 0.0, 0.0, 1.0, 9.81, 0.0, 1.0, 0.5, 1.0)
    limit_torques(1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0)
    quat_to_euler_kernel(1.0, 0.0, 0.0, 0.0)
    euler_rates_from_body_rates_kernel(0.0, 0.0, 0.0, 0.0, 0.0)
    euler_to_quat_kernel(0.0, 0.0, 0.0)
    wrap_angle(0.0)
    sliding.sig(0.5, 0.5)
    sliding.floored_power(0.5, -0.5, 0.1)
    sliding.abs_power(0.5, 0.5)
