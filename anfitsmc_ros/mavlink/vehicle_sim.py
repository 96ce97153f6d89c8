"""A simulated vehicle behind a MAVLink endpoint: the rigid-body plant with an autopilot of its own.

The plant is ``core.plant`` (rigid-body model, the scenario's disturbances and faults). In front
of it sits a small autopilot that keeps the rules a companion computer meets on real firmware:

PX4 profile (HEARTBEAT autopilot 12, custom_mode = main << 16 | sub << 24)
    - OFFBOARD is accepted (MAV_CMD_DO_SET_MODE 1/6) only after setpoints have streamed for
      ``offboard_stream_s`` (else MAV_RESULT_TEMPORARILY_REJECTED, as PX4's commander does).
    - In OFFBOARD, no setpoint for ``offboard_loss_timeout_s`` (COM_OF_LOSS_T) -> the
      ``offboard_loss_action`` (COM_OBL_RC_ACT): AUTO.LAND or AUTO.LOITER, with a STATUSTEXT.
    - SET_ATTITUDE_TARGET (attitude or rates by type_mask) and SET_ACTUATOR_CONTROL_TARGET
      group 0 (normalised FRD torques + thrust, applied as torques).
ArduPilot profile (autopilot 3, custom_mode = Copter mode number)
    - GUIDED (4) and GUIDED_NOGPS (20) accept SET_ATTITUDE_TARGET; ``thrust`` is a thrust only
      with GUID_OPTIONS bit 3 (value 8), else a climb rate (0.5 = hold altitude).
    - ATC_ANGLE_BOOST: the thrust is divided by cos(tilt) (bounded) when it is on.
    - GUID_TIMEOUT: without an attitude target for that long the vehicle levels and holds its
      altitude. SET_ACTUATOR_CONTROL_TARGET is not supported (ignored).
    - PARAM_REQUEST_READ of GUID_OPTIONS and ATC_ANGLE_BOOST is answered with PARAM_VALUE.

Both: arming only on MAV_CMD_COMPONENT_ARM_DISARM; every command answered with COMMAND_ACK;
telemetry (LOCAL_POSITION_NED, ATTITUDE_QUATERNION, ODOMETRY) at the rates of
MAV_CMD_SET_MESSAGE_INTERVAL; optional MAVLink 2 signing. Until it is armed the vehicle is held
at the scenario's initial state (as on a stand); its own position hold flies every non-offboard
mode, LAND descends and disarms on the ground.

Run it with ``mavlink_vehicle_sim --ros-args --params-file config/vehicle_sim.yaml`` or
``python -m anfitsmc_ros.mavlink.vehicle_sim --connection udpin:127.0.0.1:14540``. It prints one
JSON line ``{"event": "listening", "port": N}`` once its socket is open.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import anfitsmc_ros.mavlink  # noqa: F401  (MAVLink 2 before mavutil loads a dialect)
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError, config_dir, get_number, get_vector, \
    load_param_file
from anfitsmc_ros.core.frames import euler_to_quat, quat_to_euler, quat_to_rotation_matrix
from anfitsmc_ros.core.plant import Plant
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.core.timebase import NS_PER_S
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.frames import (enu_to_ned, flu_to_frd, frd_to_flu,
                                         quat_enu_flu_to_ned_frd, quat_ned_frd_to_enu_flu)
from anfitsmc_ros.mavlink.wire import UNSIGNED_ALLOWED, count_bad_data, read_signing_key
from anfitsmc_ros.mavlink.setpoints import attitude_error_flu
from anfitsmc_ros.core.scenario import scenario_path

mavutil.set_dialect('common')

PROFILES = modes.PROFILES
NODE_NAME = 'mavlink_vehicle_sim'
TELEMETRY_IDS = {'LOCAL_POSITION_NED': mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                 'ATTITUDE_QUATERNION': mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                 'ODOMETRY': mavlink.MAVLINK_MSG_ID_ODOMETRY}
GUID_OPTIONS_THRUST = 8          # GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET.thrust is thrust
DISARM_FORCE_MAGIC = 21196       # MAV_CMD_COMPONENT_ARM_DISARM param2 that forces a disarm


@dataclass
class SimConfig:
    """The simulated vehicle's settings (config/vehicle_sim.yaml documents each one)."""

    connection: str = 'udpin:127.0.0.1:14540'
    profile: str = modes.PX4
    system_id: int = 1
    component_id: int = 1
    scenario: str = 'hover'
    rate_hz: float = 250.0
    heartbeat_period_s: float = 1.0
    telemetry_rates_hz: tuple = (50.0, 50.0, 0.0)   # LOCAL_POSITION_NED, ATTITUDE_QUATERNION, ODOMETRY
    odometry_child_frame: str = 'body_frd'
    offboard_stream_s: float = 1.0
    offboard_loss_timeout_s: float = 1.0
    offboard_loss_action: str = 'land'
    hover_thrust: float = 0.5
    max_torque_nm: tuple = (1.0, 1.0, 0.2)
    attitude_gain_per_s: tuple = (10.0, 10.0, 5.0)
    rate_gain_per_s: tuple = (40.0, 40.0, 20.0)
    max_rate_radps: tuple = (6.0, 6.0, 3.0)
    position_gain_per_s2: tuple = (2.0, 2.0, 4.0)
    velocity_gain_per_s: tuple = (2.5, 2.5, 3.5)
    max_tilt_rad: float = 0.6
    land_speed_mps: float = 0.7
    ground_z_m: float = 0.0
    guid_options: int = GUID_OPTIONS_THRUST
    guid_timeout_s: float = 3.0
    angle_boost: bool = False
    climb_rate_up_mps: float = 2.5
    climb_rate_down_mps: float = 1.5
    signing_key_file: str = ''

    @classmethod
    def from_params(cls, params: dict, source: str = '<vehicle_sim>') -> 'SimConfig':
        """Validate the sim's parameters; ConfigError names the key and the rule."""
        defaults = cls()
        p = dict(params)

        def number(key, **bounds):
            return get_number({key: p.get(key, getattr(defaults, key))}, key, source, **bounds)

        def vector(key, **bounds):
            return tuple(get_vector({key: p.get(key, list(getattr(defaults, key)))}, key, source,
                                    3, **bounds))

        def integer(key, low, high):
            value = p.get(key, getattr(defaults, key))
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ConfigError(source, key, f'must be an integer in [{low}, {high}], got {value!r}')
            return value

        def choice(key, allowed):
            value = p.get(key, getattr(defaults, key))
            if value not in allowed:
                raise ConfigError(source, key, f'must be one of {allowed}, got {value!r}')
            return value

        rates = p.get('telemetry_rates_hz', {})
        if not isinstance(rates, dict) or set(rates) - set(TELEMETRY_IDS):
            raise ConfigError(source, 'telemetry_rates_hz',
                              f'must map some of {tuple(TELEMETRY_IDS)} to rates (Hz)')
        default_rates = dict(zip(TELEMETRY_IDS, defaults.telemetry_rates_hz))
        telemetry = tuple(get_number({k: rates.get(k, default_rates[k])}, k, source, minimum=0.0,
                                     maximum=1000.0) for k in TELEMETRY_IDS)
        angle_boost = p.get('angle_boost', defaults.angle_boost)
        if not isinstance(angle_boost, bool):
            raise ConfigError(source, 'angle_boost', f'must be true or false, got {angle_boost!r}')
        key_file = p.get('signing_key_file', '')
        if not isinstance(key_file, str):
            raise ConfigError(source, 'signing_key_file', 'must be a file path (or empty: off)')
        connection = p.get('connection', defaults.connection)
        if not isinstance(connection, str) or not connection:
            raise ConfigError(source, 'connection', 'must be a pymavlink connection string')
        scenario = p.get('scenario', defaults.scenario)
        if not isinstance(scenario, str):
            raise ConfigError(source, 'scenario', 'must be a scenario name or file')
        return cls(
            connection=connection, profile=choice('profile', PROFILES),
            system_id=integer('system_id', 1, 255), component_id=integer('component_id', 1, 255),
            scenario=scenario, rate_hz=number('rate_hz', positive=True, maximum=2000.0),
            heartbeat_period_s=number('heartbeat_period_s', positive=True),
            telemetry_rates_hz=telemetry,
            odometry_child_frame=choice('odometry_child_frame', ('body_frd', 'local_ned')),
            offboard_stream_s=number('offboard_stream_s', minimum=0.0),
            offboard_loss_timeout_s=number('offboard_loss_timeout_s', positive=True),
            offboard_loss_action=choice('offboard_loss_action', ('land', 'hold')),
            hover_thrust=number('hover_thrust', minimum=0.05, maximum=0.95),
            max_torque_nm=vector('max_torque_nm', positive=True),
            attitude_gain_per_s=vector('attitude_gain_per_s', minimum=0.0),
            rate_gain_per_s=vector('rate_gain_per_s', minimum=0.0),
            max_rate_radps=vector('max_rate_radps', positive=True),
            position_gain_per_s2=vector('position_gain_per_s2', minimum=0.0),
            velocity_gain_per_s=vector('velocity_gain_per_s', minimum=0.0),
            max_tilt_rad=number('max_tilt_rad', positive=True, maximum=1.2),
            land_speed_mps=number('land_speed_mps', positive=True),
            ground_z_m=number('ground_z_m'),
            guid_options=integer('guid_options', 0, 0xFFFF),
            guid_timeout_s=number('guid_timeout_s', positive=True),
            angle_boost=angle_boost,
            climb_rate_up_mps=number('climb_rate_up_mps', positive=True),
            climb_rate_down_mps=number('climb_rate_down_mps', positive=True),
            signing_key_file=key_file,
        )


