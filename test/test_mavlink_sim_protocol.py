# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated vehicle's MAVLink protocol over real bytes: streams, requests, parameters, modes.

The vehicle runs in this process on a fake clock (its ``step()`` called with simulated time),
so stream counts are exact; every request and answer crosses a UDP socket as MAVLink 2 bytes
decoded by an independent pymavlink connection.
"""
from __future__ import annotations

import math
import struct

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import config_dir, load_param_file
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.sim import SimConfig, VehicleSim
from anfitsmc_ros.mavlink.sim import params as params_module
from anfitsmc_ros.mavlink.sim.config import PX4_DEFAULTS
from anfitsmc_ros.mavlink.sim.params import param_table

STEP_S = 0.004


class FakeClock:
    def __init__(self):
        self.steps = 0

    def __call__(self) -> float:
        return self.steps * STEP_S       # k * dt, never accumulated: exact due times


class Rig:
    """A vehicle on a fake clock and a ground station socket that talks to it."""

    def __init__(self, **overrides):
        params = load_param_file(config_dir() / 'vehicle_sim.yaml', 'mavlink_vehicle_sim')
        params.update({'connection': 'udpin:127.0.0.1:0'})
        params.update(overrides)
        self.clock = FakeClock()
        self.sim = VehicleSim(SimConfig.from_params(params), clock=self.clock)
        port = self.sim.open()
        self.gcs = mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}', source_system=255,
                                              source_component=190, dialect='common')
        self.received: list = []
        self.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))   # the sim learns us

    def send(self, msg) -> None:
        self.gcs.mav.send(msg)

    def command(self, command: int, *params) -> None:
        params = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(1, 1, command, 0, *params))

    def run(self, duration_s: float) -> None:
        """Step the vehicle ``duration_s`` of simulated time, reading what it sends."""
        for k in range(int(round(duration_s / STEP_S))):
            self._step_until_received()
            if k % 25 == 0:
                self._read()
        self._read()

    def _step_until_received(self) -> None:
        self.sim.step()
        self.clock.steps += 1

    def _read(self) -> None:
        while (msg := self.gcs.recv_msg()) is not None:
            self.received.append(msg)

    def settle(self) -> None:
        """One step with the socket's pending requests read: the answer arrives."""
        for _ in range(200):          # loopback delivery is not instant: bounded by steps
            before = len(self.received)
            self.run(STEP_S)
            if len(self.received) > before and any(
                    m.get_type() == 'COMMAND_ACK' for m in self.received[before:]):
                return

    def of(self, kind: str) -> list:
        return [m for m in self.received if m.get_type() == kind]

    def clear(self) -> None:
        self._read()
        self.received.clear()

    def acks(self, command: int) -> list[int]:
        return [m.result for m in self.of('COMMAND_ACK') if m.command == command]

    def close(self) -> None:
        self.gcs.close()
        self.sim.conn.close()


@pytest.fixture
def rig():
    made = []

    def make(**overrides) -> Rig:
        made.append(Rig(**overrides))
        return made[-1]
    yield make
    for r in made:
        r.close()


def wait_answer(r: Rig, predicate, max_s: float = 2.0) -> None:
    """Step until ``predicate()`` (simulated time, bounded)."""
    for _ in range(int(max_s / STEP_S / 5)):
        if predicate():
            return
        r.run(5 * STEP_S)
    assert predicate()


# --- streams ------------------------------------------------------------------------------

PX4_COUNTS_10S = {'SYS_STATUS': 50, 'EXTENDED_SYS_STATE': 50, 'HOME_POSITION': 5,
                  'BATTERY_STATUS': 5, 'GLOBAL_POSITION_INT': 500, 'LOCAL_POSITION_NED': 300,
                  'ODOMETRY': 300, 'ATTITUDE': 1000, 'ATTITUDE_QUATERNION': 500, 'HEARTBEAT': 10}


def test_px4_streams_its_onboard_defaults_at_exact_rates(rig):
    r = rig(profile='px4')
    r.run(10.0)
    counts = {kind: len(r.of(kind)) for kind in PX4_COUNTS_10S}
    assert counts == PX4_COUNTS_10S


