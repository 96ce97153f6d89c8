# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""One control update of any registered law, compiled (core.jit): :func:`controller_step`.

``ControllerBase.update`` calls it, and so can a compiled closed loop (numba calling numba)::

    status = controller_step(controller.kernel_args(), t_s, state, reference, step_s,
                             out_row, out_quat)

The arguments (``layout.ControllerMemory``, ``types.STATE_RECORD``, ``types.REFERENCE_RECORD``)
and the status contract: docs/CORE.md, "The controller kernel".
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.controllers import laws, registry
from anfitsmc_ros.core.controllers.allocation import allocate, limit_torques
from anfitsmc_ros.core.controllers.attitude import attitude_stage
from anfitsmc_ros.core.controllers.command_filter import filter_step
from anfitsmc_ros.core.controllers.fault import observe_rotors, reallocate, report, spinning
from anfitsmc_ros.core.controllers.layout import ControllerMemory
from anfitsmc_ros.core.controllers.prediction import (delay_periods, observe_bias,
                                                      predict_state, remember)
from anfitsmc_ros.core.controllers.registry import advance_states, channel_law
from anfitsmc_ros.core.frames import (euler_rates_from_body_rates_kernel, euler_to_quat_kernel,
                                      quat_to_euler_kernel, wrap_angle)
