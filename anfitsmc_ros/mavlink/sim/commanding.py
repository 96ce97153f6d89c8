# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated vehicle's answers to what the companion sends: setpoints, commands, modes.

:class:`VehicleCommands` is the part of :class:`~anfitsmc_ros.mavlink.sim.vehicle.VehicleSim`
that reads an incoming message and applies the autopilot's rules for it (arming, takeoff, mode
changes, which setpoints count); the rules are in docs/HARDWARE.md, section 7.
"""
from __future__ import annotations

import math

import numpy as np

import anfitsmc_ros.mavlink  # noqa: F401  (MAVLink 2 before mavutil loads a dialect)
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.frames import quat_to_euler
from anfitsmc_ros.core.timebase import NS_PER_S
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.sim import requests
from anfitsmc_ros.mavlink.wire import whole

DISARM_FORCE_MAGIC = 21196       # MAV_CMD_COMPONENT_ARM_DISARM param2 that forces a disarm
#: ArduPilot's Quaternion::is_unit_length tolerance: an attitude target further from unit norm
#: is ill-defined and ignored (PX4 ignores a degenerate one too: it cannot be normalised).
UNIT_QUATERNION_TOLERANCE = 1e-3
#: What a MAV_CMD_COMPONENT_ARM_DISARM param1 other than exactly 1 (arm) or 0 (disarm) gets:
#: PX4's commander denies it, ArduPilot's GCS answers UNSUPPORTED.
ARM_PARAM_REFUSAL = {modes.PX4: mavlink.MAV_RESULT_DENIED,
                     modes.ARDUPILOT: mavlink.MAV_RESULT_UNSUPPORTED}
#: A setpoint gap longer than this (s) starts a new stream (PX4 needs more than 2 Hz).
STREAM_GAP_S = 0.5


class VehicleCommands:
    """Message dispatch and the command, arming and mode rules of the simulated vehicle.

    A mixin of ``VehicleSim``: it reads and sets the vehicle's state (``config``, ``armed``,
    ``custom_mode``, the setpoint and hold targets, ``counters``) and calls its plant, clock and
    send methods (``state``, ``_new_plant``, ``_clock``, ``time_boot_ms``, ``_send``,
    ``_statustext``, ``end_step``).
    """

    def _handle(self, msg) -> None:
        kind = msg.get_type()
        target = getattr(msg, 'target_system', self.config.system_id)
        if target not in (0, self.config.system_id):
            return
        component = getattr(msg, 'target_component', 0)
        if component not in (0, self.config.component_id):
            # Another component of this system (a camera, a gimbal): PX4 and ArduPilot leave
            # it to that component and neither execute nor acknowledge it.
            self.counters['commands_not_for_us'] += kind in ('COMMAND_LONG', 'COMMAND_INT')
            return
        now_s = self._clock()
        if kind in ('COMMAND_LONG', 'COMMAND_INT'):
            self._command(msg)
        elif kind == 'SET_ATTITUDE_TARGET':
            self._setpoint('attitude_target', msg, now_s)
        elif self.params.handle(msg):
            pass
        elif kind == 'REQUEST_DATA_STREAM' and self.config.profile == modes.ARDUPILOT:
            self.streams.request_data_stream(msg.req_stream_id, msg.req_message_rate,
                                             bool(msg.start_stop))
        elif kind == 'SET_ACTUATOR_CONTROL_TARGET':
            if self.config.profile == modes.PX4 and msg.group_mlx == 0:
                self._setpoint('actuator', msg, now_s)

    def _setpoint(self, kind: str, msg, now_s: float) -> None:
        values = list(msg.q) + [msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate,
                                msg.thrust] if kind == 'attitude_target' else list(msg.controls)
        if not all(math.isfinite(v) for v in values):
            self.counters['bad_frames'] += 1
            return
        if (kind == 'attitude_target'
                and not msg.type_mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE):
            norm = math.sqrt(sum(v * v for v in msg.q))
            if abs(norm - 1.0) > UNIT_QUATERNION_TOLERANCE:
                self._ignore_setpoint(f'SET_ATTITUDE_TARGET.q has norm {norm:.3g}, '
                                      f'not 1 within {UNIT_QUATERNION_TOLERANCE:g}')
                return
        if self.lockstep and _answered_ms(kind, msg) != self.time_boot_ms():
            # Lockstep: only the answer to this step counts (a late copy of an earlier one,
            # or a re-send, changes nothing).
            self.counters['setpoints_stale'] += 1
            return
        self.counters['setpoints'] += 1
        self._last_setpoint_good = True
        if self.last_setpoint_s is None or now_s - self.last_setpoint_s > STREAM_GAP_S:
            self.stream_start_s = now_s     # a gap starts a new stream (PX4 needs > 2 Hz)
        self.last_setpoint_s = now_s
        self.setpoint = (kind, msg, now_s)
        self.guided_target_m = None      # an attitude target takes over from a takeoff

    def _ignore_setpoint(self, reason: str) -> None:
        # Ignored as the firmwares ignore it: the last good setpoint (or the mode's fallback)
        # flies on. Told once per run of bad setpoints, counted every time.
        first = self.counters['setpoints_ignored'] == 0 or self._last_setpoint_good
        self.counters['setpoints_ignored'] += 1
        self._last_setpoint_good = False
        if first:
            self._on_event({'event': 'setpoint_ignored', 'reason': reason})

    # --- commands -----------------------------------------------------------------------------

    def _ack(self, msg, result: int) -> None:
        # Addressed to the sender, as PX4 and ArduPilot address theirs.
        self._send(mavlink.MAVLink_command_ack_message(
            msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))

    def _command(self, msg) -> None:
        self.counters['commands'] += 1
        cmd = msg.command
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self.counters['arm_requests'] += 1
            if msg.param1 not in (0.0, 1.0):      # NaN, 2, 1e38, inf: neither arm nor disarm
                self._statustext(f'Arm/disarm refused: param1 {msg.param1} is not 1 or 0',
                                 mavlink.MAV_SEVERITY_CRITICAL)
                self._ack(msg, ARM_PARAM_REFUSAL[self.config.profile])
                return
            self._ack(msg, self._arm(msg.param1 == 1.0,
                                     whole(msg.param2) == DISARM_FORCE_MAGIC))
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            self.counters['mode_requests'] += 1
            self._ack(msg, self._set_mode(msg))
        elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF and self.config.profile == modes.ARDUPILOT:
            self._ack(msg, self._takeoff(msg.z if msg.get_type() == 'COMMAND_INT'
                                         else msg.param7))
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            self._enter_land()
            self._ack(msg, mavlink.MAV_RESULT_ACCEPTED)
        elif cmd in requests.COMMANDS:
            requests.command(self, msg)
        else:
            self._ack(msg, mavlink.MAV_RESULT_UNSUPPORTED)

    def _arm(self, arm: bool, force: bool) -> int:
        if arm:
            refusal = None if self.armed else self.autopilot.arm_refusal(self.custom_mode)
            if refusal is not None:
                self._statustext(refusal, mavlink.MAV_SEVERITY_CRITICAL)
                return self.autopilot.refused_result()
            if not self.armed:
                self.armed = True
                self.flying = True
                if self.conn is not None:       # home is set at arming, and told
                    self._send(requests.stream_message(
                        self, mavlink.MAVLINK_MSG_ID_HOME_POSITION, self.state(),
                        self.time_boot_ms()))
                st = self.state()
                self.hold_position = np.array(st.position_m)
                self.hold_yaw = float(quat_to_euler(st.quaternion_wxyz)[2])
            return mavlink.MAV_RESULT_ACCEPTED
        airborne = self.state().position_m[2] > self.config.ground_z_m + 0.05
        if self.flying and not force and airborne:
            return mavlink.MAV_RESULT_DENIED     # PX4 and ArduPilot refuse to disarm in the air
        self._disarm()
        return mavlink.MAV_RESULT_ACCEPTED

    def _takeoff(self, altitude_m: float) -> int:
        # ArduPilot's GUIDED takeoff: armed, in GUIDED, to param7 metres above home (the
        # ground); an attitude target sent afterwards takes over, as in GUIDED it would.
        if (not self.armed or self.custom_mode != modes.APM_GUIDED
                or not math.isfinite(altitude_m) or altitude_m <= 0.0):
            return mavlink.MAV_RESULT_FAILED
        st = self.state()
        self.guided_target_m = np.array([st.position_m[0], st.position_m[1],
                                         self.config.ground_z_m + altitude_m])
        self.hold_yaw = float(quat_to_euler(st.quaternion_wxyz)[2])
        self.setpoint = None
        return mavlink.MAV_RESULT_ACCEPTED

    def _disarm(self) -> None:
        self.armed = False
        self.flying = False

    def _set_mode(self, msg) -> int:
        flags, main, sub = whole(msg.param1), whole(msg.param2), whole(msg.param3)
        if flags is None or flags & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED == 0:
            return mavlink.MAV_RESULT_UNSUPPORTED
        if main is None:
            return mavlink.MAV_RESULT_DENIED
        # PX4 reads a missing sub mode as none; ArduPilot has no sub mode.
        mode = self.autopilot.requested(main, sub or 0)
        if mode is None:    # PX4's commander denies an unknown mode, ArduPilot fails it
            return (mavlink.MAV_RESULT_DENIED if self.config.profile == modes.PX4
                    else mavlink.MAV_RESULT_FAILED)
        refusal = self.autopilot.entry_refusal(mode)
        if refusal is not None:
            return refusal
        custom_mode = mode.custom_mode
        now_s = self._clock()
        self.guided_target_m = None
        self.autopilot.entered(custom_mode)
        if mode.behaviour == modes.LAND:
            self._enter_land()
        elif mode.behaviour != modes.OFFBOARD:
            self._enter_hold(custom_mode)
        elif self.config.profile == modes.PX4:
            if (self.stream_start_s is None or self.last_setpoint_s is None
                    or now_s - self.last_setpoint_s > STREAM_GAP_S
                    or now_s - self.stream_start_s < self.config.offboard_stream_s):
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
            self._take_control(custom_mode)
        else:
            self._take_control(custom_mode)
            self.last_setpoint_s = now_s        # GUID_TIMEOUT counts from entering the mode
        return mavlink.MAV_RESULT_ACCEPTED

    def _take_control(self, custom_mode: int) -> None:
        if self.lockstep:
            self._pending_mode = custom_mode    # at the end of this step (end_step)
            return
        self._apply_control(custom_mode)

    def take_control(self, hover_s: float) -> None:
        """Lockstep: arm, hold position for ``hover_s``, then switch to the offboard mode.

        The batch twin's start, as a lockstep flight's pre-flight: the firmware's inner loops
        run through the hover and keep their state across the switch (neither PX4 nor
        ArduPilot resets its attitude or rate controller on entering OFFBOARD/GUIDED), so
        their filters start flight time 0 settled on the hover, not on their first sample.
        The switch is taken as a DO_SET_MODE is: at the end of the last hover step.

        Parameters
        ----------
        hover_s : float
            Pre-flight hover (s), at least one period: the bridge's ``stream_before_mode_s``
            is the shortest pre-flight a flight has.
        """
        if not self.lockstep:
            raise RuntimeError('take_control drives the lockstep step methods')
        mode_number = modes.offboard_mode_params(self.config.profile, 'guided')[1]
        _, custom_mode = modes.requested_mode(self.config.profile, mode_number, 0)
        self._arm(True, False)
        steps = max(1, int(round(hover_s * NS_PER_S / self.period_ns)))
        for _ in range(steps - 1):
            self.end_step()
        self._pending_mode = custom_mode
        self.end_step()

    def _apply_control(self, custom_mode: int) -> None:
        # The scenario's clock (its disturbance schedule) starts when the companion takes
        # control, the instant the bridge's flight time starts too.
        if not self.in_offboard():
            self._new_plant(self.state(), t_ns=0)
        self.custom_mode = custom_mode

    def _enter_hold(self, custom_mode: int) -> None:
        st = self.state()
        self.hold_position = np.array(st.position_m)
        self.hold_yaw = float(quat_to_euler(st.quaternion_wxyz)[2])
        self.custom_mode = custom_mode

    def _enter_land(self) -> None:
        st = self.state()
        self.hold_position = np.array(st.position_m)
        self.hold_yaw = float(quat_to_euler(st.quaternion_wxyz)[2])
        self.custom_mode = modes.land_mode(self.config.profile)


def _answered_ms(kind: str, msg) -> int:
    """Return the telemetry stamp (ms since boot) a setpoint answers, in lockstep.

    It travels in a field the autopilots ignore for control: SET_ATTITUDE_TARGET.time_boot_ms
    and SET_ACTUATOR_CONTROL_TARGET.time_usec (PX4 and ArduPilot timestamp a setpoint on
    arrival), so the same messages fly a real autopilot unchanged.
    """
    if kind == 'actuator':
        return (int(msg.time_usec) // 1000) & 0xFFFFFFFF
    return int(msg.time_boot_ms) & 0xFFFFFFFF