def test_ardupilot_streams_nothing_until_asked_then_the_group(rig):
    r = rig(profile='ardupilot')
    r.run(2.0)
    assert {m.get_type() for m in r.received} == {'HEARTBEAT'}
    r.send(mavlink.MAVLink_request_data_stream_message(1, 1, mavlink.MAV_DATA_STREAM_POSITION,
                                                       4, 1))
    r.run(STEP_S * 10)
    r.clear()
    r.run(10.0)
    assert len(r.of('GLOBAL_POSITION_INT')) == 40 and len(r.of('LOCAL_POSITION_NED')) == 40
    assert not r.of('ATTITUDE') and not r.of('SYS_STATUS')


def test_set_message_interval_sets_default_and_off(rig):
    r = rig(profile='px4')
    attitude = mavlink.MAVLINK_MSG_ID_ATTITUDE
    r.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, attitude, 40000)     # 25 Hz
    r.settle()
    assert r.acks(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL) == [mavlink.MAV_RESULT_ACCEPTED]
    r.clear()
    r.run(4.0)
    assert len(r.of('ATTITUDE')) == 100
    r.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, attitude, -1)
    r.settle()
    r.clear()
    r.run(1.0)
    assert not r.of('ATTITUDE') and len(r.of('ATTITUDE_QUATERNION')) == 50
    r.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, attitude, 0)          # PX4's default, 100 Hz
    r.settle()
    r.clear()
    r.run(1.0)
    assert len(r.of('ATTITUDE')) == 100
    r.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE, 1e5)
    r.settle()                                     # a message it never sends
    assert r.acks(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)[-1] == mavlink.MAV_RESULT_DENIED


def test_request_message_and_home_position_answer_once(rig):
    r = rig(profile='ardupilot')               # streams nothing: whatever comes was asked for
    r.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
    r.settle()
    r.run(0.5)
    assert r.acks(mavlink.MAV_CMD_REQUEST_MESSAGE) == [mavlink.MAV_RESULT_ACCEPTED]
    homes = r.of('HOME_POSITION')
    assert len(homes) == 1
    cfg = r.sim.config
    assert (homes[0].latitude, homes[0].longitude) == (round(cfg.home_lat_deg * 1e7),
                                                       round(cfg.home_lon_deg * 1e7))
    assert homes[0].altitude == round(cfg.home_alt_m * 1000)
    r.command(mavlink.MAV_CMD_GET_HOME_POSITION)
    r.settle()
    r.run(0.5)
    assert len(r.of('HOME_POSITION')) == 2
    r.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
    r.settle()
    r.run(0.5)
    (gpi,) = r.of('GLOBAL_POSITION_INT')
    start_m = r.sim.scenario.initial_state.position_m
    assert gpi.relative_alt == round(float(start_m[2]) * 1000)
    assert gpi.alt == round((cfg.home_alt_m + float(start_m[2])) * 1000)
    r.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT)
    r.settle()
    r.run(0.2)
    (gps,) = r.of('GPS_RAW_INT')                   # a 3D fix where the vehicle is
    assert gps.fix_type == mavlink.GPS_FIX_TYPE_3D_FIX and gps.lat == gpi.lat
    r.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE)
    r.settle()
    assert r.acks(mavlink.MAV_CMD_REQUEST_MESSAGE)[-1] == mavlink.MAV_RESULT_UNSUPPORTED
    r.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    r.settle()
    r.run(0.2)
    (version,) = r.of('AUTOPILOT_VERSION')
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST


# --- parameters ---------------------------------------------------------------------------

def _values(r: Rig) -> dict:
    return {m.param_id: m for m in r.of('PARAM_VALUE')}


@pytest.mark.parametrize('profile', ['px4', 'ardupilot'])
def test_param_list_sends_every_parameter_with_index_and_count(rig, profile):
    r = rig(profile=profile)
    r.send(mavlink.MAVLink_param_request_list_message(1, 1))
    r.run(0.2)
    values = r.of('PARAM_VALUE')
    expected = [p.name for p in param_table(r.sim.config, profile)]
    assert [m.param_id for m in values] == expected
    assert {m.param_count for m in values} == {len(expected)}
    assert [m.param_index for m in values] == list(range(len(expected)))
    names = set(expected)
    if profile == 'px4':
        assert {'MPC_THR_HOVER', 'COM_OF_LOSS_T', 'MC_ROLLRATE_P', 'MPC_XY_P'} <= names
        assert not names & {'GUID_OPTIONS', 'MOT_THST_HOVER'}
        assert {m.param_type for m in values} == {mavlink.MAV_PARAM_TYPE_INT32,
                                                  mavlink.MAV_PARAM_TYPE_REAL32}
    else:
        assert {'GUID_OPTIONS', 'GUID_TIMEOUT', 'ATC_ANGLE_BOOST', 'MOT_THST_HOVER',
                'ANGLE_MAX', 'ATC_RAT_RLL_P'} <= names
        assert _values(r)['ATC_ANGLE_BOOST'].param_type == mavlink.MAV_PARAM_TYPE_INT8
        assert _values(r)['ANGLE_MAX'].param_value == round(      # an INT16: whole cdeg
            math.degrees(r.sim.config.max_tilt_rad) * 100.0)


