# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated vehicle's command and setpoint rules over real bytes, on a fake clock.

Arm/disarm takes only param1 exactly 1 or 0, a command for another component is neither
executed nor answered, COMMAND_INT is answered as COMMAND_LONG is, and a degenerate attitude
quaternion is ignored (counted and told) instead of stopping the vehicle.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.sim import VehicleSim
import test_mavlink_sim_protocol as protocol
from test_mavlink_sim_protocol import STEP_S, Rig, arm, set_mode

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
rig = protocol.rig                     # the fixture: a vehicle on a fake clock and a GCS
REFUSED = {'px4': mavlink.MAV_RESULT_DENIED, 'ardupilot': mavlink.MAV_RESULT_UNSUPPORTED}


@pytest.mark.parametrize('profile', ['px4', 'ardupilot'])
@pytest.mark.parametrize('param1', [math.inf, 1e38, 2.0, 0.5, -1.0, math.nan])
def test_arm_disarm_takes_only_exactly_one_or_zero(rig, profile, param1):
    r = rig(profile=profile)
    set_mode(r, *((3,) if profile == 'px4' else (modes.APM_STABILIZE,)))
    r.command(ARM, param1)
    r.settle()
    assert r.acks(ARM) == [REFUSED[profile]] and not r.sim.armed
    assert any('param1' in m.text for m in r.of('STATUSTEXT'))
    assert arm(r) == mavlink.MAV_RESULT_ACCEPTED and r.sim.armed
    r.command(ARM, math.nan)              # NaN never disarms
    r.settle()
    assert r.acks(ARM)[-1] == REFUSED[profile] and r.sim.armed


def _command_long(target_component: int, command: int, *params):
    params = list(params) + [0.0] * (7 - len(params))
    return mavlink.MAVLink_command_long_message(1, target_component, command, 0, *params)


@pytest.mark.parametrize('profile', ['px4', 'ardupilot'])
def test_a_command_for_another_component_is_not_executed(rig, profile):
    r = rig(profile=profile)
    set_mode(r, *((3,) if profile == 'px4' else (modes.APM_STABILIZE,)))
    r.clear()
    r.send(_command_long(99, ARM, 1.0))
    r.run(0.2)
    assert not r.sim.armed and r.acks(ARM) == []
    assert r.sim.counters['commands_not_for_us'] == 1
    r.send(_command_long(0, ARM, 1.0))            # component 0: every component
    r.settle()
    assert r.sim.armed and r.acks(ARM) == [mavlink.MAV_RESULT_ACCEPTED]


@pytest.mark.parametrize('profile', ['px4', 'ardupilot'])
def test_command_int_is_executed_and_acknowledged(rig, profile):
    r = rig(profile=profile)
    set_mode(r, *((3,) if profile == 'px4' else (modes.APM_STABILIZE,)))
    r.clear()
    r.send(mavlink.MAVLink_command_int_message(1, 1, mavlink.MAV_FRAME_GLOBAL, ARM, 0, 0,
                                               1.0, 0.0, 0.0, 0.0, 0, 0, 0.0))
    r.settle()
    assert r.sim.armed and r.acks(ARM) == [mavlink.MAV_RESULT_ACCEPTED]
    r.send(mavlink.MAVLink_command_int_message(1, 1, mavlink.MAV_FRAME_GLOBAL, 64000, 0, 0,
                                               0.0, 0.0, 0.0, 0.0, 0, 0, 0.0))
    r.settle()
    assert r.acks(64000) == [mavlink.MAV_RESULT_UNSUPPORTED]


def _attitude_target(q, time_boot_ms: int = 0, thrust: float = 0.5):
    return mavlink.MAVLink_set_attitude_target_message(time_boot_ms, 1, 1, 0, list(q),
                                                       0.0, 0.0, 0.0, thrust)


def _take_offboard(r: Rig, profile: str) -> None:
    level = (1.0, 0.0, 0.0, 0.0)
    if profile == 'px4':
        set_mode(r, 3)
        assert arm(r) == mavlink.MAV_RESULT_ACCEPTED
        for _ in range(int(r.sim.config.offboard_stream_s / 0.02) + 10):
            r.send(_attitude_target(level))
            r.run(0.02)
        assert set_mode(r, 6) == mavlink.MAV_RESULT_ACCEPTED
    else:
        assert set_mode(r, modes.APM_GUIDED) == mavlink.MAV_RESULT_ACCEPTED
        assert arm(r) == mavlink.MAV_RESULT_ACCEPTED
    assert r.sim.in_offboard()


