# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The companion side of the MAVLink link: connection, heartbeats, mode and arming, failsafe.

One :class:`MavlinkLink` per autopilot. A background thread reads the connection, dispatches
telemetry and acknowledgements (:class:`~anfitsmc_ros.mavlink.inbound.LinkReceiver`), and runs
the periodic work (:meth:`MavlinkLink.tick`); setpoints are sent from the caller's thread the
moment they are submitted. The rules: docs/HARDWARE.md, section 5 "The bridge".
"""
from __future__ import annotations

import threading
import time
from typing import Callable

import numpy as np

import anfitsmc_ros.mavlink  # noqa: F401  (selects MAVLink 2 before mavutil loads a dialect)
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.mavlink import failsafe, modes
from anfitsmc_ros.mavlink.commands import CommandEngine, CommandRequest
from anfitsmc_ros.mavlink.config import LinkConfig
from anfitsmc_ros.mavlink.endpoint import ENDPOINT_COUNTERS, Endpoint
from anfitsmc_ros.mavlink.inbound import LinkReceiver
from anfitsmc_ros.mavlink.offboard import ArduPilotParams, OffboardMode
from anfitsmc_ros.mavlink.setpoints import build_setpoint
from anfitsmc_ros.mavlink.telemetry import SOURCE_MESSAGES, TelemetryAssembler

#: ArduPilot's stream group of each telemetry message it puts in one (REQUEST_DATA_STREAM);
#: ATTITUDE_QUATERNION and ODOMETRY are in none, they come by SET_MESSAGE_INTERVAL only.
DATA_STREAM_GROUPS = {mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: mavlink.MAV_DATA_STREAM_POSITION}
COUNTER_NAMES = ('packets_sent', 'packets_received', 'setpoints_sent', 'setpoints_rejected',
                 *ENDPOINT_COUNTERS, 'unsigned_ignored', 'acks_ignored',
                 'commands_sent', 'commands_refused', 'commands_timed_out',
                 'telemetry_rejected', 'telemetry_stale', 'rate_requests', 'messages_lost',
                 'heartbeat_losses', 'failsafes', 'handbacks', 'stream_stalls',
                 'setpoints_resent')


class MavlinkLink(LinkReceiver):
    """The link to one autopilot (see the module docstring for the rules it keeps).

    Parameters
    ----------
    config : LinkConfig
    on_state : callable, optional
        Called from the link thread with each new ``VehicleState`` (ENU/FLU).
    on_event : callable, optional
        ``on_event(level, text)`` with level ``'info' | 'warn' | 'error'``, for the node's log.
    clock : callable
        Monotonic seconds (``time.monotonic``).
    real_time : bool
        The link runs on the wall clock (not a lockstep vehicle's sim time): the real-time
        watch (:class:`~anfitsmc_ros.mavlink.failsafe.RealTimeWatch`) runs when
        ``config.handback.enabled``.
    """

    def __init__(self, config: LinkConfig,
                 on_state: Callable[[VehicleState], None] | None = None,
                 on_event: Callable[[str, str], None] | None = None,
                 clock: Callable[[], float] = time.monotonic, real_time: bool = True):
        self.config = config
        self._on_state = on_state
        self._on_event = on_event
        self._clock = clock
        self.counters = {name: 0 for name in COUNTER_NAMES}
        self.telemetry = TelemetryAssembler(config.telemetry_source)
        self.conn: Endpoint | None = None
        self._lock = threading.RLock()      # guards the state below and every write
        self._thread: threading.Thread | None = None
        self._running = False
        self._closed = False
        self._start_s = clock()
        # autopilot
        self.target_system = config.system_id
        self.target_component = config.autopilot_component_id
        self.flavour: str | None = None
        self.vehicle_mode = ''
        self.armed = False
        self.last_heartbeat_s: float | None = None
        self.link_lost = False
        # streaming and modes
        self.last_setpoint_s: float | None = None
        self.last_setpoint = None           # the last setpoint message written
        self.stream_start_s: float | None = None
        self.failsafe = False
        self.handed_back: str | None = None     # why, when the failsafe is a hand-back
        #: why the telemetry is stale (a part older than telemetry_max_age_s), else None
        self.telemetry_stale: str | None = None
        self._rates_requested_s: float | None = None
        self.watch = failsafe.RealTimeWatch(config.handback) \
            if real_time and config.handback.enabled else None
        self.offboard = OffboardMode(self.report)
        self.ardupilot = ArduPilotParams(self.report)
        self.commands = CommandEngine(self._send_command_long, clock, config.command_timeout_s,
                                      config.command_retries, self.counters, self._warn)
        self._next_heartbeat_s = 0.0
        # Frames of the autopilot's system and component failing our key, since no verified
        # heartbeat: (first, last) time seen.
        self._mismatch_s: tuple[float, float] | None = None
        self.last_error = ''

    # --- life cycle ------------------------------------------------------------------------

    def open(self, start_thread: bool = True) -> None:
        """Open the connection (and signing), then start the link thread.

        Raises ConfigError for an unusable signing key file, ConnectionError when the
        connection cannot be opened.
        """
        cfg = self.config
        source_system = cfg.system_id or 1
        try:
            self.conn = Endpoint(cfg.connection, source_system, cfg.component_id, self.counters,
                                 baud=cfg.baud, signing_key_file=cfg.signing_key_file,
                                 signing_link_id=cfg.signing_link_id,
                                 peer_address=cfg.peer_address,
                                 peer_timeout_s=cfg.heartbeat_timeout_s, clock=self._clock)
        except ConfigError:
            raise
        except Exception as err:  # pymavlink raises bare OSError/SerialException/ValueError
            raise ConnectionError(
                f'cannot open MAVLink connection {cfg.connection!r}: {err}') from err
        if cfg.signing_key_file:
            self.conn.on_bad_signature = self._bad_signature
            self.report('info', f'MAVLink 2 signing on (link id {cfg.signing_link_id})')
        if cfg.offboard_on_start:
            self.start_offboard()
        self._running = True
        if start_thread:
            self._thread = threading.Thread(target=self._run, name='mavlink-link', daemon=True)
            self._thread.start()

    def close(self) -> None:
        """Stop the thread and close the connection (twice is harmless)."""
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self.conn is not None and not self._closed:
            self._closed = True
            self.conn.close()

    def _run(self) -> None:
        while self._running:
            try:
                self.conn.select(0.01)    # returns at once when a packet arrives
                self.poll()
                self.tick()
            except Exception as err:  # a link must survive anything the wire throws at it
                self.counters['bad_frames'] += 1
                self.last_error = f'link thread: {type(err).__name__}: {err}'
                self.report('error', self.last_error)
                time.sleep(0.01)

    # --- commands --------------------------------------------------------------------------

    def send_command(self, command: int, params: tuple, label: str | None = None,
                     on_done: Callable[[CommandRequest], None] | None = None) -> CommandRequest:
        """Send a COMMAND_LONG (params 1..7) and track its ACK; returns the request to wait on.

        One command of each id is in flight at a time; later ones queue behind it.
        """
        with self._lock:
            if self.flavour is None:
                request = CommandRequest(command, params, label or modes.command_name(command))
                request.text = f'{request.label}: no autopilot heartbeat yet'
                request.done.set()
                return request
            return self.commands.submit(command, params, label, on_done)

    def _send_command_long(self, request: CommandRequest) -> None:
        self._write(self.conn.mav.command_long_encode(
            self.target_system, self.target_component, request.command, request.confirmation,
            *request.params))

    def _warn(self, text: str) -> None:
        self.last_error = text
        self.report('warn', text)

    def _read_ardupilot_params(self, now_s: float) -> None:
        if self.flavour != modes.ARDUPILOT:
            return
        for name in self.ardupilot.due(now_s):
            self._write(self.conn.mav.param_request_read_encode(
                self.target_system, self.target_component, name.encode(), -1))

    def _request_telemetry(self) -> None:
        """Ask for the telemetry source's messages at ``telemetry_rate_hz``.

        MAV_CMD_SET_MESSAGE_INTERVAL per message (PX4 and ArduPilot); ArduPilot also takes the
        older REQUEST_DATA_STREAM for a message's group, sent when it refuses or does not
        answer the interval (PX4 has no stream groups to fall back to).
        """
        self._rates_requested_s = self._clock()
        self.counters['rate_requests'] += 1
        interval_us = 1e6 / self.config.telemetry_rate_hz
        for msg_id in SOURCE_MESSAGES[self.config.telemetry_source]:
            self.send_command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, interval_us),
                              f'SET_MESSAGE_INTERVAL({msg_id})', on_done=self._interval_answered)

    def _interval_answered(self, request: CommandRequest) -> None:
        group = DATA_STREAM_GROUPS.get(int(request.params[0]))
        if request.accepted or self.flavour != modes.ARDUPILOT or group is None:
            return
        rate_hz = max(int(round(self.config.telemetry_rate_hz)), 1)
        self.report('warn', f'{request.label} not taken ({request.text}): '
                    f'REQUEST_DATA_STREAM({group}) at {rate_hz} Hz instead')
        self._write(self.conn.mav.request_data_stream_encode(
            self.target_system, self.target_component, group, rate_hz, 1))

    # --- user requests ---------------------------------------------------------------------

    def arm(self, arm: bool = True) -> CommandRequest:
        """MAV_CMD_COMPONENT_ARM_DISARM: only ever sent when asked."""
        return self.send_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0 if arm else 0.0,),
                                 'arm' if arm else 'disarm')

    def start_offboard(self) -> None:
        """Want the offboard mode: requested once the stream has run ``stream_before_mode_s``.

        Clears a latched failsafe. Wait on ``offboard.done``, read ``offboard.active`` / ``.text``.
        """
        with self._lock:
            self.failsafe = False
            self.handed_back = None
            if self.watch is not None:
                self.watch.restart(self._clock())
            self.offboard.want()

    def land(self) -> CommandRequest:
        """MAV_CMD_NAV_LAND (PX4 AUTO.LAND, ArduPilot LAND)."""
        with self._lock:
            self.offboard.drop()
        return self.send_command(mavlink.MAV_CMD_NAV_LAND, (), 'land')

    def hold(self) -> CommandRequest:
        """Hold position: PX4 AUTO.LOITER, ArduPilot LOITER (ALT_HOLD without GPS)."""
        with self._lock:
            self.offboard.drop()
        return self.send_command(mavlink.MAV_CMD_DO_SET_MODE,
                                 modes.hold_mode_params(self.flavour, self.config.ardupilot_mode),
                                 'hold')

    def _offboard_mode_name(self) -> str:
        return modes.offboard_mode_name(self.flavour, self.config.ardupilot_mode)

    def _mode_answered(self, request: CommandRequest) -> None:
        with self._lock:
            self.offboard.answered(request, self._clock(), self._offboard_mode_name(),
                                   self.config.stream_before_mode_s, self.config.mode_attempts)

    # --- setpoints -------------------------------------------------------------------------

    def forwarding(self) -> bool:
        """Return True when submitted setpoints go out on the wire."""
        return (self.flavour is not None and not self.link_lost and not self.failsafe
                and self.telemetry_stale is None)

    def answered(self, latency_s: float) -> None:
        """Tell the real-time watch a command came ``latency_s`` after its odometry."""
        if self.watch is not None:
            with self._lock:
                self.watch.answer(self._clock(), latency_s)

    def submit(self, thrust_n: float, torque_nm: np.ndarray, attitude_wxyz: np.ndarray,
               time_us: int | None = None) -> bool:
        """Forward one controller command (ENU/FLU) now; True when a packet was sent.

        ``time_us`` (lockstep) is the telemetry stamp the command answers, sent in the
        setpoint's time field (the link's own clock otherwise).

        A non-finite or otherwise unusable command is counted in ``setpoints_rejected`` and
        not sent (the previous setpoint stays the last one on the wire; staleness applies).
        """
        now_s = self._clock()
        with self._lock:
            if not self.forwarding():
                return False
            current = self.telemetry.state.quaternion_wxyz if self.telemetry.state else None
            try:
                if time_us is None:
                    time_us = int((now_s - self._start_s) * 1e6)
                msg = build_setpoint(self.config.setpoint, thrust_n, torque_nm, attitude_wxyz,
                                     time_us, self.target_system, self.target_component,
                                     current)
            except ValueError as err:
                self.counters['setpoints_rejected'] += 1
                self.last_error = f'setpoint rejected: {err}'
                return False
            if self.stream_start_s is None:
                self.stream_start_s = now_s
            self.last_setpoint_s = now_s
            self._write(msg)
            self.last_setpoint = msg
            self.counters['setpoints_sent'] += 1
            return True

    def resend_setpoint(self) -> bool:
        """Send the last setpoint again (lockstep: the answer to a re-sent telemetry stamp)."""
        with self._lock:
            if self.last_setpoint is None or not self.forwarding():
                return False
            self._write(self.last_setpoint)
            self.counters['setpoints_resent'] += 1
            return True

    def stream_duration_s(self) -> float:
        """How long the current setpoint stream has run (0 when not streaming)."""
        if self.stream_start_s is None:
            return 0.0
        return self._clock() - self.stream_start_s

    # --- periodic work ---------------------------------------------------------------------

    def tick(self) -> None:
        """Heartbeat, retries, mode requests, failsafes; called by the link thread."""
        now_s = self._clock()
        with self._lock:
            if now_s >= self._next_heartbeat_s:
                self._next_heartbeat_s = now_s + self.config.heartbeat_period_s
                self._write(self.conn.mav.heartbeat_encode(
                    mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                    mavlink.MAV_STATE_ACTIVE))
            self.commands.retry(now_s)
            self._read_ardupilot_params(now_s)
            failsafe.check_heartbeat(self, now_s)
            failsafe.check_setpoints(self, now_s)
            failsafe.check_realtime(self, now_s)
            self._maybe_request_mode(now_s)

    def _maybe_request_mode(self, now_s: float) -> None:
        mode = self.offboard
        if not mode.wanted or mode.request is not None or not self.forwarding():
            return
        if self.stream_start_s is None:
            return
        if self.stream_duration_s() <= self.config.stream_before_mode_s:
            return
        if mode.ready_s is not None and now_s < mode.ready_s:
            return
        if self._guid_options_matter():
            if self.ardupilot.waiting():
                return
            problem = self.ardupilot.guid_options_problem()
            if problem is not None:
                self.last_error = problem
                mode.give_up(problem)
                return
        if self.flavour not in (modes.PX4, modes.ARDUPILOT):
            mode.give_up(f'cannot choose an offboard mode for a {self.flavour} autopilot')
            return
        mode.request = self.send_command(
            mavlink.MAV_CMD_DO_SET_MODE,
            modes.offboard_mode_params(self.flavour, self.config.ardupilot_mode),
            f'set mode {self._offboard_mode_name()}', on_done=self._mode_answered)

    def _guid_options_matter(self) -> bool:
        # GUID_OPTIONS changes how ArduPilot reads SET_ATTITUDE_TARGET.thrust only.
        return (self.flavour == modes.ARDUPILOT and self.config.check_guid_options
                and self.config.setpoint.mode != 'actuator')

    # --- output ----------------------------------------------------------------------------

    def _write(self, msg) -> None:
        with self._lock:
            self.conn.send(msg)
            self.counters['packets_sent'] += 1

    def report(self, level: str, text: str) -> None:
        """Pass an event to ``on_event`` (a failing callback is ignored)."""
        if self._on_event is None:
            return
        try:
            self._on_event(level, text)
        except Exception:  # a broken logger must not stop the link (and its failsafes)
            pass

    def state_name(self) -> str:
        """One word for ``bridge/state``."""
        if (self.flavour is None or self.link_lost) and self._signing_mismatch():
            return 'signing_mismatch'
        if self.flavour is None:
            return 'waiting_heartbeat'
        if self.link_lost:
            return 'link_lost'
        if self.failsafe:
            return 'handed_back' if self.handed_back else 'failsafe'
        if self.offboard.active:
            return 'offboard'
        if self.offboard.wanted:
            return 'mode_requested'
        if self.stream_start_s is not None:
            return 'streaming'
        return 'connected'

    def _bad_signature(self, system: int, component: int) -> None:
        """Note a frame failing our key (from the endpoint, link thread), if the autopilot's.

        Only frames with the autopilot's system (once known, or ``system_id``) and component
        (``autopilot_component_id``, 0 = any) can show the autopilot signs with another key;
        anyone else's say nothing about it.
        """
        cfg = self.config
        expected_system = self.target_system if self.flavour is not None else cfg.system_id
        if expected_system and system != expected_system:
            return
        if cfg.autopilot_component_id and component != cfg.autopilot_component_id:
            return
        now_s = self._clock()
        with self._lock:
            recent = self._mismatch_s is not None and \
                now_s - self._mismatch_s[1] <= cfg.heartbeat_timeout_s
            self._mismatch_s = (self._mismatch_s[0] if recent else now_s, now_s)

    def _signing_mismatch(self) -> bool:
        # The autopilot's own frames have failed our key for a whole heartbeat_timeout_s (the
        # grace a heartbeat has to arrive in), lately, with no verified heartbeat meanwhile:
        # it signs with another key. One forged frame before its first heartbeat is not that.
        if self._mismatch_s is None:
            return False
        first_s, last_s = self._mismatch_s
        timeout_s = self.config.heartbeat_timeout_s
        return last_s - first_s >= timeout_s and self._clock() - last_s <= timeout_s

    def status(self) -> dict:
        """Return a diagnostics snapshot: state, autopilot, mode, armed, counters, last error."""
        with self._lock:
            age = (self._clock() - self.last_heartbeat_s) if self.last_heartbeat_s else -1.0
            return {'state': self.state_name(), 'autopilot': self.flavour or '',
                    'system_id': self.target_system, 'vehicle_mode': self.vehicle_mode,
                    'armed': self.armed, 'heartbeat_age_s': age,
                    'stream_s': self.stream_duration_s(), 'mode': self.config.setpoint.mode,
                    'signing': bool(self.config.signing_key_file),
                    'position_age_s': self.telemetry.ages.position_s,
                    'telemetry_lag_s': self.watch.lag_s if self.watch is not None else 0.0,
                    'last_error': self.last_error, **self.counters}


__all__ = ['MavlinkLink', 'COUNTER_NAMES']