class VehicleSim:
    """The simulated autopilot + plant. ``step()`` runs one period; ``run()`` paces it in real time.

    Parameters
    ----------
    config : SimConfig
    vehicle : dict, optional
        Vehicle parameters (default ``config/vehicle.yaml``).
    clock : callable
        Monotonic seconds.
    """

    def __init__(self, config: SimConfig, vehicle: dict | None = None, clock=time.monotonic):
        self.config = config
        self.vehicle = vehicle or load_vehicle()
        self.scenario = load_scenario(scenario_path(config.scenario))
        self._clock = clock
        self._boot_s = clock()
        self.period_ns = int(round(NS_PER_S / config.rate_hz))
        self.physics_ns = self.scenario.physics_dt_ns
        if self.period_ns % self.physics_ns:
            raise ConfigError('<vehicle_sim>', 'rate_hz', f'the period ({self.period_ns} ns) must be '
                              f'a whole multiple of the scenario physics step ({self.physics_ns} ns)')
        self.weight_n = self.vehicle['mass_kg'] * self.vehicle['gravity_mps2']
        self.inertia = np.asarray(self.vehicle['inertia_kgm2'])
        self._new_plant(self.scenario.initial_state)
        self.armed = False
        self.flying = False          # plant integrating (armed and off the stand)
        if config.profile == modes.PX4:
            self.custom_mode = modes.px4_custom_mode(modes.PX4_MAIN_POSCTL)
        else:
            self.custom_mode = modes.APM_LOITER
        self.hold_position = np.array(self.scenario.initial_state.position_m, dtype=float)
        self.hold_yaw = float(quat_to_euler(self.scenario.initial_state.quaternion_wxyz)[2])
        self.setpoint = None              # (kind, payload, receive time)
        self.stream_start_s: float | None = None
        self.last_setpoint_s: float | None = None
        self.intervals_s = {mid: (1.0 / r if r > 0 else 0.0)
                            for mid, r in zip(TELEMETRY_IDS.values(), config.telemetry_rates_hz)}
        self._next_due = {mid: 0.0 for mid in self.intervals_s}
        self._next_heartbeat_s = 0.0
        self.counters = {'setpoints': 0, 'commands': 0, 'arm_requests': 0, 'mode_requests': 0,
                         'rejected_unsigned': 0, 'bad_crc': 0, 'garbage_bytes': 0,
                         'bad_frames': 0, 'telemetry_sent': 0, 'failsafes': 0}
        self.events: list[str] = []        # STATUSTEXTs sent, for tests and logs
        self.conn = None
        self._running = False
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
        """The vehicle state now (ENU/FLU)."""
        return self.plant.state()

    def time_boot_ms(self) -> int:
        return int((self._clock() - self._boot_s) * 1000.0) & 0xFFFFFFFF

    # --- connection ---------------------------------------------------------------------------

    def open(self) -> int:
        """Open the endpoint; returns the bound UDP port (0 for other transports)."""
        cfg = self.config
        self.conn = mavutil.mavlink_connection(cfg.connection, source_system=cfg.system_id,
                                               source_component=cfg.component_id,
                                               dialect='common')
        if cfg.signing_key_file:
            self.conn.setup_signing(read_signing_key(cfg.signing_key_file), sign_outgoing=True,
                                    allow_unsigned_callback=lambda mav, mid: mid in UNSIGNED_ALLOWED,
                                    link_id=0)
        port = getattr(self.conn, 'port', None)
        if port is not None and hasattr(port, 'getsockname'):
            return int(port.getsockname()[1])
        return 0

    def start(self) -> None:
        """Run in a background thread (tests)."""
        self._running = True
        self._thread = threading.Thread(target=self.run, name='vehicle-sim', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.conn is not None:
            self.conn.close()

    def run(self, duration_s: float | None = None) -> None:
        """Step at ``rate_hz`` on the wall clock until stopped (or ``duration_s``)."""
        self._running = True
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
        for _ in range(max_messages):      # bounded: a flood must not stop the physics
            msg = self.conn.recv_msg()
            if msg is None:
                return
            self._handle(msg)

    def _send(self, msg) -> None:
        self.conn.mav.send(msg)

    def _statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_WARNING) -> None:
        self.events.append(text)
        self._send(mavlink.MAVLink_statustext_message(severity, text.encode()[:50]))

    # --- one period ---------------------------------------------------------------------------

    def step(self) -> None:
        """Read messages, run the autopilot and the plant one period, send what is due."""
        with self.lock:
            self._drain()
            now_s = self._clock()
            self._failsafes(now_s)
            if self.flying:
                inputs = self._control(now_s)
                self.plant.step(inputs, self.period_ns)
                self._ground_contact()
            self._send_due(now_s)

    def _handle(self, msg) -> None:
        kind = msg.get_type()
        if kind == 'BAD_DATA':
            count_bad_data(self.counters, msg)
            return
        target = getattr(msg, 'target_system', self.config.system_id)
        if target not in (0, self.config.system_id):
            return
        now_s = self._clock()
        if kind == 'COMMAND_LONG':
            self._command(msg)
        elif kind == 'SET_ATTITUDE_TARGET':
            self._setpoint('attitude_target', msg, now_s)
        elif kind == 'PARAM_REQUEST_READ' and self.config.profile == modes.ARDUPILOT:
            self._param_value(msg)
        elif kind == 'SET_ACTUATOR_CONTROL_TARGET':
            if self.config.profile == modes.PX4 and msg.group_mlx == 0:
                self._setpoint('actuator', msg, now_s)

    def _setpoint(self, kind: str, msg, now_s: float) -> None:
        values = list(msg.q) + [msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate,
                                msg.thrust] if kind == 'attitude_target' else list(msg.controls)
        if not all(math.isfinite(v) for v in values):
            self.counters['bad_frames'] += 1
            return
        self.counters['setpoints'] += 1
        if self.last_setpoint_s is None or now_s - self.last_setpoint_s > 0.5:
            self.stream_start_s = now_s     # a gap starts a new stream (PX4 needs > 2 Hz)
        self.last_setpoint_s = now_s
        self.setpoint = (kind, msg, now_s)

    def _param_value(self, msg) -> None:
        name = msg.param_id.decode() if isinstance(msg.param_id, bytes) else str(msg.param_id)
        values = {'GUID_OPTIONS': float(self.config.guid_options),
                  'ATC_ANGLE_BOOST': 1.0 if self.config.angle_boost else 0.0}
        if name in values:
            self._send(mavlink.MAVLink_param_value_message(
                name.encode(), values[name], mavlink.MAV_PARAM_TYPE_INT32, len(values),
                list(values).index(name)))

    # --- commands -----------------------------------------------------------------------------

    def _ack(self, msg, result: int) -> None:
        self._send(mavlink.MAVLink_command_ack_message(msg.command, result))

    def _command(self, msg) -> None:
        self.counters['commands'] += 1
        cmd = msg.command
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self.counters['arm_requests'] += 1
            self._ack(msg, self._arm(msg.param1 > 0.5, int(msg.param2) == DISARM_FORCE_MAGIC))
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            self.counters['mode_requests'] += 1
            self._ack(msg, self._set_mode(msg))
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            self._enter_land()
            self._ack(msg, mavlink.MAV_RESULT_ACCEPTED)
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            mid, interval_us = int(msg.param1), msg.param2
            if mid not in self.intervals_s:
                self._ack(msg, mavlink.MAV_RESULT_DENIED)
                return
            if interval_us < 0:
                self.intervals_s[mid] = 0.0
            elif interval_us > 0:
                self.intervals_s[mid] = interval_us * 1e-6
            self._next_due[mid] = 0.0
            self._ack(msg, mavlink.MAV_RESULT_ACCEPTED)
        else:
            self._ack(msg, mavlink.MAV_RESULT_UNSUPPORTED)

    def _arm(self, arm: bool, force: bool) -> int:
        if arm:
            if not self.armed:
                self.armed = True
                self.flying = True
                st = self.state()
                self.hold_position = np.array(st.position_m)
                self.hold_yaw = float(quat_to_euler(st.quaternion_wxyz)[2])
            return mavlink.MAV_RESULT_ACCEPTED
        if self.flying and not force and self.state().position_m[2] > self.config.ground_z_m + 0.05:
            return mavlink.MAV_RESULT_DENIED     # PX4 and ArduPilot refuse to disarm in the air
        self._disarm()
        return mavlink.MAV_RESULT_ACCEPTED

    def _disarm(self) -> None:
        self.armed = False
        self.flying = False

    def _set_mode(self, msg) -> int:
        if int(msg.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED == 0:
            return mavlink.MAV_RESULT_UNSUPPORTED
        now_s = self._clock()
        if self.config.profile == modes.PX4:
            main, sub = int(msg.param2), int(msg.param3)
            if main == modes.PX4_MAIN_OFFBOARD:
                if (self.stream_start_s is None or self.last_setpoint_s is None
                        or now_s - self.last_setpoint_s > 0.5
                        or now_s - self.stream_start_s < self.config.offboard_stream_s):
                    return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
                self._take_control(modes.px4_custom_mode(main))
                return mavlink.MAV_RESULT_ACCEPTED
            if main == modes.PX4_MAIN_AUTO and sub == modes.PX4_SUB_AUTO_LAND:
                self._enter_land()
                return mavlink.MAV_RESULT_ACCEPTED
            if main in (modes.PX4_MAIN_POSCTL, modes.PX4_MAIN_AUTO):
                self._enter_hold(modes.px4_custom_mode(main, sub))
                return mavlink.MAV_RESULT_ACCEPTED
            return mavlink.MAV_RESULT_DENIED
        number = int(msg.param2)
        if number in (modes.APM_GUIDED, modes.APM_GUIDED_NOGPS):
            self._take_control(number)
            self.last_setpoint_s = now_s        # GUID_TIMEOUT counts from entering the mode
            return mavlink.MAV_RESULT_ACCEPTED
        if number == modes.APM_LAND:
            self._enter_land()
            return mavlink.MAV_RESULT_ACCEPTED
        if number in (modes.APM_LOITER, modes.APM_ALT_HOLD, 17):
            self._enter_hold(number)
            return mavlink.MAV_RESULT_ACCEPTED
        return mavlink.MAV_RESULT_FAILED

    def _take_control(self, custom_mode: int) -> None:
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
        if self.config.profile == modes.PX4:
            self.custom_mode = modes.px4_custom_mode(modes.PX4_MAIN_AUTO, modes.PX4_SUB_AUTO_LAND)
        else:
            self.custom_mode = modes.APM_LAND

    # --- modes ------------------------------------------------------------------------------

    def mode_name(self) -> str:
        return modes.mode_name(self.config.profile, self.custom_mode)

    def in_offboard(self) -> bool:
        if self.config.profile == modes.PX4:
            return modes.px4_mode_parts(self.custom_mode)[0] == modes.PX4_MAIN_OFFBOARD
        return self.custom_mode in (modes.APM_GUIDED, modes.APM_GUIDED_NOGPS)

    def landing(self) -> bool:
        if self.config.profile == modes.PX4:
            return self.custom_mode == modes.px4_custom_mode(modes.PX4_MAIN_AUTO, modes.PX4_SUB_AUTO_LAND)
        return self.custom_mode == modes.APM_LAND

    def _failsafes(self, now_s: float) -> None:
        if not self.in_offboard() or self.config.profile != modes.PX4:
            return
        if self.last_setpoint_s is None or now_s - self.last_setpoint_s > self.config.offboard_loss_timeout_s:
            self.counters['failsafes'] += 1
            if self.config.offboard_loss_action == 'land':
                self._enter_land()
            else:
                self._enter_hold(modes.px4_custom_mode(modes.PX4_MAIN_AUTO, modes.PX4_SUB_AUTO_LOITER))
            self._statustext(f'Failsafe: offboard lost, {self.mode_name()}')

    # --- control ------------------------------------------------------------------------------

    def _control(self, now_s: float) -> list[float]:
        """The plant inputs [U1..U4] this period, from the mode and the setpoint."""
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
                # GUID_TIMEOUT: level, hold yaw, zero climb rate.
                yaw = float(quat_to_euler(st.quaternion_wxyz)[2])
                thrust = self._climb_rate_thrust(st, 0.0)
                return self._attitude_inputs(st, euler_to_quat(0.0, 0.0, yaw), thrust)
        target = self.hold_position.copy()
        velocity_sp = np.zeros(3)
        if self.landing():
            target[2] = st.position_m[2]
            velocity_sp[2] = -cfg.land_speed_mps
        return self._position_inputs(st, target, velocity_sp, self.hold_yaw)

    def _thrust_from_norm(self, norm: float) -> float:
        return float(norm) / self.config.hover_thrust * self.weight_n

    def _track_setpoint(self, st: VehicleState) -> list[float]:
        kind, msg, _ = self.setpoint
        if kind == 'actuator':
            torque_flu = frd_to_flu(np.asarray(msg.controls[0:3]) * np.asarray(self.config.max_torque_nm))
            return [self._thrust_from_norm(min(max(msg.controls[3], 0.0), 1.0)), *torque_flu]
        thrust_n = self._attitude_target_thrust(st, msg.thrust)
        if msg.type_mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
            rates_flu = frd_to_flu(np.array([msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate]))
            return self._rate_inputs(st, rates_flu, thrust_n)
        return self._attitude_inputs(st, quat_ned_frd_to_enu_flu(np.asarray(msg.q)), thrust_n)

    def _attitude_target_thrust(self, st: VehicleState, thrust_field: float) -> float:
        thrust_field = min(max(float(thrust_field), 0.0), 1.0)
        if self.config.profile == modes.ARDUPILOT and not self.config.guid_options & GUID_OPTIONS_THRUST:
            # Climb-rate semantics: 0.5 holds altitude, 1 climbs at the maximum rate.
            if thrust_field >= 0.5:
                climb = (thrust_field - 0.5) * 2.0 * self.config.climb_rate_up_mps
            else:
                climb = (thrust_field - 0.5) * 2.0 * self.config.climb_rate_down_mps
            return self._climb_rate_thrust(st, climb)
        thrust_n = self._thrust_from_norm(thrust_field)
        if self.config.profile == modes.ARDUPILOT and self.config.angle_boost:
            thrust_n /= max(self._cos_tilt(st), 0.5)
        return thrust_n

    @staticmethod
    def _cos_tilt(st: VehicleState) -> float:
        return float(quat_to_rotation_matrix(st.quaternion_wxyz)[2, 2])

    def _climb_rate_thrust(self, st: VehicleState, climb_rate_mps: float) -> float:
        accel = self.config.velocity_gain_per_s[2] * (climb_rate_mps - st.velocity_mps[2])
        return self.vehicle['mass_kg'] * (self.vehicle['gravity_mps2'] + accel) / max(self._cos_tilt(st), 0.5)

    def _position_inputs(self, st: VehicleState, target_m: np.ndarray, velocity_sp: np.ndarray,
                         yaw_rad: float) -> list[float]:
        cfg = self.config
        accel = (np.asarray(cfg.position_gain_per_s2) * (target_m - st.position_m)
                 + np.asarray(cfg.velocity_gain_per_s) * (velocity_sp - st.velocity_mps))
        if self.landing():
            accel[2] = cfg.velocity_gain_per_s[2] * (velocity_sp[2] - st.velocity_mps[2])
        g = self.vehicle['gravity_mps2']
        m = self.vehicle['mass_kg']
        az = max(accel[2] + g, 0.2 * g)
        thrust_n = m * math.sqrt(accel[0] ** 2 + accel[1] ** 2 + az ** 2)
        s, c = math.sin(yaw_rad), math.cos(yaw_rad)
        roll = math.asin(max(-1.0, min(1.0, m * (accel[0] * s - accel[1] * c) / thrust_n)))
        pitch = math.atan2(accel[0] * c + accel[1] * s, az)
        roll = max(-cfg.max_tilt_rad, min(cfg.max_tilt_rad, roll))
        pitch = max(-cfg.max_tilt_rad, min(cfg.max_tilt_rad, pitch))
        return self._attitude_inputs(st, euler_to_quat(roll, pitch, yaw_rad), thrust_n)

    def _attitude_inputs(self, st: VehicleState, q_desired: np.ndarray, thrust_n: float) -> list[float]:
        error = attitude_error_flu(st.quaternion_wxyz, q_desired)
        rates = np.asarray(self.config.attitude_gain_per_s) * error
        limit = np.asarray(self.config.max_rate_radps)
        return self._rate_inputs(st, np.clip(rates, -limit, limit), thrust_n)

    def _rate_inputs(self, st: VehicleState, rates_flu: np.ndarray, thrust_n: float) -> list[float]:
        omega = np.asarray(st.body_rates_radps)
        torque = (self.inertia * np.asarray(self.config.rate_gain_per_s) * (rates_flu - omega)
                  + np.cross(omega, self.inertia * omega))
        return [max(float(thrust_n), 0.0), *(float(t) for t in torque)]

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
            self._send(self.heartbeat())
        st = self.state()
        t_ms = self.time_boot_ms()
        for mid in TELEMETRY_IDS.values():      # position before attitude: see telemetry.py
            interval = self.intervals_s[mid]
            if interval <= 0.0 or now_s < self._next_due[mid]:
                continue
            self._next_due[mid] = max(self._next_due[mid] + interval, now_s - interval)
            self._send(self.telemetry_message(mid, st, t_ms))
            self.counters['telemetry_sent'] += 1

    def heartbeat(self):
        """This vehicle's HEARTBEAT: base_mode flags, custom_mode of the profile."""
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        autopilot = (mavlink.MAV_AUTOPILOT_PX4 if self.config.profile == modes.PX4
                     else mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, autopilot, base,
                                                 self.custom_mode, status, 3)

    def telemetry_message(self, msg_id: int, st: VehicleState, t_ms: int):
        """LOCAL_POSITION_NED, ATTITUDE_QUATERNION or ODOMETRY of a state (NED/FRD)."""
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
        if self.config.odometry_child_frame == 'body_frd':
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


# --- entry point ----------------------------------------------------------------------------------

def _ros_params_file(argv: list[str]) -> str | None:
    """The ``--params-file`` of a ``--ros-args`` command line (``ros2 run`` style), if any."""
    if '--params-file' in argv:
        index = argv.index('--params-file')
        if index + 1 < len(argv):
            return argv[index + 1]
    return None


def main(argv: list[str] | None = None) -> int:
    """``mavlink_vehicle_sim``: run the simulated vehicle until Ctrl-C (or ``--duration``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_file = _ros_params_file(argv)
    own = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    parser = argparse.ArgumentParser(prog=NODE_NAME, description=__doc__.split('\n')[0])
    parser.add_argument('--params-file', default=ros_file,
                        help='ROS 2 param file with a mavlink_vehicle_sim section '
                             '(default config/vehicle_sim.yaml)')
    parser.add_argument('--connection', help='override: pymavlink connection string')
    parser.add_argument('--profile', choices=PROFILES, help='override: autopilot to behave as')
    parser.add_argument('--scenario', help='override: scenario name or file')
    parser.add_argument('--duration', type=float, default=None, help='stop after this many s')
    args = parser.parse_args(own)
    path = Path(args.params_file) if args.params_file else config_dir() / 'vehicle_sim.yaml'
    try:
        params = load_param_file(path, NODE_NAME)
        for key in ('connection', 'profile', 'scenario'):
            if getattr(args, key):
                params[key] = getattr(args, key)
        sim = VehicleSim(SimConfig.from_params(params, str(path)))
        port = sim.open()
    except (ConfigError, OSError, ValueError) as err:
        print(f'{NODE_NAME}: {err}', file=sys.stderr)
        return 2
    print(json.dumps({'event': 'listening', 'port': port, 'profile': sim.config.profile}),
          flush=True)
    try:
        sim.run(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        print(json.dumps({'event': 'stopped', **sim.counters}), flush=True)
        sim.conn.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
