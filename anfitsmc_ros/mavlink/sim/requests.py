# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated vehicle's answers to message requests, and the messages it streams.

Commands: MAV_CMD_SET_MESSAGE_INTERVAL (:class:`~.streams.StreamSchedule`),
MAV_CMD_GET_MESSAGE_INTERVAL (MESSAGE_INTERVAL), MAV_CMD_REQUEST_MESSAGE (COMMAND_ACK
ACCEPTED, then the message once; UNSUPPORTED for one it never sends), MAV_CMD_GET_HOME_POSITION
and MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (the same as a REQUEST_MESSAGE of HOME_POSITION /
AUTOPILOT_VERSION).
"""
from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.sim import telemetry
from anfitsmc_ros.mavlink.sim.config import TELEMETRY_IDS
from anfitsmc_ros.mavlink.wire import whole

COMMANDS = (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
            mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_GET_HOME_POSITION,
            mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES)
#: AUTOPILOT_VERSION.capabilities: what a client may use (PX4 packs its integer parameters
#: bytewise, ArduPilot C-casts them).
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT)
PARAM_ENCODING = {modes.PX4: mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
                  modes.ARDUPILOT: mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST}
#: Messages a REQUEST_MESSAGE can ask for besides the streamed ones.
ON_REQUEST = (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,)


def command(sim, msg) -> None:
    """Answer one of :data:`COMMANDS` (COMMAND_ACK first, then what it asks for).

    A message id that is NaN ("unused"), infinite or out of range names no message: DENIED
    for the interval commands (the firmwares' answer to an id they do not stream),
    UNSUPPORTED for REQUEST_MESSAGE.
    """
    cmd = msg.command
    if cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
        mid = whole(msg.param1)
        sim._ack(msg, mavlink.MAV_RESULT_DENIED if mid is None
                 else sim.streams.set_interval(mid, msg.param2))
    elif cmd == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
        mid = whole(msg.param1)
        if mid not in sim.streams.intervals_s:
            sim._ack(msg, mavlink.MAV_RESULT_DENIED)
            return
        sim._ack(msg, mavlink.MAV_RESULT_ACCEPTED)
        sim._send(mavlink.MAVLink_message_interval_message(mid, sim.streams.interval_us(mid)))
    else:
        if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            mid = whole(msg.param1)
        elif cmd == mavlink.MAV_CMD_GET_HOME_POSITION:
            mid = mavlink.MAVLINK_MSG_ID_HOME_POSITION
        else:
            mid = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        if mid not in TELEMETRY_IDS.values() and mid not in ON_REQUEST:
            sim._ack(msg, mavlink.MAV_RESULT_UNSUPPORTED)
            return
        sim._ack(msg, mavlink.MAV_RESULT_ACCEPTED)
        t_ms = sim.time_boot_ms()
        sim._send(stream_message(sim, mid, sim.state(), t_ms))


def stream_message(sim, msg_id: int, st, t_ms: int):
    """Return the message ``msg_id`` of the vehicle now (state ``st``, ``t_ms`` since boot)."""
    cfg = sim.config
    home = (cfg.home_lat_deg, cfg.home_lon_deg, cfg.home_alt_m)
    if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE:
        return telemetry.attitude(st, t_ms)
    if msg_id == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
        return telemetry.global_position_int(st, t_ms, home, cfg.ground_z_m)
    if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
        return telemetry.home_position(home, cfg.ground_z_m)
    if msg_id == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
        return telemetry.extended_sys_state(sim.autopilot.landed_state(
            st, sim.armed, sim.flying, sim.custom_mode))
    if msg_id == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
        return telemetry.sys_status(sim.battery, cfg.position_estimate)
    if msg_id == mavlink.MAVLINK_MSG_ID_BATTERY_STATUS:
        return telemetry.battery_status(sim.battery)
    if msg_id == mavlink.MAVLINK_MSG_ID_GPS_RAW_INT:
        return telemetry.gps_raw_int(st, t_ms, home, cfg.position_estimate)
    if msg_id == mavlink.MAVLINK_MSG_ID_VFR_HUD:
        hover_pct = int(round(100.0 * cfg.hover_thrust)) if sim.armed else 0
        return telemetry.vfr_hud(st, home, hover_pct)
    if msg_id == TELEMETRY_IDS['EKF_STATUS_REPORT']:
        return telemetry.ekf_status_report(cfg.position_estimate)
    if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
        return mavlink.MAVLink_autopilot_version_message(
            CAPABILITIES | PARAM_ENCODING[cfg.profile], 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
            0, 0, cfg.system_id)
    return telemetry.telemetry_message(msg_id, st, t_ms, cfg.odometry_child_frame)
