# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Flight modes of PX4 and ArduPilot Copter as they appear in HEARTBEAT.custom_mode.

PX4 packs its main mode in bits 16..23 and its sub mode (AUTO.*) in bits 24..31 of custom_mode;
ArduPilot Copter sends its mode number directly. Mode requests go as MAV_CMD_DO_SET_MODE with
param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (1), param2 = main mode (PX4) or mode number
(ArduPilot), param3 = PX4 sub mode.
"""
from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

PX4 = 'px4'
ARDUPILOT = 'ardupilot'
#: The autopilots the simulated vehicle can behave as (and the bridge knows).
PROFILES = (PX4, ARDUPILOT)
#: HEARTBEAT.autopilot -> firmware flavour.
AUTOPILOT_FLAVOURS = {mavlink.MAV_AUTOPILOT_PX4: PX4,
                      mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: ARDUPILOT}

PX4_MAIN_MANUAL = 1
PX4_MAIN_POSCTL = 3
PX4_MAIN_AUTO = 4
PX4_MAIN_OFFBOARD = 6
PX4_SUB_AUTO_LOITER = 3
PX4_SUB_AUTO_LAND = 6
PX4_MAIN_NAMES = {1: 'MANUAL', 2: 'ALTCTL', 3: 'POSCTL', 4: 'AUTO', 5: 'ACRO', 6: 'OFFBOARD',
                  7: 'STABILIZED', 8: 'RATTITUDE'}
PX4_AUTO_NAMES = {1: 'READY', 2: 'TAKEOFF', 3: 'LOITER', 4: 'MISSION', 5: 'RTL', 6: 'LAND'}

APM_STABILIZE = 0
APM_ALT_HOLD = 2
APM_GUIDED = 4
APM_LOITER = 5
APM_LAND = 9
APM_GUIDED_NOGPS = 20
APM_NAMES = {0: 'STABILIZE', 2: 'ALT_HOLD', 3: 'AUTO', 4: 'GUIDED', 5: 'LOITER', 6: 'RTL',
             9: 'LAND', 16: 'POSHOLD', 17: 'BRAKE', 20: 'GUIDED_NOGPS'}
#: Modes the bridge may request on ArduPilot for offboard control.
APM_OFFBOARD_MODES = {'guided': APM_GUIDED, 'guided_nogps': APM_GUIDED_NOGPS}


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT.custom_mode of a PX4 main/sub mode."""
    return (int(main) << 16) | (int(sub) << 24)


def px4_mode_parts(custom_mode: int) -> tuple[int, int]:
    """Split a PX4 custom_mode into (main, sub)."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


def mode_name(flavour: str, custom_mode: int) -> str:
    """Readable mode name (``OFFBOARD``, ``AUTO.LAND``, ``GUIDED_NOGPS``, ``MODE(42)``)."""
    if flavour == PX4:
        main, sub = px4_mode_parts(custom_mode)
        name = PX4_MAIN_NAMES.get(main, f'MODE({main})')
        if main == PX4_MAIN_AUTO:
            name += '.' + PX4_AUTO_NAMES.get(sub, str(sub))
        return name
    if flavour == ARDUPILOT:
        return APM_NAMES.get(int(custom_mode), f'MODE({int(custom_mode)})')
    return f'MODE({int(custom_mode)})'


def result_name(result: int) -> str:
    """MAV_RESULT name of a COMMAND_ACK result (``MAV_RESULT_DENIED``)."""
    entry = mavlink.enums['MAV_RESULT'].get(int(result))
    return entry.name if entry is not None else f'MAV_RESULT({int(result)})'


def command_name(command: int) -> str:
    """MAV_CMD name of a command id (``MAV_CMD_DO_SET_MODE``)."""
    entry = mavlink.enums['MAV_CMD'].get(int(command))
    return entry.name if entry is not None else f'MAV_CMD({int(command)})'


#: GUID_OPTIONS bit 3 (8): ArduPilot reads SET_ATTITUDE_TARGET.thrust as thrust, not climb rate.
GUID_OPTIONS_THRUST = 8
#: ArduPilot Copter BRAKE: one of the holding modes.
APM_BRAKE = 17


# --- the companion's requests ---------------------------------------------------------------

def offboard_mode_name(flavour: str, ardupilot_mode: str) -> str:
    """Return the mode the companion flies in: ``OFFBOARD``, ``GUIDED`` or ``GUIDED_NOGPS``."""
    if flavour == ARDUPILOT:
        return APM_NAMES[APM_OFFBOARD_MODES[ardupilot_mode]]
    return 'OFFBOARD'


def offboard_mode_params(flavour: str, ardupilot_mode: str) -> tuple:
    """MAV_CMD_DO_SET_MODE params 1.. that request the offboard mode."""
    flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if flavour == ARDUPILOT:
        return (flag, APM_OFFBOARD_MODES[ardupilot_mode])
    return (flag, PX4_MAIN_OFFBOARD)


def hold_mode_params(flavour: str, ardupilot_mode: str) -> tuple:
    """MAV_CMD_DO_SET_MODE params of a position hold: AUTO.LOITER, LOITER (ALT_HOLD no GPS)."""
    flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if flavour == ARDUPILOT:
        return (flag, APM_ALT_HOLD if ardupilot_mode == 'guided_nogps' else APM_LOITER)
    return (flag, PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER)


# --- the autopilot's side (the simulated vehicle) -------------------------------------------

OFFBOARD = 'offboard'
LAND = 'land'
HOLD = 'hold'


def requested_mode(profile: str, param2: float, param3: float) -> tuple[str, int] | None:
    """Decode what a DO_SET_MODE (custom mode) asks of an autopilot: ``(kind, custom_mode)``.

    ``kind`` is :data:`OFFBOARD`, :data:`LAND` or :data:`HOLD`; None for a mode this autopilot
    does not fly.
    """
    if profile == PX4:
        main, sub = int(param2), int(param3)
        if main == PX4_MAIN_OFFBOARD:
            return OFFBOARD, px4_custom_mode(main)
        if main == PX4_MAIN_AUTO and sub == PX4_SUB_AUTO_LAND:
            return LAND, px4_custom_mode(main, sub)
        if main in (PX4_MAIN_POSCTL, PX4_MAIN_AUTO):
            return HOLD, px4_custom_mode(main, sub)
        return None
    number = int(param2)
    if number in (APM_GUIDED, APM_GUIDED_NOGPS):
        return OFFBOARD, number
    if number == APM_LAND:
        return LAND, number
    if number in (APM_LOITER, APM_ALT_HOLD, APM_BRAKE):
        return HOLD, number
    return None


def is_offboard(profile: str, custom_mode: int) -> bool:
    """Return True in PX4 OFFBOARD or ArduPilot GUIDED / GUIDED_NOGPS."""
    if profile == PX4:
        return px4_mode_parts(custom_mode)[0] == PX4_MAIN_OFFBOARD
    return custom_mode in (APM_GUIDED, APM_GUIDED_NOGPS)


def land_mode(profile: str) -> int:
    """custom_mode of landing: PX4 AUTO.LAND, ArduPilot LAND."""
    if profile == PX4:
        return px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_LAND)
    return APM_LAND


def start_mode(profile: str) -> int:
    """custom_mode of a vehicle just powered on: PX4 POSCTL, ArduPilot LOITER."""
    return px4_custom_mode(PX4_MAIN_POSCTL) if profile == PX4 else APM_LOITER


def loiter_mode(profile: str) -> int:
    """custom_mode of the position hold a failsafe enters: PX4 AUTO.LOITER, ArduPilot LOITER."""
    if profile == PX4:
        return px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER)
    return APM_LOITER
