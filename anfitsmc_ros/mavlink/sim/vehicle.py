# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated vehicle: its autopilot's rules in front of the rigid-body plant.

See :mod:`anfitsmc_ros.mavlink.sim` for the rules it keeps.
"""
from __future__ import annotations

import json
import threading
import time
from typing import Callable

import numpy as np

import anfitsmc_ros.mavlink  # noqa: F401  (MAVLink 2 before mavutil loads a dialect)
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.frames import euler_to_quat, quat_to_euler
from anfitsmc_ros.core.plant import Plant
from anfitsmc_ros.core.scenario import load_scenario, scenario_path
from anfitsmc_ros.core.timebase import NS_PER_S
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import VehicleParams, load_vehicle
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.endpoint import ENDPOINT_COUNTERS, Endpoint
from anfitsmc_ros.mavlink.frames import frd_to_flu, quat_ned_frd_to_enu_flu
from anfitsmc_ros.mavlink.sim import requests
from anfitsmc_ros.mavlink.sim.autopilot_modes import AutopilotModes
from anfitsmc_ros.mavlink.sim.battery import Battery
from anfitsmc_ros.mavlink.sim.commanding import VehicleCommands
from anfitsmc_ros.mavlink.sim.config import SimConfig
from anfitsmc_ros.mavlink.sim.control import InnerLoops
from anfitsmc_ros.mavlink.sim.params import ParamServer
from anfitsmc_ros.mavlink.sim.streams import StreamSchedule
from anfitsmc_ros.mavlink.sim.telemetry import heartbeat

NS_PER_MS = 1_000_000


def print_event(event: dict) -> None:
    """Print one event as a JSON line (the command line's output format)."""
    print(json.dumps(event), flush=True)


#: What the companion's odometry is made of: in lockstep these go out at every step.
LOCKSTEP_STATE_IDS = frozenset(
    getattr(mavlink, f'MAVLINK_MSG_ID_{name}')
    for name in ('LOCAL_POSITION_NED', 'ODOMETRY', 'ATTITUDE', 'ATTITUDE_QUATERNION'))


class VehicleSim(VehicleCommands):
    """The simulated autopilot + plant: ``step()`` runs one period, ``run()`` paces them.

    Parameters
    ----------
    config : SimConfig
    vehicle : dict, optional
        Vehicle parameters (default ``config/vehicle.yaml``).
    clock : callable
        Monotonic seconds (real time only).
    lockstep : bool
        Sim time (``sim_ns``, advanced by :meth:`end_step`) instead of ``clock``: every clock
        of the autopilot (heartbeats, streams, failsafes, telemetry stamps) reads it, and a
        step is taken only once the setpoint answering its telemetry has arrived
        (:meth:`run_lockstep`, or a caller such as the batch twin driving the step methods).
    on_event : callable
        ``on_event(dict)`` for what goes wrong inside (a handler's exception); default: a JSON
        line on stdout.
    """

    def __init__(self, config: SimConfig, vehicle: VehicleParams | None = None,
                 clock=time.monotonic, lockstep: bool = False,
                 on_event: Callable[[dict], None] = print_event):
        self.config = config
        self._on_event = on_event
        self.vehicle = vehicle or load_vehicle()
        self.scenario = load_scenario(scenario_path(config.scenario))
        self.lockstep = bool(lockstep)
        self.sim_ns = 0                   # lockstep: sim time since boot (integer ns)
        self._clock = (lambda: self.sim_ns / NS_PER_S) if self.lockstep else clock
        self._boot_s = self._clock()
        self.period_ns = int(round(NS_PER_S / config.rate_hz))
        self.physics_ns = self.scenario.physics_dt_ns
        if self.period_ns % self.physics_ns:
            raise ConfigError('<vehicle_sim>', 'rate_hz',
                              f'the period ({self.period_ns} ns) must be a whole multiple of '
                              f'the scenario physics step ({self.physics_ns} ns)')
        if self.lockstep and self.period_ns % NS_PER_MS:
            # The answered stamp travels in milliseconds (SET_ATTITUDE_TARGET.time_boot_ms).
            raise ConfigError('<vehicle_sim>', 'rate_hz',
                              f'lockstep needs a period of whole milliseconds, not '
                              f'{self.period_ns} ns')
        #: lockstep: the mode a DO_SET_MODE took, applied at the end of the step (a mode and
        #: its new plant clock start at a step boundary, so flight step 0 is a whole step).
        self._pending_mode: int | None = None
        #: lockstep: sim time (ns since boot) of flight time 0, once the companion has control.
        self.flight_epoch_ns: int | None = None
        self.loops = InnerLoops(config, self.vehicle)
        self._new_plant(self.scenario.initial_state)
        self.armed = False
        self.flying = False          # plant integrating (armed and off the stand)
        self.custom_mode = modes.start_mode(config.profile)
        self.hold_position = np.array(self.scenario.initial_state.position_m, dtype=float)
        self.hold_yaw = float(quat_to_euler(self.scenario.initial_state.quaternion_wxyz)[2])
        self.setpoint = None              # (kind, payload, receive time)
        #: ArduPilot GUIDED: the position a MAV_CMD_NAV_TAKEOFF climbs to (None: none asked)
        self.guided_target_m: np.ndarray | None = None
        self._last_setpoint_good = True
        self.stream_start_s: float | None = None
        self.last_setpoint_s: float | None = None
        self.streams = StreamSchedule(config.profile, config.telemetry_rates_hz)
        self.intervals_s = self.streams.intervals_s     # message id -> interval (s), 0 = off
        self.autopilot = AutopilotModes(config, self.loops)
        self.battery = Battery(config.battery_cells, config.battery_capacity_mah,
                               config.battery_current_a)
        self.params = ParamServer(config, self._send, self._statustext,
                                  lambda mapping: SimConfig.from_params(mapping),
                                  self.loops.retune)
        self._last_step_s: float | None = None
        self._next_heartbeat_s = 0.0
        self.counters = {'setpoints': 0, 'commands': 0, 'arm_requests': 0, 'mode_requests': 0,
                         'telemetry_sent': 0, 'failsafes': 0, 'handler_errors': 0,
                         'setpoints_stale': 0, 'telemetry_resent': 0, 'lockstep_steps': 0,
                         'setpoints_ignored': 0, 'control_errors': 0, 'commands_not_for_us': 0,
                         **{name: 0 for name in ENDPOINT_COUNTERS}}
        self.events: list[str] = []        # STATUSTEXTs sent, for tests and logs
        self.conn: Endpoint | None = None
        self._running = False
        self._stop_requested = False
        self._thread = None
        self.lock = threading.Lock()

    # --- plant --------------------------------------------------------------------------------

    def _new_plant(self, state: VehicleState, t_ns: int | None = None) -> None:
        if t_ns is None:
            t_ns = self.plant.t_ns if getattr(self, 'plant', None) else 0
        self.plant = Plant('rigid_body', self.vehicle, state, self.physics_ns,
                           self.scenario.disturbances, self.scenario.actuator_faults,
                           self.scenario.motor_faults, t_ns=t_ns)

    def state(self) -> VehicleState:
        """Return the vehicle state now (ENU/FLU)."""
        return self.plant.state()

    def time_boot_ms(self) -> int:
        """time_boot_ms of what is sent now: sim time in lockstep, else the monotonic clock."""
        if self.lockstep:
            return (self.sim_ns // NS_PER_MS) & 0xFFFFFFFF
        return int((self._clock() - self._boot_s) * 1000.0) & 0xFFFFFFFF

    def flight_ns(self) -> int | None:
        """Lockstep: flight time of the present step (ns), None before the companion took over."""
        if self.flight_epoch_ns is None:
            return None
        return self.sim_ns - self.flight_epoch_ns

    # --- connection ---------------------------------------------------------------------------

    def open(self) -> int:
        """Open the endpoint; returns the bound UDP port (0 for other transports)."""
        cfg = self.config
        self.conn = Endpoint(cfg.connection, cfg.system_id, cfg.component_id, self.counters,
                             signing_key_file=cfg.signing_key_file, signing_link_id=0,
                             peer_address=cfg.peer_address, peer_timeout_s=cfg.peer_timeout_s)
        return self.conn.local_port

    def start(self) -> None:
        """Run in a background thread (tests)."""
        self._running = True
        self._thread = threading.Thread(target=self.run, name='vehicle-sim', daemon=True)
        self._thread.start()

    def request_stop(self) -> None:
        """Make :meth:`run` / :meth:`run_lockstep` return after the present period (a signal).

        Kept if it comes before the loop starts: a stop asked for is never forgotten.
        """
        self._stop_requested = True
        self._running = False

    def stop(self) -> None:
        """Stop the background thread and close the endpoint."""
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.conn is not None:
            self.conn.close()

    def run(self, duration_s: float | None = None) -> None:
        """Step at ``rate_hz`` on the wall clock until stopped (or ``duration_s``)."""
        self._running = not self._stop_requested
        period_s = self.period_ns / NS_PER_S
        start = self._clock()
        next_s = start
        while self._running and (duration_s is None or self._clock() - start < duration_s):
            self.step()
            next_s += period_s
            if next_s < self._clock() - period_s:
                next_s = self._clock()      # fell far behind: no burst of catch-up steps
            # Wait out the period, taking messages as they come so a setpoint is never late.
            while self._running and (wait := next_s - self._clock()) > 0:
                if self.conn.select(wait):
                    with self.lock:
                        self._drain()

    def _drain(self, max_messages: int = 500) -> None:
        # bounded: a flood must not stop the physics
        for msg in self.conn.receive(max_messages):
            try:
                self._handle(msg)
            except Exception as err:  # no message may stop the vehicle: count, tell, go on
                self.counters['handler_errors'] += 1
                self._on_event({'event': 'handler_error', 'message': msg.get_type(),
                                'error': f'{type(err).__name__}: {err}'})

    def _send(self, msg) -> None:
        self.conn.send(msg)

    def _statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_WARNING) -> None:
        self.events.append(text)
        self._send(mavlink.MAVLink_statustext_message(severity, text.encode()[:50]))

    # --- one period ---------------------------------------------------------------------------

    def step(self) -> None:
        """Real time: read messages, fly one period (:meth:`advance`), send what is due."""
        with self.lock:
            self._drain()
            now_s = self._clock()
            self.advance(now_s)
            self._send_due(now_s)

    def advance(self, now_s: float) -> None:
        """Do the autopilot's and the plant's work of one period (failsafes, loops, physics)."""
        self._failsafes(now_s)
        if self._last_step_s is not None:
            self.battery.update(now_s - self._last_step_s, self.armed)
        self._last_step_s = now_s
        if self.flying:
            self.plant.step(self._guarded_control(now_s), self.period_ns)
            self._ground_contact()

    def _guarded_control(self, now_s: float) -> list[float]:
        # A setpoint that passed the checks on arrival must still never end the vehicle: if
        # its loops fail, it is dropped (counted, told) and the period is flown without it,
        # as the mode's own fallback (PX4's hold, ArduPilot's GUID_TIMEOUT level hold).
        try:
            return self._control(now_s)
        except (ValueError, ArithmeticError) as err:
            if self.setpoint is None:
                raise
            self.counters['control_errors'] += 1
            self._on_event({'event': 'setpoint_dropped', 'message': self.setpoint[0],
                            'error': f'{type(err).__name__}: {err}'})
            self.setpoint = None
            return self._control(now_s)

    # --- lockstep -----------------------------------------------------------------------------

    def lockstep_messages(self) -> list:
        """Lockstep: what step ``sim_ns`` sends: the HEARTBEAT when due, then its telemetry.

        The state messages (``LOCKSTEP_STATE_IDS``) with a non-zero interval go out at every
        step (lockstep needs one sample per step); the others on their schedule in sim time.
        All are stamped with the step's sim time.
        """
        now_s = self._clock()
        out = []
        if now_s >= self._next_heartbeat_s:
            self._next_heartbeat_s = now_s + self.config.heartbeat_period_s
            out.append(heartbeat(self.config.profile, self.armed, self.custom_mode))
        st = self.state()
        t_ms = self.time_boot_ms()
        due = set(self.streams.due(now_s))
        for mid, interval_s in self.intervals_s.items():    # TELEMETRY_IDS order: see config
            if interval_s > 0.0 and (mid in due or mid in LOCKSTEP_STATE_IDS):
                out.append(requests.stream_message(self, mid, st, t_ms))
                self.counters['telemetry_sent'] += 1
        return out

    def _state_streamed(self) -> frozenset:
        """Return the state messages (``LOCKSTEP_STATE_IDS``) streamed now."""
        return frozenset(mid for mid in LOCKSTEP_STATE_IDS if self.intervals_s.get(mid, 0.0) > 0.0)

    def receive(self, msg) -> None:
        """Handle one message from the companion (a decoded pymavlink message)."""
        with self.lock:
            self._handle(msg)

    def answered(self) -> bool:
        """Lockstep: True once the setpoint answering this step's telemetry has arrived."""
        return self.setpoint is not None and self.setpoint[2] == self._clock()

    def end_step(self) -> None:
        """Lockstep: fly the step with the setpoint that answered it, then move sim time on.

        A mode taken during the step starts at the next one (with the scenario's clock at 0:
        flight time 0 is the next step's telemetry).
        """
        with self.lock:
            self.advance(self._clock())
            if self._pending_mode is not None:
                self._apply_control(self._pending_mode)
                self._pending_mode = None
                self.flight_epoch_ns = self.sim_ns + self.period_ns
            self.sim_ns += self.period_ns
            self.counters['lockstep_steps'] += 1

    def run_lockstep(self, duration_s: float | None = None, resend_s: float = 0.2) -> None:
        """Lockstep over the connection until stopped, or flight time ``duration_s`` answered.

        Each step sends its messages, waits for the setpoint that answers them and only then
        flies the period. A wait longer than ``resend_s`` (wall clock: a lost datagram, a
        companion not listening yet) sends the same bytes again, as often as needed.
        """
        self._running = not self._stop_requested
        end_ns = None if duration_s is None else int(round(duration_s * NS_PER_S))
        while self._running:
            with self.lock:
                batch = [self._pack(msg) for msg in self.lockstep_messages()]
                streamed = self._state_streamed()
            self._write_all(batch)
            deadline = time.monotonic() + resend_s
            while self._running and not self.answered():
                wait = deadline - time.monotonic()
                if wait <= 0.0:
                    self._write_all(batch)
                    self.counters['telemetry_resent'] += 1
                    deadline = time.monotonic() + resend_s
                elif self.conn.select(wait):
                    with self.lock:
                        self._drain()
                        rebuild = self._state_streamed() != streamed
                        if rebuild:
                            # ArduPilot streams nothing until asked: the companion's requests
                            # came during this step, so the state it asked for goes out now
                            # (a batch without it could never be answered).
                            batch = [self._pack(msg) for msg in self.lockstep_messages()]
                            streamed = self._state_streamed()
                    if rebuild:
                        self._write_all(batch)
            flight_ns = self.flight_ns()
            if end_ns is not None and flight_ns is not None and flight_ns >= end_ns:
                return      # the answer to the last step is in: logged, not integrated
            if self._running:
                self.end_step()

    def _pack(self, msg) -> bytes:
        # As MAVLink.send, without the write: the bytes are kept to re-send unchanged.
        mav = self.conn.mav
        buf = msg.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(buf)
        return buf

    def _write_all(self, batch: list[bytes]) -> None:
        for buf in batch:
            self.conn.write(buf)

    # --- modes ------------------------------------------------------------------------------

    def mode_name(self) -> str:
        """Return the present mode's name (``OFFBOARD``, ``AUTO.LAND``, ``GUIDED``)."""
        return modes.mode_name(self.config.profile, self.custom_mode)

    def in_offboard(self) -> bool:
        """Tell whether the companion flies the vehicle (OFFBOARD, GUIDED, GUIDED_NOGPS)."""
        return modes.is_offboard(self.config.profile, self.custom_mode)

    def landing(self) -> bool:
        """Tell whether it descends to land: AUTO.LAND / LAND, or RTL's last phase."""
        return self.autopilot.landing(self.custom_mode)

    def _failsafes(self, now_s: float) -> None:
        if not self.in_offboard() or self.config.profile != modes.PX4:
            return
        timeout_s = self.config.offboard_loss_timeout_s
        if self.last_setpoint_s is None or now_s - self.last_setpoint_s > timeout_s:
            self.counters['failsafes'] += 1
            if self.config.offboard_loss_action == 'land':
                self._enter_land()
            else:
                self._enter_hold(modes.loiter_mode(modes.PX4))
            self._statustext(f'Failsafe: offboard lost, {self.mode_name()}')

    # --- control ------------------------------------------------------------------------------

    def _control(self, now_s: float) -> list[float]:
        """Return the plant inputs [U1..U4] this period, from the mode and the setpoint."""
        st = self.state()
        cfg = self.config
        if self.in_offboard():
            if self.config.profile == modes.PX4 and self.setpoint is not None:
                return self._track_setpoint(st)
            if self.config.profile == modes.ARDUPILOT:
                fresh = (self.setpoint is not None and self.last_setpoint_s is not None
                         and now_s - self.last_setpoint_s <= cfg.guid_timeout_s)
                if fresh:
                    return self._track_setpoint(st)
                if self.guided_target_m is not None:
                    return self.loops.position(st, self.guided_target_m, np.zeros(3),
                                               self.hold_yaw, False)
                # GUID_TIMEOUT: level, hold yaw, zero climb rate.
                yaw = float(quat_to_euler(st.quaternion_wxyz)[2])
                thrust = self.loops.climb_rate_thrust(st, 0.0)
                return self.loops.attitude(st, euler_to_quat(0.0, 0.0, yaw), thrust)
        return self.autopilot.inputs(st, self.custom_mode, self.hold_position, self.hold_yaw)

    def _track_setpoint(self, st: VehicleState) -> list[float]:
        kind, msg, _ = self.setpoint
        loops = self.loops
        if kind == 'actuator':
            torque_flu = frd_to_flu(np.asarray(msg.controls[0:3])
                                    * np.asarray(self.config.max_torque_nm))
            return loops.output(loops.thrust_from_norm(min(max(msg.controls[3], 0.0), 1.0)),
                                torque_flu)
        thrust_n = loops.attitude_target_thrust(st, msg.thrust)
        if msg.type_mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
            rates_flu = frd_to_flu(np.array([msg.body_roll_rate, msg.body_pitch_rate,
                                             msg.body_yaw_rate]))
            return loops.rates(st, rates_flu, thrust_n)
        return loops.attitude(st, quat_ned_frd_to_enu_flu(np.asarray(msg.q)), thrust_n)

    def _ground_contact(self) -> None:
        st = self.state()
        ground = self.config.ground_z_m
        if st.position_m[2] > ground:
            return
        position = np.array(st.position_m)
        position[2] = ground
        rest = VehicleState(position, np.zeros(3),
                            euler_to_quat(0.0, 0.0, float(quat_to_euler(st.quaternion_wxyz)[2])),
                            np.zeros(3))
        self._new_plant(rest)
        if self.landing():
            self._disarm()
            self._statustext('Landing detected, disarmed', mavlink.MAV_SEVERITY_INFO)

    # --- telemetry ----------------------------------------------------------------------------

    def _send_due(self, now_s: float) -> None:
        if now_s >= self._next_heartbeat_s:
            self._next_heartbeat_s = now_s + self.config.heartbeat_period_s
            self._send(heartbeat(self.config.profile, self.armed, self.custom_mode))
        due = self.streams.due(now_s)
        if due:
            st = self.state()
            t_ms = self.time_boot_ms()
            for mid in due:                      # position before attitude: see config.py
                self._send(requests.stream_message(self, mid, st, t_ms))
                self.counters['telemetry_sent'] += 1


def warm_up(config: SimConfig, vehicle: VehicleParams | None = None) -> None:
    """Fly a scratch copy of the vehicle a few periods, so its kernels compile (or load) now.

    numba compiles a kernel at its first call: without this, the first arm would compile the
    plant inside the loop, with no heartbeat for as long as that takes. Nothing is sent; the
    scratch vehicle has no endpoint.
    """
    scratch = VehicleSim(config, vehicle, clock=lambda: 0.0, on_event=lambda _event: None)
    scratch._statustext = lambda text, severity=0: None
    scratch._arm(True, False)
    for _ in range(3):
        scratch.advance(0.0)
    state = scratch.state()
    for msg_id in scratch.intervals_s:
        requests.stream_message(scratch, msg_id, state, 0)