def test_param_table_follows_the_config_fields():
    # A field the config gains joins the protocol by naming its parameter in its metadata.
    import dataclasses

    @dataclasses.dataclass
    class Extended(SimConfig):
        land_alt1_m: float = dataclasses.field(
            default=10.0, metadata={'mavlink_param': {'px4': 'MPC_LAND_ALT1'}})
    names = [p.name for p in param_table(Extended(), 'px4')]
    assert names[-1] == 'MPC_LAND_ALT1' and 'MPC_LAND_ALT1' not in [
        p.name for p in param_table(Extended(), 'ardupilot')]
    # The inner loops' parameters are the profile's own, at their field's place, by name.
    assert sorted(PX4_DEFAULTS) == [p.name for p in param_table(SimConfig(), 'px4')
                                    if p.field == 'px4']
    assert not {p.field for p in param_table(SimConfig(), 'ardupilot')} & {'px4'}


def test_param_table_refuses_a_mapping_that_does_not_fit_the_config(monkeypatch):
    # A mapping naming a field the config no longer has (a rename, a removal) must not
    # shrink the table silently; nor may a name stand for two parameters.
    import dataclasses
    monkeypatch.setitem(params_module.FIELD_PARAMS, 'rate_gain_per_s',
                        ({modes.PX4: ('MC_ROLLRATE_P', params_module.REAL32)}, None))
    with pytest.raises(params_module.ParamTableError, match='rate_gain_per_s'):
        param_table(SimConfig(), 'ardupilot')
    with pytest.raises(params_module.ParamTableError):
        VehicleSim(SimConfig())           # the vehicle does not start with it
    monkeypatch.undo()

    @dataclasses.dataclass
    class Twice(SimConfig):
        yaw_weight: float = dataclasses.field(
            default=0.4, metadata={'mavlink_param': {'px4': 'MC_YAW_WEIGHT'}})
    with pytest.raises(params_module.ParamTableError, match='MC_YAW_WEIGHT'):
        param_table(Twice(), 'px4')
    assert param_table(Twice(), 'ardupilot')


def test_param_read_by_name_and_by_index(rig):
    r = rig(profile='ardupilot', guid_options=8)
    r.send(mavlink.MAVLink_param_request_read_message(1, 1, b'GUID_OPTIONS', -1))
    r.send(mavlink.MAVLink_param_request_read_message(1, 1, b'', 0))
    r.send(mavlink.MAVLink_param_request_read_message(1, 1, b'NO_SUCH_PARAM', -1))
    r.run(0.2)
    values = r.of('PARAM_VALUE')
    assert len(values) == 2
    assert (values[0].param_id, values[0].param_value) == ('GUID_OPTIONS', 8.0)
    assert values[1].param_index == 0
    assert values[1].param_id == param_table(r.sim.config, 'ardupilot')[0].name


