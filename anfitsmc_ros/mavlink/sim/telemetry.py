# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""What the simulated vehicle sends: its HEARTBEAT and its telemetry of a state (NED/FRD)."""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.frames import quat_to_rotation_matrix
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.frames import enu_to_ned, flu_to_frd, quat_enu_flu_to_ned_frd


def heartbeat(profile: str, armed: bool, custom_mode: int):
    """The vehicle's HEARTBEAT: base_mode flags, custom_mode of the profile."""
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    autopilot = (mavlink.MAV_AUTOPILOT_PX4 if profile == modes.PX4
                 else mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    status = mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, autopilot, base,
                                             custom_mode, status, 3)


def telemetry_message(msg_id: int, st: VehicleState, t_ms: int, odometry_child_frame: str):
    """LOCAL_POSITION_NED, ATTITUDE_QUATERNION or ODOMETRY of a state (NED/FRD).

    ``odometry_child_frame`` (``body_frd`` or ``local_ned``) is the frame of ODOMETRY's velocity.
    """
    # Only the conversions the message needs: this runs for every message sent.
    p = enu_to_ned(st.position_m)
    if msg_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        v = enu_to_ned(st.velocity_mps)
        return mavlink.MAVLink_local_position_ned_message(t_ms, *(float(x) for x in p),
                                                          *(float(x) for x in v))
    q = quat_enu_flu_to_ned_frd(st.quaternion_wxyz)
    w = flu_to_frd(st.body_rates_radps)
    if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
        return mavlink.MAVLink_attitude_quaternion_message(
            t_ms, *(float(x) for x in q), *(float(x) for x in w), [0.0, 0.0, 0.0, 0.0])
    if odometry_child_frame == 'body_frd':
        child = mavlink.MAV_FRAME_BODY_FRD
        v = flu_to_frd(quat_to_rotation_matrix(st.quaternion_wxyz).T @ st.velocity_mps)
    else:
        child = mavlink.MAV_FRAME_LOCAL_NED
        v = enu_to_ned(st.velocity_mps)
    nan21 = [math.nan] * 21
    return mavlink.MAVLink_odometry_message(
        t_ms * 1000, mavlink.MAV_FRAME_LOCAL_NED, child, *(float(x) for x in p),
        [float(x) for x in q], *(float(x) for x in v), *(float(x) for x in w),
        nan21, nan21, 0, mavlink.MAV_ESTIMATOR_TYPE_NAIVE, 100)
