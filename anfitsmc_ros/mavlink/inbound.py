# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""What the companion's link does with each message from the autopilot.

:class:`LinkReceiver` is the receiving part of :class:`~anfitsmc_ros.mavlink.link.MavlinkLink`:
bad data and unsigned frames counted, the autopilot found by its heartbeat, acknowledgements,
parameters and telemetry dispatched, stale telemetry handed back (docs/HARDWARE.md, section 5).
"""
from __future__ import annotations

import anfitsmc_ros.mavlink  # noqa: F401  (selects MAVLink 2 before mavutil loads a dialect)
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.mavlink import failsafe, modes
from anfitsmc_ros.mavlink.wire import count_bad_data, param_name

#: ArduPilot mode changes show in its (1 Hz) heartbeat this long after their ACK.
MODE_SETTLE_S = 1.5
_NOT_AUTOPILOT_TYPES = (mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER)
#: Stream rates are asked for again at most this often (s) while a telemetry part is stale.
RATE_REQUEST_PERIOD_S = 1.0


class LinkReceiver:
    """Message dispatch of the companion's link.

    A mixin of ``MavlinkLink``: it reads and sets the link's state (``conn``, ``config``,
    ``counters``, the autopilot found, ``telemetry``, ``watch``, ``offboard``) under its
    ``_lock`` and calls its ``report``, ``arm``, ``_request_telemetry`` and ``_clock``.
    """

    def poll(self, max_messages: int = 500) -> int:
        """Read and handle the messages available now; return how many.

        At most ``max_messages``, so a flood never keeps the heartbeat and failsafe checks
        from running.
        """
        messages = self.conn.receive(max_messages)
        for msg in messages:
            self.handle(msg)
        return len(messages)

    def handle(self, msg) -> None:
        """Dispatch one received message (or BAD_DATA record)."""
        kind = msg.get_type()
        if kind == 'BAD_DATA':
            count_bad_data(self.counters, msg)
            return
        self.counters['packets_received'] += 1
        if self.conn.key is not None and not msg.get_signed():
            # pymavlink lets unsigned HEARTBEAT / RADIO_STATUS through; anyone can send one, so
            # with signing on they say nothing about the vehicle's liveness, mode or arming.
            self.counters['unsigned_ignored'] += 1
            return
        src = msg.get_srcSystem()
        if kind == 'HEARTBEAT':
            self._handle_heartbeat(msg)
            return
        if self.flavour is None or src != self.target_system:
            return
        if self.watch is not None and msg.get_srcComponent() == self.target_component:
            with self._lock:
                self.watch.message(self._clock(), msg.get_seq())
                self.counters['messages_lost'] = self.watch.lost
        if kind == 'COMMAND_ACK':
            with self._lock:
                if self.target_component and msg.get_srcComponent() != self.target_component:
                    self.counters['acks_ignored'] += 1      # not the component we commanded
                    return
                self.commands.handle_ack(msg, (self.conn.mav.srcSystem,
                                               self.config.component_id))
        elif kind == 'PARAM_VALUE':
            with self._lock:
                self.ardupilot.handle(param_name(msg), msg.param_value)
        elif kind == 'STATUSTEXT':
            self.report('info', f'autopilot: {msg.text}')
        else:
            state = self.telemetry.update(msg)
            self.counters['telemetry_rejected'] = self.telemetry.rejected
            if state is None or not self._fresh():
                return
            if self._on_state is not None:
                self._on_state(state)

    def _fresh(self) -> bool:
        """Check the new state's parts against ``telemetry_max_age_s``; True to pass it on.

        A stale part stops the commands by the stale rule (a hand-back while the bridge holds
        control), is reported once, and the stream rates are asked for again.
        """
        part, age_s = self.telemetry.ages.oldest()
        bound_s = self.config.telemetry_max_age_s
        now_s = self._clock()
        with self._lock:
            if age_s <= bound_s:
                if self.watch is not None:
                    self.watch.state(now_s, self.telemetry.stamp_us * 1e-6)
                if self.telemetry_stale is not None:
                    self.telemetry_stale = None
                    self.report('info', 'telemetry fresh again')
                return True
            self.counters['telemetry_stale'] += 1
            if self.telemetry_stale is None:
                self.telemetry_stale = (f'telemetry stale: {part} {age_s:.3f} s old '
                                        f'(> telemetry_max_age_s {bound_s:g} s)')
                self.last_error = self.telemetry_stale
                self.report('error', f'{self.telemetry_stale}; stream rates asked for again')
                failsafe.hand_back(self, self.telemetry_stale)
                self._request_telemetry()
            elif now_s - self._rates_requested_s >= RATE_REQUEST_PERIOD_S:
                self._request_telemetry()       # still stale: once a second
            return False

    def _handle_heartbeat(self, msg) -> None:
        if msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID or msg.type in _NOT_AUTOPILOT_TYPES:
            return
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        with self._lock:
            if self.flavour is None:
                if self.config.system_id and src != self.config.system_id:
                    return
                flavour = modes.AUTOPILOT_FLAVOURS.get(msg.autopilot, 'generic')
                if self.config.autopilot != 'auto' and flavour != self.config.autopilot:
                    self.last_error = (f'system {src} is {flavour}, the config expects '
                                       f'{self.config.autopilot}; ignoring it')
                    self.report('error', self.last_error)
                    return
                self.flavour = flavour
                self.target_system, self.target_component = src, comp
                self.conn.mav.srcSystem = src      # the companion shares the vehicle's system id
                self.report('info', f'autopilot {flavour} found: system {src}, component {comp}')
                self._request_telemetry()
                if self.config.arm_on_start:
                    self.arm(True)
            elif src != self.target_system:
                return
            self.last_heartbeat_s = self._clock()
            self._mismatch_s = None         # a verified heartbeat: the key is the autopilot's
            if self.watch is not None:
                self.watch.heartbeat(self.last_heartbeat_s)
            if self.link_lost:
                self.link_lost = False
                self.report('info', 'autopilot heartbeat back; streaming resumes')
            mode = modes.mode_name(self.flavour, msg.custom_mode)
            armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if mode != self.vehicle_mode or armed != self.armed:
                self.report('info', f'autopilot mode {mode}, {"armed" if armed else "disarmed"}')
            # A heartbeat sent just before the switch may arrive after its ACK: give the
            # autopilot one of its (1 Hz) heartbeat periods and a half to show the new mode.
            settled = self._clock() - self.offboard.accepted_s > MODE_SETTLE_S
            if self.offboard.active and settled and mode != self._offboard_mode_name():
                self.offboard.active = False
                self.report('warn', f'autopilot left {self._offboard_mode_name()} (now {mode})')
            self.vehicle_mode, self.armed = mode, armed
