# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The attitude stage every law flies unless it declares its own (``registry.Law.attitude``).

Allocation of the position stage's acceleration to thrust and desired roll/pitch, the command
filter, the law's per-channel kernel on roll, pitch and yaw (Euler angles), and the torque
assembly U = J (a - H qa qb) (docs/CONTROL_LAW.md#allocation); and :func:`attitude_stage`,
which numba resolves to the law's own stage or this one when it compiles the update.
"""
from __future__ import annotations

import numpy as np
from numba.extending import overload

from anfitsmc_ros.core.controllers.allocation import allocate
from anfitsmc_ros.core.controllers.command_filter import filter_step
from anfitsmc_ros.core.controllers.layout import ControllerMemory
from anfitsmc_ros.core.controllers.registry import channel_law, law_of_record, memory_gains_type
from anfitsmc_ros.core.frames import wrap_angle
from anfitsmc_ros.core.jit import kernel


@kernel
def per_channel_attitude(memory: ControllerMemory, filter_row: int, filters: np.ndarray,
                         state: np.void, reference: np.void, stage: np.void) -> int:
    """Fill ``stage``'s outputs and channels 3-5 of ``memory.channels``; 0 or a refusal status.

    ``stage`` is the ``layout.ATTITUDE_STAGE`` record, ``filters`` the command filters to step
    (the update's scratch copy).
    """
    gains, states, channels = memory.gains, memory.states, memory.channels
    c = memory.constants[0]
    roll, pitch, yaw = stage.roll, stage.pitch, stage.yaw
    droll, dpitch, dyaw = stage.roll_rate, stage.pitch_rate, stage.yaw_rate
    # The tilt is realised an attitude-loop lag later; a spinning vehicle turns meanwhile.
    heading = yaw + c.heading_lead_s * dyaw
    thrust_n, roll_cmd, pitch_cmd, sat_thrust, sat_tilt = allocate(
        (stage.ux, stage.uy, stage.uz), heading, c.mass_kg, c.gravity_mps2,
        (c.thrust_min_n, c.thrust_max_n), c.tilt_max_rad, c.vertical_floor_mps2)
    if filters[0, 3] == 0.0:
        # Bumpless engagement: the desired attitude starts where the vehicle is and moves to
        # the allocation's command through the filter, so the first update does not put a
        # step of up to tilt_max into the attitude errors.
        filters[0, 0], filters[0, 1], filters[0, 2] = roll, droll, 0.0
        filters[1, 0], filters[1, 1], filters[1, 2] = pitch, dpitch, 0.0
        filters[0, 3] = filters[1, 3] = 1.0
    move = filter_row >= 0
    row = filter_row if move else 0
    filter_step(filters[0], memory.filter_coefficients[row], roll_cmd, move)
    filter_step(filters[1], memory.filter_coefficients[row], pitch_cmd, move)
    roll_d, droll_d, ddroll_d = filters[0, 0], filters[0, 1], filters[0, 2]
    pitch_d, dpitch_d, ddpitch_d = filters[1, 0], filters[1, 1], filters[1, 2]
    yaw_d, dyaw_d, ddyaw_d = (reference.yaw_rad, reference.yaw_rate_radps,
                              reference.yaw_acceleration_radps2)

    e3, e4 = roll_d - roll, pitch_d - pitch
    e5 = wrap_angle(yaw_d - yaw)
    de3, de4, de5 = droll_d - droll, dpitch_d - dpitch, dyaw_d - dyaw
    roll_c, pitch_c, yaw_c = channels[3], channels[4], channels[5]
    a3, roll_c.surface, roll_c.aux, status = channel_law(gains[3], states[3], e3, de3,
                                                         ddroll_d, droll)
    if status:
        return status
    a4, pitch_c.surface, pitch_c.aux, status = channel_law(gains[4], states[4], e4, de4,
                                                           ddpitch_d, dpitch)
    if status:
        return status
    a5, yaw_c.surface, yaw_c.aux, status = channel_law(gains[5], states[5], e5, de5, ddyaw_d,
                                                       dyaw)
    if status:
        return status
    roll_c.error, pitch_c.error, yaw_c.error = e3, e4, e5
    roll_c.rate, pitch_c.rate, yaw_c.rate = droll, dpitch, dyaw
    # U = J (a - H qa qb): the model adds H qa qb, the law cancels it.
    stage.thrust_n = thrust_n
    stage.roll_nm = c.scale_roll * (a3 - c.gyro_roll * dpitch * dyaw)
    stage.pitch_nm = c.scale_pitch * (a4 - c.gyro_pitch * droll * dyaw)
    stage.yaw_nm = c.scale_yaw * (a5 - c.gyro_yaw * droll * dpitch)
    stage.roll_d, stage.pitch_d, stage.yaw_d = roll_d, pitch_d, yaw_d
    stage.roll_rate_d, stage.pitch_rate_d = droll_d, dpitch_d
    stage.thrust_saturated, stage.tilt_saturated = sat_thrust, sat_tilt
    return 0


def attitude_stage(memory, filter_row, filters, state, reference, stage):
    """Run the attitude stage of the law owning ``memory.gains``' records (compiled code only)."""
    raise NotImplementedError('attitude_stage is resolved by numba when it compiles the update')


@overload(attitude_stage)
def _attitude_stage(memory, filter_row, filters, state, reference, stage):
    own = law_of_record(memory_gains_type(memory).dtype).attitude
    run = per_channel_attitude if own is None else own

    def implementation(memory, filter_row, filters, state, reference, stage):
        return run(memory, filter_row, filters, state, reference, stage)
    return implementation