def test_param_set_echoes_changes_the_vehicle_and_takes_real32_as_ardupilot_does(rig):
    r = rig(profile='ardupilot', guid_options=8)
    real32, int32 = mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT32
    r.send(mavlink.MAVLink_param_set_message(1, 1, b'GUID_OPTIONS', 0.0, int32))
    r.run(0.2)
    (echo,) = r.of('PARAM_VALUE')
    assert (echo.param_id, echo.param_value, echo.param_type) == ('GUID_OPTIONS', 0.0, int32)
    assert r.sim.config.guid_options == 0          # the climb-rate semantics are on now
    r.clear()
    # ArduPilot sets by the parameter's own type (DroneKit always sends REAL32).
    r.send(mavlink.MAVLink_param_set_message(1, 1, b'GUID_OPTIONS', 8.0, real32))
    r.send(mavlink.MAVLink_param_set_message(1, 1, b'MOT_THST_HOVER', 2.0, real32))  # > 0.95
    r.send(mavlink.MAVLink_param_set_message(1, 1, b'MOT_THST_HOVER', math.nan, real32))
    r.send(mavlink.MAVLink_param_set_message(1, 1, b'ATC_RAT_RLL_P', 0.2, real32))
    r.send(mavlink.MAVLink_param_set_message(1, 1, b'ATC_RATE_FF_ENAB', 2.0, real32))  # > 1
    r.run(0.2)
    echoes = [(m.param_id, m.param_value) for m in r.of('PARAM_VALUE')]
    assert echoes == [('GUID_OPTIONS', 8.0), ('MOT_THST_HOVER', 0.5), ('MOT_THST_HOVER', 0.5),
                      ('ATC_RAT_RLL_P', pytest.approx(0.2)), ('ATC_RATE_FF_ENAB', 1.0)]
    assert r.sim.config.guid_options == 8 and r.sim.config.hover_thrust == 0.5
    gain = struct.unpack('<f', struct.pack('<f', 0.2))[0]      # 0.2 as the float32 sent
    assert r.sim.config.ardupilot['ATC_RAT_RLL_P'] == gain
    assert r.sim.loops.law.kp[0] == gain                 # the loop flies the new gain now
    assert r.sim.config.ardupilot['ATC_RATE_FF_ENAB'] == 1.0
    # An INT16 goes out whole, and what was read can be written back (as REAL32 too).
    r.clear()
    r.send(mavlink.MAVLink_param_request_read_message(1, 1, b'ANGLE_MAX', -1))
    r.run(0.2)
    (angle,) = r.of('PARAM_VALUE')
    assert angle.param_type == mavlink.MAV_PARAM_TYPE_INT16
    assert angle.param_value == round(angle.param_value) == round(
        math.degrees(r.sim.config.max_tilt_rad) * 100.0)
    r.clear()
    r.send(mavlink.MAVLink_param_set_message(1, 1, b'ANGLE_MAX', angle.param_value, real32))
    r.send(mavlink.MAVLink_param_set_message(1, 1, b'ANGLE_MAX', 2999.995, real32))
    r.run(0.2)
    assert [m.param_value for m in r.of('PARAM_VALUE')] == [angle.param_value, 3000.0]
    assert r.sim.config.max_tilt_rad == pytest.approx(math.radians(30.0))
    assert not [m for m in r.of('STATUSTEXT') if 'ANGLE_MAX' in m.text]


def test_px4_integer_parameters_are_bytewise_int32(rig):
    r = rig(profile='px4', offboard_loss_action='land')
    int32 = mavlink.MAV_PARAM_TYPE_INT32
    r.send(mavlink.MAVLink_param_request_read_message(1, 1, b'COM_OBL_RC_ACT', -1))
    r.run(0.2)
    (value,) = r.of('PARAM_VALUE')
    assert value.param_type == int32
    assert struct.unpack('<i', struct.pack('<f', value.param_value))[0] == 4     # Land
    hold = struct.unpack('<f', struct.pack('<i', 5))[0]
    r.send(mavlink.MAVLink_param_set_message(1, 1, b'COM_OBL_RC_ACT', hold, int32))
    r.run(0.2)
    assert r.sim.config.offboard_loss_action == 'hold'
    r.send(mavlink.MAVLink_param_set_message(1, 1, b'COM_OBL_RC_ACT', 4.0,
                                             mavlink.MAV_PARAM_TYPE_REAL32))   # PX4: by type
    r.run(0.2)
    assert r.sim.config.offboard_loss_action == 'hold'
    assert len([m for m in r.of('STATUSTEXT') if 'type mismatch' in m.text]) == 1
    r.send(mavlink.MAVLink_param_set_message(1, 1, b'MPC_XY_P', 1.5,
                                             mavlink.MAV_PARAM_TYPE_REAL32))
    r.run(0.2)
    assert r.sim.config.position_gain_per_s2[:2] == (1.5, 1.5)     # one PX4 gain for x and y


# --- modes and arming ---------------------------------------------------------------------

def set_mode(r: Rig, *params) -> int:
    r.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, *params)
    r.settle()
    return r.acks(mavlink.MAV_CMD_DO_SET_MODE)[-1]


def arm(r: Rig, on: bool = True) -> int:
    r.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if on else 0.0)
    r.settle()
    return r.acks(mavlink.MAV_CMD_COMPONENT_ARM_DISARM)[-1]


