# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated autopilot's flight modes: which it flies, when it arms, what each one does.

The mode table, what each mode does without sticks and the arming checks modelled:
docs/HARDWARE.md, section 7.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.frames import euler_to_quat
from anfitsmc_ros.mavlink import modes

POSITION = 'position'
ALTITUDE = 'altitude'
STABILIZE = 'stabilize'
OFFBOARD = modes.OFFBOARD
LAND = modes.LAND
RTL = 'rtl'
#: Below this height above the ground (m) and vertical speed (m/s) the vehicle is on the ground.
GROUND_HEIGHT_M = 0.05
GROUND_SPEED_MPS = 0.3
#: RTL moves on when within this of its climb height / of home (m) and slower than this (m/s).
RTL_REACHED_M = 0.3
RTL_SETTLED_MPS = 0.3


@dataclass(frozen=True)
class Mode:
    """One flight mode of one firmware."""

    name: str
    custom_mode: int
    behaviour: str
    needs_position: bool
    can_arm: bool


def _px4(name: str, main: int, sub: int, behaviour: str, needs_position: bool,
         can_arm: bool) -> Mode:
    return Mode(name, modes.px4_custom_mode(main, sub), behaviour, needs_position, can_arm)


#: profile -> the modes it flies.
MODES = {
    modes.PX4: (
        _px4('POSCTL', modes.PX4_MAIN_POSCTL, 0, POSITION, True, True),
        _px4('ALTCTL', 2, 0, ALTITUDE, False, True),
        _px4('AUTO.LOITER', modes.PX4_MAIN_AUTO, modes.PX4_SUB_AUTO_LOITER, POSITION, True,
             True),
        _px4('OFFBOARD', modes.PX4_MAIN_OFFBOARD, 0, OFFBOARD, False, True),
        _px4('AUTO.LAND', modes.PX4_MAIN_AUTO, modes.PX4_SUB_AUTO_LAND, LAND, False, False),
        _px4('AUTO.RTL', modes.PX4_MAIN_AUTO, 5, RTL, True, False),
    ),
    modes.ARDUPILOT: (
        Mode('STABILIZE', modes.APM_STABILIZE, STABILIZE, False, True),
        Mode('ALT_HOLD', modes.APM_ALT_HOLD, ALTITUDE, False, True),
        Mode('GUIDED', modes.APM_GUIDED, OFFBOARD, True, True),
        Mode('LOITER', modes.APM_LOITER, POSITION, True, True),
        Mode('RTL', 6, RTL, True, False),
        Mode('LAND', modes.APM_LAND, LAND, False, False),
        Mode('BRAKE', modes.APM_BRAKE, POSITION, True, False),
        Mode('GUIDED_NOGPS', modes.APM_GUIDED_NOGPS, OFFBOARD, False, True),
    ),
}