from anfitsmc_ros.core.internals import AT
from anfitsmc_ros.core.jit import kernel
from anfitsmc_ros.core.metrics import state_sum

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
def law_step(memory: ControllerMemory, t_s: float, state: np.void, reference: np.void,
             dt_s: float, filter_row: int, commit: bool, out_row: np.ndarray,
             out_quat: np.ndarray) -> int:
    """Run the update proper, integrating over ``dt_s`` (may be 0), no step rules.

    ``filter_row`` is the coefficient row the filters step by, -1 for a step of length 0;
    ``commit`` False computes the answer and leaves every state as it was (a held step).
    :func:`controller_step` is the entry point; this one serves ``ControllerBase._update``.
    """
    position, velocity = state.position_m, state.velocity_mps
    quat, body_rates = state.quaternion_wxyz, state.body_rates_radps
    position_d, velocity_d = reference.position_m, reference.velocity_mps
    accel_d = reference.acceleration_mps2
    # A sum of finite floats is finite; one NaN/Inf anywhere makes it NaN/Inf.
    if not math.isfinite(position[0] + position[1] + position[2] + velocity[0] + velocity[1]
                         + velocity[2] + (quat[0] + quat[1] + quat[2] + quat[3])
                         + (body_rates[0] + body_rates[1] + body_rates[2])):
        return STATE_NONFINITE
    if not math.isfinite(position_d[0] + position_d[1] + position_d[2] + velocity_d[0]
                         + velocity_d[1] + velocity_d[2] + accel_d[0] + accel_d[1] + accel_d[2]
                         + reference.yaw_rad + reference.yaw_rate_radps
                         + reference.yaw_acceleration_radps2):
        return REFERENCE_NONFINITE
    gains, states = memory.gains, memory.states
    c = memory.constants[0]
    # Scratch: the states as they will be if this update is accepted.
    new_states = states.copy()
    new_filters = memory.filters.copy()
    channels = memory.channels
    u = np.empty(3)
    for i in range(3):
        channel = channels[i]
        channel.error, channel.rate = position_d[i] - position[i], velocity[i]
        u[i], channel.surface, channel.aux, status = channel_law(
            gains[i], states[i], channel.error, velocity_d[i] - velocity[i], accel_d[i],
            velocity[i])
        if status:
            return status
    ux, uy, uz = u[0], u[1], u[2]
    stage = memory.stage[0]
    stage.ux, stage.uy, stage.uz = ux, uy, uz
    stage.roll, stage.pitch, stage.yaw = quat_to_euler_kernel(quat[0], quat[1], quat[2],
                                                              quat[3])
    stage.roll_rate, stage.pitch_rate, stage.yaw_rate = euler_rates_from_body_rates_kernel(
        stage.roll, stage.pitch, body_rates[0], body_rates[1], body_rates[2])
    status = attitude_stage(memory, filter_row, new_filters, state, reference, stage)
    if status:
        return status
    thrust_n = stage.thrust_n
    sat_thrust, sat_tilt = stage.thrust_saturated, stage.tilt_saturated
    roll_d, pitch_d = stage.roll_d, stage.pitch_d
    roll_t, pitch_t, yaw_t, sat_roll, sat_pitch, sat_yaw = limit_torques(
        thrust_n, (stage.roll_nm, stage.pitch_nm, stage.yaw_nm),
        (c.thrust_coeff_n_s2, c.arm_length_m, c.torque_coeff_nm_s2, c.rotor_azimuth_rad),
        (c.w2_min, c.w2_max))

    # Every output and surface finite, else nothing is integrated (a refusal).
    if not math.isfinite(thrust_n + roll_t + pitch_t + yaw_t + ux + uy + uz
                         + channels[0].surface + channels[1].surface + channels[2].surface
                         + channels[3].surface + channels[4].surface + channels[5].surface
                         + roll_d + pitch_d + stage.roll_rate_d + stage.pitch_rate_d):
        return LAW_NONFINITE
    horizontal_frozen = sat_thrust or sat_tilt
    # Per channel, z holds on the thrust only: with the tilt clamped the allocation still
    # meets the vertical demand (vertical priority), so z's integral is not winding up.
    vertical_frozen = sat_thrust if c.anti_windup_per_channel == 1.0 else horizontal_frozen
    channels[0].frozen, channels[1].frozen = horizontal_frozen, horizontal_frozen
    channels[2].frozen = vertical_frozen
    channels[3].frozen, channels[4].frozen, channels[5].frozen = sat_roll, sat_pitch, sat_yaw
    advance_states(gains, dt_s, c.period_s, new_states, channels)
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
        out_row[AT.position_desired_m + j] = position_d[j]
        out_row[AT.velocity_desired_mps + j] = velocity_d[j]
        out_row[AT.position_m + j] = position[j]
    out_row[AT.euler_desired_rad], out_row[AT.euler_desired_rad + 1] = roll_d, pitch_d
    out_row[AT.euler_desired_rad + 2] = stage.yaw_d
    out_row[AT.euler_rad], out_row[AT.euler_rad + 1] = stage.roll, stage.pitch
    out_row[AT.euler_rad + 2] = stage.yaw
    out_row[AT.virtual_accel_mps2], out_row[AT.virtual_accel_mps2 + 1] = ux, uy
    out_row[AT.virtual_accel_mps2 + 2] = uz
    for j in range(6):
        out_row[AT.surface + j] = channels[j].surface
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
        roll_d, pitch_d, stage.yaw_d)
    if commit:
        states[:] = new_states
        memory.filters[:, :] = new_filters
    return OK