def test_ardupilot_modes_and_arming_rules(rig):
    r = rig(profile='ardupilot')
    for number in (0, 2, 4, 5, 6, 9, 20):          # STABILIZE ... GUIDED_NOGPS: all flown
        assert set_mode(r, number) == mavlink.MAV_RESULT_ACCEPTED, number
    assert set_mode(r, 3) == mavlink.MAV_RESULT_FAILED            # AUTO: not modelled
    for number in (9, 6):                                          # LAND, RTL: not armable
        set_mode(r, number)
        assert arm(r) == mavlink.MAV_RESULT_FAILED and not r.sim.armed
    assert any('Mode not armable' in m.text for m in r.of('STATUSTEXT'))
    set_mode(r, 0)
    assert arm(r) == mavlink.MAV_RESULT_ACCEPTED and r.sim.mode_name() == 'STABILIZE'


def test_ardupilot_without_position_estimate_refuses_position_modes(rig):
    r = rig(profile='ardupilot', position_estimate=False)
    assert set_mode(r, modes.APM_GUIDED) == mavlink.MAV_RESULT_FAILED
    assert set_mode(r, modes.APM_GUIDED_NOGPS) == mavlink.MAV_RESULT_ACCEPTED
    assert arm(r) == mavlink.MAV_RESULT_ACCEPTED
    assert arm(r, False) == mavlink.MAV_RESULT_DENIED            # in the air (on its stand)
    r.run(0.2)
    (status, *_) = r.of('SYS_STATUS') or [None]
    assert status is None                                           # ArduPilot: not streamed


def test_px4_modes_and_arming_rules(rig):
    r = rig(profile='px4')
    assert set_mode(r, 2) == mavlink.MAV_RESULT_ACCEPTED and r.sim.mode_name() == 'ALTCTL'
    assert set_mode(r, 7) == mavlink.MAV_RESULT_DENIED              # STABILIZED: not flown
    assert set_mode(r, 4, 6) == mavlink.MAV_RESULT_ACCEPTED         # AUTO.LAND
    assert arm(r) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert set_mode(r, 4, 5) == mavlink.MAV_RESULT_ACCEPTED and r.sim.mode_name() == 'AUTO.RTL'
    assert arm(r) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert set_mode(r, 6) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED   # no setpoint stream
    assert set_mode(r, 4, 3) == mavlink.MAV_RESULT_ACCEPTED and arm(r) == 0
    assert r.sim.mode_name() == 'AUTO.LOITER'


def _landed_states(r: Rig) -> list[int]:
    states = [m.landed_state for m in r.of('EXTENDED_SYS_STATE')]
    return [s for i, s in enumerate(states) if i == 0 or states[i - 1] != s]


def test_px4_rtl_climbs_returns_lands_and_disarms(rig):
    r = rig(profile='px4', rtl_altitude_m=3.0, scenario='hover')
    r.sim._new_plant(r.sim.state())
    assert arm(r) == 0
    set_mode(r, 3)                                                  # POSCTL at the start
    r.sim.hold_position[:2] = (4.0, -3.0)                           # fly 5 m from home first
    r.run(6.0)
    assert math.dist(r.sim.state().position_m[:2], (4.0, -3.0)) < 0.3
    r.clear()
    assert set_mode(r, 4, 5) == mavlink.MAV_RESULT_ACCEPTED
    peak_m, steps = 0.0, 0
    while r.sim.armed and steps < 60 * 250:
        r.run(0.2)
        steps += 50
        peak_m = max(peak_m, float(r.sim.state().position_m[2]))
    assert not r.sim.armed, 'RTL never landed'
    assert peak_m == pytest.approx(3.0, abs=0.5)
    assert math.dist(r.sim.state().position_m[:2], (0.0, 0.0)) < 0.5
    assert _landed_states(r) == [mavlink.MAV_LANDED_STATE_IN_AIR,
                                 mavlink.MAV_LANDED_STATE_LANDING,
                                 mavlink.MAV_LANDED_STATE_ON_GROUND]


def test_ardupilot_alt_hold_keeps_height_and_land_disarms(rig):
    r = rig(profile='ardupilot')
    set_mode(r, modes.APM_ALT_HOLD)
    assert arm(r) == 0
    start_z = float(r.sim.state().position_m[2])
    r.run(4.0)
    assert float(r.sim.state().position_m[2]) == pytest.approx(start_z, abs=0.05)
    set_mode(r, modes.APM_LAND)
    wait_answer(r, lambda: not r.sim.armed, max_s=10.0)
    assert float(r.sim.state().position_m[2]) == pytest.approx(r.sim.config.ground_z_m)