class AutopilotModes:
    """The mode and arming rules of one profile, and what the non-offboard modes fly.

    Parameters
    ----------
    config : SimConfig
        Read live (``position_estimate``, ``rtl_altitude_m``, ``land_speed_mps``, ...).
    loops : InnerLoops
        The autopilot's loops.
    """

    def __init__(self, config, loops):
        self.config = config
        self.profile = config.profile
        self.loops = loops
        self._by_custom = {m.custom_mode: m for m in MODES[self.profile]}
        self.rtl_phase = 'climb'

    def mode(self, custom_mode: int) -> Mode | None:
        """Return the Mode of a custom_mode, None for one this profile does not fly."""
        return self._by_custom.get(int(custom_mode))

    def requested(self, main: int, sub: int) -> Mode | None:
        """Return the Mode a MAV_CMD_DO_SET_MODE (custom mode) asks for, None if not flown.

        ``main`` and ``sub`` are param2 and param3 read as integers (the caller reads NaN as
        none); PX4's main and sub modes are bytes, so a number outside 0..255 is no mode.
        """
        if self.profile == modes.PX4:
            sub = sub if main == modes.PX4_MAIN_AUTO else 0
            if not (0 <= main <= 0xFF and 0 <= sub <= 0xFF):
                return None
            return self.mode(modes.px4_custom_mode(main, sub))
        return self.mode(main)

    def refused_result(self) -> int:
        """Return the MAV_RESULT of a refused mode change or arming, as the firmware acks."""
        return (mavlink.MAV_RESULT_TEMPORARILY_REJECTED if self.profile == modes.PX4
                else mavlink.MAV_RESULT_FAILED)

    def entry_refusal(self, mode: Mode) -> int | None:
        """MAV_RESULT refusing to enter ``mode`` (no position estimate), None if allowed."""
        if mode.needs_position and not self.config.position_estimate:
            return (mavlink.MAV_RESULT_DENIED if self.profile == modes.PX4
                    else mavlink.MAV_RESULT_FAILED)
        return None

    def arm_refusal(self, custom_mode: int) -> str | None:
        """Why arming is refused in this mode (the STATUSTEXT), None if it may arm."""
        mode = self.mode(custom_mode)
        prefix = 'Arming denied: ' if self.profile == modes.PX4 else 'Arm: '
        if mode is None or not mode.can_arm:
            return prefix + 'Mode not armable'
        if mode.needs_position and not self.config.position_estimate:
            return prefix + 'Need Position Estimate'
        return None

    def entered(self, custom_mode: int) -> None:
        """Note that a mode was entered: RTL starts from its climb."""
        self.rtl_phase = 'climb'

    def landing(self, custom_mode: int) -> bool:
        """Tell whether the vehicle descends to land: LAND, or RTL's last phase."""
        mode = self.mode(custom_mode)
        if mode is None:
            return False
        return mode.behaviour == LAND or (mode.behaviour == RTL and self.rtl_phase == 'land')

    def on_ground(self, st, flying: bool) -> bool:
        """Tell whether the vehicle stands on the ground (or is not flying at all)."""
        height_m = float(st.position_m[2]) - self.config.ground_z_m
        return not flying or (height_m < GROUND_HEIGHT_M
                              and abs(float(st.velocity_mps[2])) < GROUND_SPEED_MPS)

    def landed_state(self, st, armed: bool, flying: bool, custom_mode: int) -> int:
        """EXTENDED_SYS_STATE.landed_state from the physics and the mode."""
        if not armed or self.on_ground(st, flying):
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.landing(custom_mode):
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR

    def inputs(self, st, custom_mode: int, hold_position_m, hold_yaw_rad: float) -> list[float]:
        """Return the plant inputs [U1..U4] of a non-offboard mode."""
        mode = self.mode(custom_mode)
        behaviour = mode.behaviour if mode is not None else POSITION
        loops = self.loops
        cfg = self.config
        level = euler_to_quat(0.0, 0.0, hold_yaw_rad)
        if behaviour == STABILIZE:
            return loops.attitude(st, level, loops.thrust_from_norm(cfg.hover_thrust))
        if behaviour == ALTITUDE:
            climb_mps = cfg.position_gain_per_s2[2] * (hold_position_m[2] - st.position_m[2])
            return loops.attitude(st, level, loops.climb_rate_thrust(st, climb_mps))
        if behaviour == RTL:
            return self._rtl(st, hold_position_m, hold_yaw_rad)
        if self.landing(custom_mode):
            return self._land(st, hold_position_m, hold_yaw_rad)
        return loops.position(st, np.asarray(hold_position_m, dtype=float), np.zeros(3),
                              hold_yaw_rad, False)

    def _land(self, st, over_m, yaw_rad: float) -> list[float]:
        target = np.array(over_m, dtype=float)
        target[2] = st.position_m[2]
        velocity_sp = np.array([0.0, 0.0, -self.config.land_speed_mps])
        return self.loops.position(st, target, velocity_sp, yaw_rad, True)

    def _rtl(self, st, entry_m, yaw_rad: float) -> list[float]:
        cfg = self.config
        height_m = max(float(entry_m[2]), cfg.ground_z_m + cfg.rtl_altitude_m)
        speed = float(np.linalg.norm(st.velocity_mps))
        if self.rtl_phase == 'climb':
            target = np.array([entry_m[0], entry_m[1], height_m])
            if abs(height_m - float(st.position_m[2])) < RTL_REACHED_M:
                self.rtl_phase = 'return'
        if self.rtl_phase == 'return':
            target = np.array([0.0, 0.0, height_m])
            if (np.linalg.norm(np.asarray(st.position_m[:2])) < RTL_REACHED_M
                    and speed < RTL_SETTLED_MPS):
                self.rtl_phase = 'land'
        if self.rtl_phase == 'land':
            return self._land(st, np.zeros(3), yaw_rad)
        return self.loops.position(st, target, np.zeros(3), yaw_rad, False)
