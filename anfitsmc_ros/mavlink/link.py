"""The companion side of the MAVLink link: connection, heartbeats, mode and arming, failsafe.

One :class:`MavlinkLink` per autopilot. A background thread reads the connection, dispatches
telemetry and acknowledgements, and runs the periodic work (:meth:`MavlinkLink.tick`): the
companion HEARTBEAT, command retries, the stream-before-mode rule and both failsafes. Setpoints
are sent from the caller's thread the moment they are submitted, so command -> packet latency is
one message build and one write.

Rules (docs/SYSTEM_RULES.md#mavlink-bridge, docs/HARDWARE.md#5-the-bridge):

- Setpoints are forwarded only while the autopilot's heartbeat is alive and the failsafe is not
  latched. The offboard mode (PX4 OFFBOARD, ArduPilot GUIDED / GUIDED_NOGPS) is requested only
  after the stream has run for ``stream_before_mode_s``; a refusal is reported with its
  MAV_RESULT name and the request retried after another full stream interval.
- Arming happens only when asked (:meth:`MavlinkLink.arm`, or ``arm_on_start``, default off,
  which arms as soon as the autopilot is found, before any mode change).
- Every COMMAND_LONG waits for its COMMAND_ACK; without one it is re-sent with
  ``confirmation + 1`` up to ``command_retries`` times.
- Setpoints older than ``setpoint_timeout_s`` while the offboard mode is wanted or active: stop
  forwarding (latched until the mode is requested again) and ask for LAND (or hold).
- No autopilot heartbeat for ``heartbeat_timeout_s``: report, stop streaming.
- ArduPilot: GUID_OPTIONS and ATC_ANGLE_BOOST are read first; GUIDED is not requested unless
  GUID_OPTIONS bit 3 makes ``thrust`` a thrust (``check_guid_options``), a boost is warned about.
- Optional MAVLink 2 signing (key from a file); unsigned or badly signed packets are rejected
  except HEARTBEAT and RADIO_STATUS. Garbage, bad-CRC and rejected packets are counted.
"""
from __future__ import annotations

import binascii
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

import anfitsmc_ros.mavlink  # noqa: F401  (selects MAVLink 2 before mavutil loads a dialect)
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError, get_number
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.setpoints import SetpointConfig, build_setpoint
from anfitsmc_ros.mavlink.telemetry import SOURCE_MESSAGES, SOURCES, TelemetryAssembler

mavutil.set_dialect('common')

FAILSAFE_ACTIONS = ('land', 'hold')
AUTOPILOTS = ('auto', modes.PX4, modes.ARDUPILOT)
#: Messages accepted unsigned while signing is on (MAVLink signing spec).
UNSIGNED_ALLOWED = (mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS)
SIGNING_KEY_BYTES = 32
#: ArduPilot parameters the bridge reads before GUIDED: thrust semantics and angle boost.
ARDUPILOT_PARAMS = ('GUID_OPTIONS', 'ATC_ANGLE_BOOST')
GUID_OPTIONS_THRUST = 8           # bit 3: SET_ATTITUDE_TARGET.thrust is thrust, not climb rate
PARAM_READ_ATTEMPTS = 5
MODE_SETTLE_S = 1.5
_NOT_AUTOPILOT_TYPES = (mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER)
COUNTER_NAMES = ('packets_sent', 'packets_received', 'setpoints_sent', 'setpoints_rejected',
                 'bad_crc', 'garbage_bytes', 'bad_frames', 'rejected_unsigned',
                 'commands_sent', 'commands_refused', 'commands_timed_out',
                 'telemetry_rejected', 'heartbeat_losses', 'failsafes')