@pytest.mark.parametrize('profile', ['px4', 'ardupilot'])
@pytest.mark.parametrize('q', [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1e-13),
                               (0.5, 0.0, 0.0, 0.0), (1.0, 0.1, 0.0, 0.0)])
def test_a_degenerate_attitude_quaternion_is_ignored_not_fatal(rig, profile, q):
    r = rig(profile=profile, scenario='hover')
    events: list = []
    r.sim._on_event = events.append
    _take_offboard(r, profile)
    accepted = r.sim.counters['setpoints']
    for _ in range(25):
        r.send(_attitude_target(q))
        r.run(0.02)
    assert r.sim.counters['setpoints_ignored'] == 25
    assert r.sim.counters['setpoints'] == accepted
    assert [e['event'] for e in events] == ['setpoint_ignored']      # told once, not 25 times
    assert 'norm' in events[0]['reason']
    assert r.sim.counters['handler_errors'] == 0 and r.sim.armed
    assert np.all(np.isfinite(r.sim.state().position_m))
    r.send(_attitude_target((1.0, 0.0, 0.0, 0.0)))                    # a good one is flown
    r.run(0.1)
    assert r.sim.counters['setpoints'] == accepted + 1


def test_a_setpoint_failing_in_the_loops_is_dropped_and_the_vehicle_flies_on(rig):
    r = rig(profile='ardupilot', scenario='hover')
    events: list = []
    r.sim._on_event = events.append
    _take_offboard(r, 'ardupilot')
    r.send(_attitude_target((1.0, 0.0, 0.0, 0.0)))
    r.run(0.1)
    real_track = VehicleSim._track_setpoint

    def failing(sim, st):
        raise ValueError('boom')
    r.sim._track_setpoint = failing.__get__(r.sim)
    r.send(_attitude_target((1.0, 0.0, 0.0, 0.0)))
    r.run(0.1)                                # one period fails: the vehicle goes on
    r.sim._track_setpoint = real_track.__get__(r.sim)
    assert r.sim.counters['control_errors'] == 1 and r.sim.setpoint is None
    assert [e['event'] for e in events] == ['setpoint_dropped'] and 'boom' in events[0]['error']
    assert r.sim.armed and np.all(np.isfinite(r.sim.state().position_m))


def test_ardupilot_streams_what_dronekit_waits_for(rig):
    r = rig(profile='ardupilot')
    r.send(mavlink.MAVLink_request_data_stream_message(1, 1, mavlink.MAV_DATA_STREAM_ALL, 4, 1))
    r.run(STEP_S * 10)
    r.clear()
    r.run(2.0)
    (gps, *_) = r.of('GPS_RAW_INT')
    assert gps.fix_type == mavlink.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible > 0
    (hud, *_) = r.of('VFR_HUD')
    assert hud.heading == 90                      # ENU yaw 0 faces east
    assert len(r.of('GPS_RAW_INT')) == len(r.of('VFR_HUD')) == 8


def test_ardupilot_guided_takeoff_climbs_to_param7_and_needs_arming(rig):
    r = rig(profile='ardupilot', scenario='hover')
    takeoff = mavlink.MAV_CMD_NAV_TAKEOFF
    assert set_mode(r, modes.APM_GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    r.command(takeoff, 0, 0, 0, 0, 0, 0, 2.0)
    r.settle()
    assert r.acks(takeoff) == [mavlink.MAV_RESULT_FAILED]          # not armed
    assert arm(r) == mavlink.MAV_RESULT_ACCEPTED
    r.send(mavlink.MAVLink_command_int_message(1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                               takeoff, 0, 0, 0.0, 0.0, 0.0, 0.0, 0, 0, 2.0))
    r.settle()
    assert r.acks(takeoff)[-1] == mavlink.MAV_RESULT_ACCEPTED
    r.run(8.0)
    assert float(r.sim.state().position_m[2]) == pytest.approx(
        r.sim.config.ground_z_m + 2.0, abs=0.05)
    assert set_mode(r, modes.APM_LAND) == mavlink.MAV_RESULT_ACCEPTED
    protocol.wait_answer(r, lambda: not r.sim.armed, max_s=15.0)