@kernel
def controller_step(memory: ControllerMemory, t_s: float, state: np.void, reference: np.void,
                    step_s: float, out_row: np.ndarray, out_quat: np.ndarray) -> int:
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
    c = memory.constants[0]
    held = step_s > c.max_step_s
    if held:
        dt_s, row = 0.0, -1
    elif step_s == c.period_s:
        dt_s, row = step_s, 0
    elif step_s == memory.filter_coefficients[1, 0]:
        dt_s, row = step_s, 1
    else:
        return FILTER_STEP_UNKNOWN
    predicting = c.odometry_delay_s > 0.0
    # The rotor fault observer (core.controllers.fault) on the memory's scratch copy of its
    # record, committed with an accepted answer: it reads the odometry as it came.
    memory.fault_scratch[0] = memory.fault[0]
    rotors = memory.fault_scratch[0]
    if math.isfinite(state_sum(state, 0.0)):
        observe_rotors(rotors, state, dt_s == c.period_s, c.period_s)
    on_three = spinning(rotors)
    attitude_states = np.empty((3, 3))
    for i in range(3):
        channel = memory.states[3 + i]
        attitude_states[i, 0] = channel.integral
        attitude_states[i, 1] = channel.k_hat
        attitude_states[i, 2] = channel.sigma_hat
    bias = np.empty(6)
    if predicting:
        if not math.isfinite(state_sum(state, 0.0)):
            return STATE_NONFINITE
        observe_bias(memory, state, dt_s == c.period_s, bias)
        flown = memory.predicted[0]
        predict_state(memory, bias, state, flown)
        if not math.isfinite(state_sum(flown, 0.0)):   # finite odometry the model cannot fly
            return LAW_NONFINITE
        status = law_step(memory, t_s, flown, reference, dt_s, row, not held, out_row,
                          out_quat)
        if status == OK:
            reallocate(rotors, flown, out_row[AT.virtual_accel_mps2:AT.virtual_accel_mps2 + 3],
                       out_row[AT.inputs:AT.inputs + 4])
    else:
        status = law_step(memory, t_s, state, reference, dt_s, row, not held, out_row,
                          out_quat)
        if status == OK:
            reallocate(rotors, state, out_row[AT.virtual_accel_mps2:AT.virtual_accel_mps2 + 3],
                       out_row[AT.inputs:AT.inputs + 4])
    if status != OK:
        return status
    if on_three:
        # The law's attitude channels are off while the vehicle spins: their states wait
        # for the return as they were.
        for i in range(3):
            channel = memory.states[3 + i]
            channel.integral = attitude_states[i, 0]
            channel.k_hat = attitude_states[i, 1]
            channel.sigma_hat = attitude_states[i, 2]
    report(rotors, out_row)
    memory.fault[0] = memory.fault_scratch[0]
    if held:
        memory.counters[0].held += 1
    if predicting:
        # The log keeps the odometry as it came (what the vehicle was measured at); the law
        # acted on the prediction.
        for j in range(3):
            out_row[AT.position_m + j] = state.position_m[j]
        quat = state.quaternion_wxyz
        roll, pitch, yaw = quat_to_euler_kernel(quat[0], quat[1], quat[2], quat[3])
        out_row[AT.euler_rad], out_row[AT.euler_rad + 1], out_row[AT.euler_rad + 2] = \
            roll, pitch, yaw
        # Every answer, a held one too, is a command the vehicle flies: the next predictions
        # fly it too.
        remember(memory, bias, state, out_row[AT.inputs:AT.inputs + 4])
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
    from anfitsmc_ros.core.internals import INTERNALS_SIZE
    from anfitsmc_ros.core.types import REFERENCE_RECORD, STATE_RECORD
    states, references = np.zeros(1, STATE_RECORD), np.zeros(1, REFERENCE_RECORD)
    states[0]['quaternion_wxyz'][0] = 1.0
    row, quat = np.zeros(INTERNALS_SIZE), np.zeros(4)
    for name in registry.names() if names is None else names:
        memory = ControllerMemory.zeros(registry.get(name).dtype, history_rows=2)
        controller_step(memory, 0.0, states[0], references[0], 1.0, row, quat)
        law_step(memory, 0.0, states[0], references[0], 0.0, -1, False, row, quat)
    delay_periods(0.0, 1.0)
    filter_step(memory.filters[0], memory.filter_coefficients[0], 0.0, True)
    allocate((0.0, 0.0, 0.0), 0.0, 1.0, 9.81, (0.0, 1.0), 0.5, 1.0)
    limit_torques(1.0, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0, 0.0), (0.0, 1.0))
    quat_to_euler_kernel(1.0, 0.0, 0.0, 0.0)
    euler_rates_from_body_rates_kernel(0.0, 0.0, 0.0, 0.0, 0.0)
    euler_to_quat_kernel(0.0, 0.0, 0.0)
    wrap_angle(0.0)
    sliding.sig(0.5, 0.5)
    sliding.floored_power(0.5, -0.5, 0.1)
    sliding.abs_power(0.5, 0.5)