@dataclass(frozen=True)
class LinkConfig:
    """Validated link settings (config/mavlink_bridge.yaml, see its comments for units)."""

    connection: str
    baud: int = 921600
    system_id: int = 0                   # 0: take it from the first autopilot heartbeat
    autopilot_component_id: int = 1
    component_id: int = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
    autopilot: str = 'auto'
    ardupilot_mode: str = 'guided'
    telemetry_source: str = 'local_position'
    telemetry_rate_hz: float = 250.0
    stream_before_mode_s: float = 1.2
    mode_attempts: int = 3
    setpoint_timeout_s: float = 0.3
    failsafe_action: str = 'land'
    heartbeat_period_s: float = 1.0
    heartbeat_timeout_s: float = 5.0
    command_timeout_s: float = 0.5
    command_retries: int = 3
    signing_key_file: str = ''
    signing_link_id: int = 1
    arm_on_start: bool = False
    offboard_on_start: bool = False
    check_guid_options: bool = True       # ArduPilot: refuse GUIDED unless GUID_OPTIONS bit 3
    setpoint: SetpointConfig = field(default_factory=SetpointConfig)

    @classmethod
    def from_params(cls, params: dict, mass_kg: float, gravity_mps2: float,
                    source: str = '<mavlink_bridge>') -> 'LinkConfig':
        """Validate the bridge's parameters (nested as in the param file)."""
        def choice(key: str, allowed: tuple) -> str:
            value = params.get(key, getattr(cls, key))
            if value not in allowed:
                raise ConfigError(source, key, f'must be one of {allowed}, got {value!r}')
            return value

        def integer(key: str, low: int, high: int) -> int:
            value = params.get(key, getattr(cls, key))
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ConfigError(source, key, f'must be an integer in [{low}, {high}], got {value!r}')
            return value

        def number(key: str, **bounds) -> float:
            return get_number({key: params.get(key, getattr(cls, key))}, key, source, **bounds)

        def flag(key: str) -> bool:
            value = params.get(key, getattr(cls, key))
            if not isinstance(value, bool):
                raise ConfigError(source, key, f'must be true or false, got {value!r}')
            return value

        connection = params.get('connection', '')
        if not isinstance(connection, str) or not connection:
            raise ConfigError(source, 'connection', 'must be a pymavlink connection string '
                              '(/dev/ttyAMA0, udpin:0.0.0.0:14540, udpout:HOST:PORT, tcp:HOST:PORT)')
        key_file = params.get('signing', {}).get('key_file', '')
        if not isinstance(key_file, str):
            raise ConfigError(source, 'signing.key_file', 'must be a file path (or empty: off)')
        link_id = params.get('signing', {}).get('link_id', cls.signing_link_id)
        if isinstance(link_id, bool) or not isinstance(link_id, int) or not 0 <= link_id <= 255:
            raise ConfigError(source, 'signing.link_id', f'must be an integer in [0, 255], got {link_id!r}')
        heartbeat_period = number('heartbeat_period_s', positive=True)
        heartbeat_timeout = number('heartbeat_timeout_s', positive=True)
        if heartbeat_timeout <= 2 * heartbeat_period:
            raise ConfigError(source, 'heartbeat_timeout_s', 'must exceed two heartbeat periods')
        return cls(
            connection=connection,
            baud=integer('baud', 1200, 12_000_000),
            system_id=integer('system_id', 0, 255),
            autopilot_component_id=integer('autopilot_component_id', 0, 255),
            component_id=integer('component_id', 1, 255),
            autopilot=choice('autopilot', AUTOPILOTS),
            ardupilot_mode=choice('ardupilot_mode', tuple(modes.APM_OFFBOARD_MODES)),
            telemetry_source=choice('telemetry_source', SOURCES),
            telemetry_rate_hz=number('telemetry_rate_hz', positive=True, maximum=1000.0),
            stream_before_mode_s=number('stream_before_mode_s', minimum=0.0),
            mode_attempts=integer('mode_attempts', 1, 100),
            setpoint_timeout_s=number('setpoint_timeout_s', positive=True),
            failsafe_action=choice('failsafe_action', FAILSAFE_ACTIONS),
            heartbeat_period_s=heartbeat_period,
            heartbeat_timeout_s=heartbeat_timeout,
            command_timeout_s=number('command_timeout_s', positive=True),
            command_retries=integer('command_retries', 0, 20),
            signing_key_file=key_file,
            signing_link_id=link_id,
            arm_on_start=flag('arm_on_start'),
            offboard_on_start=flag('offboard_on_start'),
            check_guid_options=flag('check_guid_options'),
            setpoint=SetpointConfig.from_params(params.get('setpoint', {}), mass_kg, gravity_mps2,
                                                source),
        )


def read_signing_key(path: str | Path) -> bytes:
    """The 32-byte signing key of a file: 32 raw bytes, or 64 hex digits (whitespace ignored).

    The key itself never appears in an error message.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ConfigError(path, 'signing.key_file', f'cannot be read ({err.strerror})') from err
    if len(data) == SIGNING_KEY_BYTES:
        return data
    text = data.strip()
    if len(text) == 2 * SIGNING_KEY_BYTES:
        try:
            return binascii.unhexlify(text)
        except (binascii.Error, ValueError):
            pass
    raise ConfigError(path, 'signing.key_file',
                      f'must hold exactly {SIGNING_KEY_BYTES} raw bytes or '
                      f'{2 * SIGNING_KEY_BYTES} hex digits ({len(data)} bytes found)')


def count_bad_data(counters: dict[str, int], msg) -> None:
    """Count one pymavlink BAD_DATA record by its cause.

    pymavlink says why only in the ``reason`` text: bytes before a frame start (``garbage_bytes``,
    counted in bytes), a bad checksum (``bad_crc``), a missing or wrong signature
    (``rejected_unsigned``), anything else (``bad_frames``, one per record).
    """
    reason = getattr(msg, 'reason', '')
    if reason.startswith('Bad prefix'):
        counters['garbage_bytes'] += len(msg.data)
    elif 'CRC' in reason:
        counters['bad_crc'] += 1
    elif 'signature' in reason:
        counters['rejected_unsigned'] += 1
    else:
        counters['bad_frames'] += 1


class CommandRequest:
    """One COMMAND_LONG in flight: wait on :meth:`wait`, then read ``result`` / ``text``."""

    def __init__(self, command: int, params: tuple, label: str):
        self.command = command
        self.params = params
        self.label = label
        self.confirmation = 0
        self.deadline_s = 0.0
        self.result: int | None = None      # MAV_RESULT, or None while pending / on timeout
        self.text = ''
        self.done = threading.Event()
        self.on_done: Callable[['CommandRequest'], None] | None = None

    @property
    def accepted(self) -> bool:
        return self.result == mavlink.MAV_RESULT_ACCEPTED

    def wait(self, timeout_s: float | None = None) -> bool:
        """Block until answered or given up; True when accepted."""
        self.done.wait(timeout_s)
        return self.accepted


class MavlinkLink:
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
    """

    def __init__(self, config: LinkConfig,
                 on_state: Callable[[VehicleState], None] | None = None,
                 on_event: Callable[[str, str], None] | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.config = config
        self._on_state = on_state
        self._on_event = on_event
        self._clock = clock
        self.counters = {name: 0 for name in COUNTER_NAMES}
        self.telemetry = TelemetryAssembler(config.telemetry_source)
        self.conn = None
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
        self.stream_start_s: float | None = None
        self.failsafe = False
        self.mode_wanted = False
        self.mode_active = False
        self._mode_attempt = 0
        self._mode_request: CommandRequest | None = None
        self._mode_ready_s: float | None = None
        self.mode_done = threading.Event()
        self.mode_text = ''
        self._next_heartbeat_s = 0.0
        self._pending: dict[int, CommandRequest] = {}
        self._queued: list[CommandRequest] = []
        self.last_error = ''
        self._mode_accepted_s = 0.0
        self.autopilot_params: dict[str, float] = {}
        self._param_reads = 0
        self._next_param_read_s = 0.0

    # --- life cycle ------------------------------------------------------------------------

    def open(self, start_thread: bool = True) -> None:
        """Open the connection (and signing), then start the link thread."""
        cfg = self.config
        source_system = cfg.system_id or 1
        try:
            self.conn = mavutil.mavlink_connection(
                cfg.connection, baud=cfg.baud, source_system=source_system,
                source_component=cfg.component_id, dialect='common', autoreconnect=True)
        except Exception as err:  # pymavlink raises bare OSError/SerialException/ValueError
            raise ConnectionError(f'cannot open MAVLink connection {cfg.connection!r}: {err}') from err
        if cfg.signing_key_file:
            key = read_signing_key(cfg.signing_key_file)
            self.conn.setup_signing(key, sign_outgoing=True,
                                    allow_unsigned_callback=_allow_unsigned,
                                    link_id=cfg.signing_link_id)
            self._event('info', f'MAVLink 2 signing on (link id {cfg.signing_link_id})')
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
                self._event('error', self.last_error)
                time.sleep(0.01)

    # --- receiving -------------------------------------------------------------------------

    def poll(self, max_messages: int = 500) -> int:
        """Read and handle the messages available now (at most ``max_messages``, so a flood
        never keeps the heartbeat and failsafe checks from running); returns how many."""
        for handled in range(max_messages):
            msg = self.conn.recv_msg()
            if msg is None:
                return handled
            self.handle(msg)
        return max_messages

    def handle(self, msg) -> None:
        """Dispatch one received message (or BAD_DATA record)."""
        kind = msg.get_type()
        if kind == 'BAD_DATA':
            count_bad_data(self.counters, msg)
            return
        self.counters['packets_received'] += 1
        src = msg.get_srcSystem()
        if kind == 'HEARTBEAT':
            self._handle_heartbeat(msg)
            return
        if self.flavour is None or src != self.target_system:
            return
        if kind == 'COMMAND_ACK':
            self._handle_ack(msg)
        elif kind == 'PARAM_VALUE':
            self._handle_param(msg)
        elif kind == 'STATUSTEXT':
            self._event('info', f'autopilot: {msg.text}')
        else:
            state = self.telemetry.update(msg)
            self.counters['telemetry_rejected'] = self.telemetry.rejected
            if state is not None and self._on_state is not None:
                self._on_state(state)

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
                    self._event('error', self.last_error)
                    return
                self.flavour = flavour
                self.target_system, self.target_component = src, comp
                self.conn.mav.srcSystem = src      # the companion shares the vehicle's system id
                self._event('info', f'autopilot {flavour} found: system {src}, component {comp}')
                self._request_telemetry()
                if self.config.arm_on_start:
                    self.arm(True)
            elif src != self.target_system:
                return
            self.last_heartbeat_s = self._clock()
            if self.link_lost:
                self.link_lost = False
                self._event('info', 'autopilot heartbeat back; streaming resumes')
            mode = modes.mode_name(self.flavour, msg.custom_mode)
            armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if mode != self.vehicle_mode or armed != self.armed:
                self._event('info', f'autopilot mode {mode}, {"armed" if armed else "disarmed"}')
            # A heartbeat sent just before the switch may arrive after its ACK: give the
            # autopilot one of its (1 Hz) heartbeat periods and a half to show the new mode.
            settled = self._clock() - self._mode_accepted_s > MODE_SETTLE_S
            if self.mode_active and settled and mode != self._offboard_mode_name():
                self.mode_active = False
                self._event('warn', f'autopilot left {self._offboard_mode_name()} (now {mode})')
            self.vehicle_mode, self.armed = mode, armed

    def _handle_param(self, msg) -> None:
        name = msg.param_id.decode() if isinstance(msg.param_id, bytes) else str(msg.param_id)
        if name not in ARDUPILOT_PARAMS or name in self.autopilot_params:
            return
        with self._lock:
            self.autopilot_params[name] = float(msg.param_value)
            self._event('info', f'autopilot {name} = {msg.param_value:g}')
            if name == 'ATC_ANGLE_BOOST' and msg.param_value >= 0.5:
                self._event('warn', 'ATC_ANGLE_BOOST is on: ArduPilot divides the thrust by '
                            'cos(tilt) again; set ATC_ANGLE_BOOST = 0 (docs/HARDWARE.md)')

    def _read_ardupilot_params(self, now_s: float) -> None:
        if self.flavour != modes.ARDUPILOT or self._param_reads >= PARAM_READ_ATTEMPTS:
            return
        if all(name in self.autopilot_params for name in ARDUPILOT_PARAMS):
            return
        if now_s < self._next_param_read_s:
            return
        self._param_reads += 1
        self._next_param_read_s = now_s + 1.0
        for name in ARDUPILOT_PARAMS:
            if name not in self.autopilot_params:
                self._write(self.conn.mav.param_request_read_encode(
                    self.target_system, self.target_component, name.encode(), -1))

    def _guid_options_problem(self) -> str | None:
        """Why GUIDED must not be requested (thrust would be read as a climb rate), if so."""
        if (self.flavour != modes.ARDUPILOT or not self.config.check_guid_options
                or self.config.setpoint.mode == 'actuator'):
            return None
        value = self.autopilot_params.get('GUID_OPTIONS')
        if value is None:
            if self._param_reads < PARAM_READ_ATTEMPTS:
                return ''                       # not known yet: wait
            return ('GUID_OPTIONS could not be read: cannot tell whether ArduPilot takes the '
                    'thrust as thrust (set check_guid_options false only if you know it does)')
        if not int(value) & GUID_OPTIONS_THRUST:
            return (f'GUID_OPTIONS = {int(value)}: bit 3 (8) is clear, so ArduPilot would read '
                    'the thrust as a climb rate; set GUID_OPTIONS to include 8')
        return None

    def _handle_ack(self, msg) -> None:
        with self._lock:
            request = self._pending.get(msg.command)
            if request is None:
                return
            if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
                request.deadline_s = self._clock() + self.config.command_timeout_s
                return
            del self._pending[msg.command]
            request.result = msg.result
            if request.accepted:
                request.text = f'{request.label}: accepted'
            else:
                self.counters['commands_refused'] += 1
                request.text = f'{request.label} refused: {modes.result_name(msg.result)}'
                self.last_error = request.text
                self._event('warn', request.text)
            self._finish(request)

    # --- commands --------------------------------------------------------------------------

    def send_command(self, command: int, params: tuple, label: str | None = None,
                     on_done: Callable[[CommandRequest], None] | None = None) -> CommandRequest:
        """Send a COMMAND_LONG (params 1..7) and track its ACK; returns the request to wait on.

        One command of each id is in flight at a time; later ones queue behind it.
        """
        params = tuple(float(p) for p in params) + (0.0,) * (7 - len(params))
        request = CommandRequest(command, params, label or modes.command_name(command))
        request.on_done = on_done
        with self._lock:
            if self.flavour is None:
                request.text = f'{request.label}: no autopilot heartbeat yet'
                request.done.set()
                return request
            if command in self._pending:
                self._queued.append(request)
            else:
                self._transmit(request)
        return request

    def _transmit(self, request: CommandRequest) -> None:
        self._pending[request.command] = request
        request.deadline_s = self._clock() + self.config.command_timeout_s
        self._write(self.conn.mav.command_long_encode(
            self.target_system, self.target_component, request.command, request.confirmation,
            *request.params))
        self.counters['commands_sent'] += 1

    def _finish(self, request: CommandRequest) -> None:
        request.done.set()
        if request.on_done is not None:
            request.on_done(request)
        for queued in list(self._queued):
            if queued.command not in self._pending:
                self._queued.remove(queued)
                self._transmit(queued)

    def _retry_commands(self, now_s: float) -> None:
        for request in list(self._pending.values()):
            if now_s < request.deadline_s:
                continue
            if request.confirmation < self.config.command_retries:
                request.confirmation += 1
                request.deadline_s = now_s + self.config.command_timeout_s
                self._write(self.conn.mav.command_long_encode(
                    self.target_system, self.target_component, request.command,
                    request.confirmation, *request.params))
                self.counters['commands_sent'] += 1
            else:
                del self._pending[request.command]
                self.counters['commands_timed_out'] += 1
                request.text = (f'{request.label}: no COMMAND_ACK after '
                                f'{request.confirmation + 1} attempts')
                self.last_error = request.text
                self._event('warn', request.text)
                self._finish(request)

    def _request_telemetry(self) -> None:
        interval_us = 1e6 / self.config.telemetry_rate_hz
        for msg_id in SOURCE_MESSAGES[self.config.telemetry_source]:
            self.send_command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, interval_us),
                              f'SET_MESSAGE_INTERVAL({msg_id})')

    # --- user requests ---------------------------------------------------------------------

    def arm(self, arm: bool = True) -> CommandRequest:
        """MAV_CMD_COMPONENT_ARM_DISARM: only ever sent when asked."""
        return self.send_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0 if arm else 0.0,),
                                 'arm' if arm else 'disarm')

    def start_offboard(self) -> None:
        """Want the offboard mode: requested once the stream has run ``stream_before_mode_s``.

        Clears a latched failsafe. Wait on ``mode_done`` and read ``mode_active`` / ``mode_text``.
        """
        with self._lock:
            self.failsafe = False
            self.mode_wanted = True
            self.mode_active = False
            self._mode_attempt = 0
            self._mode_ready_s = None
            self.mode_text = ''
            self.mode_done.clear()

    def land(self) -> CommandRequest:
        """MAV_CMD_NAV_LAND (PX4 AUTO.LAND, ArduPilot LAND)."""
        with self._lock:
            self.mode_wanted = self.mode_active = False
        return self.send_command(mavlink.MAV_CMD_NAV_LAND, (), 'land')

    def hold(self) -> CommandRequest:
        """Hold position: PX4 AUTO.LOITER, ArduPilot LOITER (ALT_HOLD without GPS)."""
        with self._lock:
            self.mode_wanted = self.mode_active = False
        if self.flavour == modes.ARDUPILOT:
            mode = modes.APM_ALT_HOLD if self.config.ardupilot_mode == 'guided_nogps' else modes.APM_LOITER
            params = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
        else:
            params = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, modes.PX4_MAIN_AUTO,
                      modes.PX4_SUB_AUTO_LOITER)
        return self.send_command(mavlink.MAV_CMD_DO_SET_MODE, params, 'hold')

    def _offboard_mode_name(self) -> str:
        if self.flavour == modes.ARDUPILOT:
            return modes.APM_NAMES[modes.APM_OFFBOARD_MODES[self.config.ardupilot_mode]]
        return 'OFFBOARD'

    def _offboard_mode_params(self) -> tuple:
        if self.flavour == modes.ARDUPILOT:
            return (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    modes.APM_OFFBOARD_MODES[self.config.ardupilot_mode])
        return (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, modes.PX4_MAIN_OFFBOARD)

    def _mode_answered(self, request: CommandRequest) -> None:
        with self._lock:
            self._mode_request = None
            if not self.mode_wanted:
                return
            if request.accepted:
                self.mode_wanted = False
                self.mode_active = True
                self._mode_accepted_s = self._clock()
                self.mode_text = f'{self._offboard_mode_name()} accepted'
                self._event('info', self.mode_text)
                self.mode_done.set()
                return
            self._mode_attempt += 1
            self.mode_text = request.text or f'{request.label}: no answer'
            if self._mode_attempt >= self.config.mode_attempts:
                self.mode_wanted = False
                self.mode_text += f' (gave up after {self._mode_attempt} attempts)'
                self._event('error', self.mode_text)
                self.mode_done.set()
            else:
                # Refused (typically: the autopilot has not seen enough setpoints): stream on
                # for another full interval, then ask again.
                self._mode_ready_s = self._clock() + self.config.stream_before_mode_s
                self._event('info', f'{self.mode_text}; streaming on, retry '
                            f'{self._mode_attempt + 1}/{self.config.mode_attempts}')

    # --- setpoints -------------------------------------------------------------------------

    def forwarding(self) -> bool:
        """True when submitted setpoints go out on the wire."""
        return self.flavour is not None and not self.link_lost and not self.failsafe

    def submit(self, thrust_n: float, torque_nm: np.ndarray, attitude_wxyz: np.ndarray) -> bool:
        """Forward one controller command (ENU/FLU) now; True when a packet was sent.

        A non-finite or otherwise unusable command is counted in ``setpoints_rejected`` and
        not sent (the previous setpoint stays the last one on the wire; staleness applies).
        """
        now_s = self._clock()
        with self._lock:
            if not self.forwarding():
                return False
            current = self.telemetry.state.quaternion_wxyz if self.telemetry.state else None
            try:
                msg = build_setpoint(self.config.setpoint, thrust_n, torque_nm, attitude_wxyz,
                                     int((now_s - self._start_s) * 1e6), self.target_system,
                                     self.target_component, current)
            except ValueError as err:
                self.counters['setpoints_rejected'] += 1
                self.last_error = f'setpoint rejected: {err}'
                return False
            if self.stream_start_s is None:
                self.stream_start_s = now_s
            self.last_setpoint_s = now_s
            self._write(msg)
            self.counters['setpoints_sent'] += 1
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
            self._retry_commands(now_s)
            self._read_ardupilot_params(now_s)
            self._check_heartbeat(now_s)
            self._check_setpoints(now_s)
            self._maybe_request_mode(now_s)

    def _check_heartbeat(self, now_s: float) -> None:
        if self.last_heartbeat_s is None or self.link_lost:
            return
        if now_s - self.last_heartbeat_s > self.config.heartbeat_timeout_s:
            self.link_lost = True
            self.mode_active = False
            self.stream_start_s = None
            self.counters['heartbeat_losses'] += 1
            self.last_error = (f'autopilot heartbeat lost ({now_s - self.last_heartbeat_s:.1f} s '
                               'without one): streaming stopped')
            self._event('error', self.last_error)

    def _check_setpoints(self, now_s: float) -> None:
        if self.last_setpoint_s is None or self.stream_start_s is None:
            return
        if now_s - self.last_setpoint_s <= self.config.setpoint_timeout_s:
            return
        self.stream_start_s = None
        if not (self.mode_active or self.mode_wanted):
            return                      # nothing flies on our setpoints: just a pause
        self.failsafe = True
        self.counters['failsafes'] += 1
        was_wanted = self.mode_wanted
        self.last_error = (f'setpoints stale ({now_s - self.last_setpoint_s:.2f} s > '
                           f'{self.config.setpoint_timeout_s} s): forwarding stopped, '
                           f'{self.config.failsafe_action} requested')
        self._event('error', self.last_error)
        if self.config.failsafe_action == 'land':
            self.land()
        else:
            self.hold()
        if was_wanted:
            self.mode_text = 'stream stopped before the mode was accepted'
            self.mode_done.set()

    def _maybe_request_mode(self, now_s: float) -> None:
        if not self.mode_wanted or self._mode_request is not None or not self.forwarding():
            return
        if self.stream_start_s is None:
            return
        if self.stream_duration_s() <= self.config.stream_before_mode_s:
            return
        if self._mode_ready_s is not None and now_s < self._mode_ready_s:
            return
        problem = self._guid_options_problem()
        if problem == '':
            return
        if problem:
            self.mode_wanted = False
            self.mode_text = self.last_error = problem
            self._event('error', problem)
            self.mode_done.set()
            return
        if self.flavour not in (modes.PX4, modes.ARDUPILOT):
            self.mode_wanted = False
            self.mode_text = f'cannot choose an offboard mode for a {self.flavour} autopilot'
            self._event('error', self.mode_text)
            self.mode_done.set()
            return
        self._mode_request = self.send_command(
            mavlink.MAV_CMD_DO_SET_MODE, self._offboard_mode_params(),
            f'set mode {self._offboard_mode_name()}', on_done=self._mode_answered)

    # --- output ----------------------------------------------------------------------------

    def _write(self, msg) -> None:
        with self._lock:
            self.conn.mav.send(msg)
            self.counters['packets_sent'] += 1

    def _event(self, level: str, text: str) -> None:
        if self._on_event is None:
            return
        try:
            self._on_event(level, text)
        except Exception:  # a broken logger must not stop the link (and its failsafes)
            pass

    def state_name(self) -> str:
        """One word for ``bridge/state``."""
        if self.flavour is None:
            return 'waiting_heartbeat'
        if self.link_lost:
            return 'link_lost'
        if self.failsafe:
            return 'failsafe'
        if self.mode_active:
            return 'offboard'
        if self.mode_wanted:
            return 'mode_requested'
        if self.stream_start_s is not None:
            return 'streaming'
        return 'connected'

    def status(self) -> dict:
        """A snapshot for diagnostics: state, autopilot, mode, armed, counters, last error."""
        with self._lock:
            age = (self._clock() - self.last_heartbeat_s) if self.last_heartbeat_s else -1.0
            return {'state': self.state_name(), 'autopilot': self.flavour or '',
                    'system_id': self.target_system, 'vehicle_mode': self.vehicle_mode,
                    'armed': self.armed, 'heartbeat_age_s': age,
                    'stream_s': self.stream_duration_s(), 'mode': self.config.setpoint.mode,
                    'signing': bool(self.config.signing_key_file),
                    'last_error': self.last_error, **self.counters}


def _allow_unsigned(mav, msg_id: int) -> bool:
    return msg_id in UNSIGNED_ALLOWED


__all__ = ['LinkConfig', 'MavlinkLink', 'CommandRequest', 'read_signing_key', 'count_bad_data',
           'COUNTER_NAMES', 'UNSIGNED_ALLOWED', 'FAILSAFE_ACTIONS']
