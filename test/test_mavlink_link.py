# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The bridge's link state machine against the simulated PX4/ArduPilot, over UDP on loopback.

Real MAVLink 2 bytes through real sockets: the simulated vehicle runs in a thread with its own
pymavlink endpoint (bound to port 0, so parallel runs never collide), the link under test
connects to it with ``udpout:``.
"""
from __future__ import annotations

import os
import socket
import time

import numpy as np
import pytest

import anfitsmc_ros.mavlink  # noqa: F401
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError, config_dir, load_param_file
from anfitsmc_ros.core.frames import euler_to_quat, quat_to_euler
from anfitsmc_ros.mavlink.config import LinkConfig
from anfitsmc_ros.mavlink.link import MavlinkLink
from anfitsmc_ros.mavlink.sim import SimConfig, VehicleSim
from anfitsmc_ros.mavlink.wire import read_signing_key

HOVER_Q = np.array([1.0, 0.0, 0.0, 0.0])
WEIGHT_N = 2.0 * 9.81
#: How long a test waits for an event it asserts comes. A deadline, not a latency: it returns
#: as soon as the event is there, and a loaded machine can delay a thread by seconds (latency
#: figures belong to the benchmarks and the realtime-marked flights).
DEADLINE_S = 10.0


def wait_for(condition, timeout_s: float, step=None) -> bool:
    """Poll ``condition`` (calling ``step`` between polls) until true or the time is up."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if condition():
            return True
        if step is not None:
            step()
        time.sleep(0.004)
    return bool(condition())


def make_sim(**overrides) -> VehicleSim:
    params = load_param_file(config_dir() / 'vehicle_sim.yaml', 'mavlink_vehicle_sim')
    params.update({'connection': 'udpin:127.0.0.1:0', 'heartbeat_period_s': 0.2})
    params.update(overrides)
    sim = VehicleSim(SimConfig.from_params(params))
    sim.port = sim.open()
    sim.start()
    return sim


def make_link(port: int, **overrides) -> tuple[MavlinkLink, list]:
    params = load_param_file(config_dir() / 'mavlink_bridge.yaml', 'mavlink_bridge')
    # setpoint_timeout_s 0.5: the test thread is the 'controller' here, and on a loaded machine
    # it can pause longer than the default 0.3 s
    # handback off: these tests assert other rules while holding control in real time, and the
    # real-time watch would hand back whenever the machine pauses the test thread (its own
    # tests are in test_mavlink_handback.py)
    params.update({'connection': f'udpout:127.0.0.1:{port}', 'heartbeat_period_s': 0.2,
                   'command_timeout_s': 0.2, 'setpoint_timeout_s': 0.5,
                   'handback': {'enabled': False}})
    params.update(overrides)
    events: list = []
    link = MavlinkLink(LinkConfig.from_params(params, 2.0, 9.81),
                       on_event=lambda level, text: events.append((level, text)))
    link.open()
    return link, events


def stream(link: MavlinkLink, thrust_n=WEIGHT_N, q=HOVER_Q):
    return lambda: link.submit(thrust_n, np.zeros(3), q)


def connect(closing, sim_overrides=None, link_overrides=None):
    sim = make_sim(**(sim_overrides or {}))
    closing(sim)
    link, events = make_link(sim.port, **(link_overrides or {}))
    closing(link)
    assert wait_for(lambda: link.flavour is not None, DEADLINE_S), 'no autopilot heartbeat'
    return sim, link, events


def test_heartbeat_identity_and_detection(closing):
    sim, link, _ = connect(closing)
    assert link.flavour == 'px4' and link.target_system == 1
    seen = []
    original = sim._handle
    sim._handle = lambda msg: (seen.append(msg), original(msg))[1]
    assert wait_for(lambda: any(m.get_type() == 'HEARTBEAT' for m in seen), DEADLINE_S)
    hb = next(m for m in seen if m.get_type() == 'HEARTBEAT')
    assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                                       mavlink.MAV_AUTOPILOT_INVALID)
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 191)
    # telemetry rates were requested with SET_MESSAGE_INTERVAL at 250 Hz
    assert wait_for(
        lambda: abs(sim.intervals_s[mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED] - 0.004) < 1e-9,
        2.0)


def test_px4_refuses_offboard_before_the_stream_and_bridge_recovers(closing):
    # The bridge asks after 0.1 s of stream, the vehicle wants 0.8 s: refused, then retried.
    sim, link, events = connect(closing, {'offboard_stream_s': 0.8},
                                {'stream_before_mode_s': 0.1, 'mode_attempts': 10})
    link.start_offboard()
    assert wait_for(lambda: link.offboard.active, DEADLINE_S, stream(link)), link.offboard.text
    assert link.counters['commands_refused'] >= 1
    assert any('MAV_RESULT_TEMPORARILY_REJECTED' in text for _, text in events)
    assert sim.mode_name() == 'OFFBOARD'
    # never armed: nobody asked
    assert sim.counters['arm_requests'] == 0 and not sim.armed
    assert wait_for(lambda: link.vehicle_mode == 'OFFBOARD' and not link.armed, DEADLINE_S,
                    stream(link))


def test_mode_is_not_requested_before_the_stream_has_run(closing):
    sim, link, _ = connect(closing, {}, {'stream_before_mode_s': 1.2})
    link.start_offboard()
    start = time.monotonic()
    assert wait_for(lambda: sim.counters['mode_requests'] > 0, DEADLINE_S, stream(link))
    assert link.stream_duration_s() > 1.2
    assert time.monotonic() - start > 1.2
    assert wait_for(lambda: link.offboard.active, DEADLINE_S, stream(link))


def test_arming_only_on_request(closing):
    sim, link, _ = connect(closing)
    wait_for(lambda: False, 0.5, stream(link))
    assert not sim.armed and sim.counters['arm_requests'] == 0
    request = link.arm(True)
    assert request.wait(DEADLINE_S), request.text
    assert sim.armed
    assert wait_for(lambda: link.armed, DEADLINE_S)


def test_stale_setpoints_request_land_and_stop_streaming(closing):
    sim, link, events = connect(closing, {'offboard_loss_timeout_s': 30.0},
                                {'stream_before_mode_s': 1.1})
    assert link.arm(True).wait(DEADLINE_S)
    link.start_offboard()
    assert wait_for(lambda: link.offboard.active, DEADLINE_S, stream(link))
    assert wait_for(lambda: link.failsafe, DEADLINE_S)     # no more setpoints (> 0.5 s)
    # The bridge asked for the landing, not PX4's timer.
    assert wait_for(lambda: sim.mode_name() == 'AUTO.LAND', DEADLINE_S)
    assert sim.counters['failsafes'] == 0
    assert link.state_name() == 'failsafe'
    received = sim.counters['setpoints']
    assert not link.submit(WEIGHT_N, np.zeros(3), HOVER_Q)          # streaming stopped
    time.sleep(0.1)
    assert sim.counters['setpoints'] == received
    assert any('stale' in text for level, text in events if level == 'error')


def test_px4_offboard_loss_failsafe_lands(closing):
    sim, link, _ = connect(closing, {'offboard_loss_timeout_s': 0.3},
                           {'setpoint_timeout_s': 20.0})
    link.start_offboard()
    assert wait_for(lambda: link.offboard.active, DEADLINE_S, stream(link))
    assert wait_for(lambda: sim.mode_name() == 'AUTO.LAND', DEADLINE_S)
    assert sim.counters['failsafes'] == 1
    assert wait_for(lambda: not link.offboard.active and link.vehicle_mode == 'AUTO.LAND',
                    DEADLINE_S)


def test_autopilot_heartbeat_loss_is_detected(closing):
    sim, link, events = connect(closing, {}, {'heartbeat_timeout_s': 1.0})
    assert link.submit(WEIGHT_N, np.zeros(3), HOVER_Q)
    sim.stop()
    assert wait_for(lambda: link.link_lost, DEADLINE_S)
    assert link.counters['heartbeat_losses'] == 1 and link.state_name() == 'link_lost'
    assert not link.submit(WEIGHT_N, np.zeros(3), HOVER_Q)
    assert any('heartbeat lost' in text for _, text in events)


def _corrupted(frame: bytes) -> bytes:
    broken = bytearray(frame)
    broken[-1] ^= 0xFF                   # CRC no longer matches
    return bytes(broken)


def test_garbage_and_bad_crc_are_counted_and_skipped(closing):
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(('127.0.0.1', 0))
    peer.settimeout(2.0)
    link, _ = make_link(peer.getsockname()[1])
    closing(link)
    _, address = peer.recvfrom(4096)            # the link's first heartbeat tells us where it is
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    heartbeat = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 3, 3).pack(mav)
    rng = np.random.default_rng(4)
    garbage = bytes(b for b in rng.integers(0, 256, 3000, dtype=np.uint8) if b not in (0xFD, 0xFE))
    for _ in range(5):
        peer.sendto(garbage[:600], address)
        peer.sendto(_corrupted(heartbeat), address)
    peer.sendto(heartbeat, address)
    assert wait_for(lambda: link.flavour == 'px4', DEADLINE_S)
    assert link.counters['bad_crc'] == 5
    assert link.counters['garbage_bytes'] == 5 * 600
    # fully random bytes (markers included) never crash the link either
    for _ in range(20):
        peer.sendto(rng.integers(0, 256, 280, dtype=np.uint8).tobytes(), address)
    peer.sendto(heartbeat, address)
    time.sleep(0.3)
    assert link._thread.is_alive() and link.flavour == 'px4'
    peer.close()


def test_vehicle_sim_survives_garbage(closing):
    sim = make_sim()
    closing(sim)
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rng = np.random.default_rng(7)
    for _ in range(30):
        peer.sendto(rng.integers(0, 256, 300, dtype=np.uint8).tobytes(), ('127.0.0.1', sim.port))
    link, _ = make_link(sim.port)
    closing(link)
    assert wait_for(lambda: link.flavour == 'px4', DEADLINE_S)
    assert sim.counters['garbage_bytes'] + sim.counters['bad_crc'] + sim.counters['bad_frames'] > 0
    peer.close()


@pytest.fixture
def key_file(tmp_path):
    path = tmp_path / 'signing.key'
    path.write_bytes(os.urandom(32))
    path.chmod(0o600)
    return str(path)


def test_signing_rejects_unsigned_commands_accepts_signed(closing, key_file):
    sim = make_sim(signing_key_file=key_file)
    closing(sim)
    # An unsigned companion's command is dropped: no ACK, not armed. Its frames never make it
    # the signing vehicle's peer, so it hears nothing back either.
    unsigned = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    unsigned.settimeout(0.5)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
    for _ in range(4):
        unsigned.sendto(mavlink.MAVLink_command_long_message(
            1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, *[0.0] * 6).pack(mav),
            ('127.0.0.1', sim.port))
    assert wait_for(lambda: sim.counters['rejected_unsigned'] >= 4, DEADLINE_S)
    with pytest.raises(socket.timeout):
        unsigned.recvfrom(4096)
    assert not sim.armed and sim.counters['arm_requests'] == 0
    unsigned.close()
    signed, _ = make_link(sim.port, signing={'key_file': key_file, 'link_id': 2})
    closing(signed)
    assert wait_for(lambda: signed.flavour == 'px4', DEADLINE_S)
    assert signed.arm(True).wait(DEADLINE_S)
    assert sim.armed and sim.counters['arm_requests'] == 1


def test_signed_link_ignores_an_unsigned_vehicle(closing, key_file):
    sim = make_sim()
    closing(sim)
    link, _ = make_link(sim.port, signing={'key_file': key_file, 'link_id': 3})
    closing(link)
    # pymavlink lets the unsigned HEARTBEATs through; the link does not take them as the
    # vehicle's, and the unsigned telemetry is rejected. Both are waited for: the telemetry
    # (hundreds of messages a second) is rejected long before the first HEARTBEAT comes.
    assert wait_for(lambda: link.counters['rejected_unsigned'] > 20
                    and link.counters['unsigned_ignored'] > 0, 3.0)
    assert link.flavour is None and link.state_name() == 'waiting_heartbeat'
    assert link.telemetry.state is None                     # unsigned telemetry never used


def test_signing_key_file_rules(tmp_path):
    hex_key = tmp_path / 'hex.key'
    hex_key.write_text('ab' * 32 + '\n')
    hex_key.chmod(0o600)
    assert read_signing_key(hex_key) == bytes([0xAB]) * 32
    short = tmp_path / 'short.key'
    short.write_bytes(b'secret-secret')
    short.chmod(0o600)
    with pytest.raises(ConfigError, match='32 raw bytes') as err:
        read_signing_key(short)
    assert 'secret' not in str(err.value)


def test_ardupilot_thrust_semantics_follow_guid_options(closing):
    climbs = {}
    for options in (0, 8):
        # options 0 is flown only because the check is switched off for the experiment
        sim, link, _ = connect(closing, {'profile': 'ardupilot', 'guid_options': options},
                               {'ardupilot_mode': 'guided_nogps', 'stream_before_mode_s': 1.05,
                                'check_guid_options': options != 0})
        assert link.flavour == 'ardupilot'
        assert link.arm(True).wait(DEADLINE_S)
        link.start_offboard()
        # thrust field 0.75: a climb rate of 1.25 m/s (bit 3 clear) or 1.5 x hover thrust (set)
        push = stream(link, thrust_n=1.5 * WEIGHT_N)
        assert wait_for(lambda: link.offboard.active, DEADLINE_S, push)
        assert sim.mode_name() == 'GUIDED_NOGPS'
        wait_for(lambda: False, 1.5, push)
        climbs[options] = sim.state().velocity_mps[2]
    assert climbs[0] == pytest.approx(1.25, abs=0.2)
    assert climbs[8] > 3.0


def test_ardupilot_guid_timeout_levels_and_holds_altitude(closing):
    sim, link, _ = connect(closing, {'profile': 'ardupilot', 'guid_timeout_s': 0.3},
                           {'stream_before_mode_s': 1.05, 'setpoint_timeout_s': 20.0})
    assert link.arm(True).wait(DEADLINE_S)
    link.start_offboard()
    tilt = euler_to_quat(0.3, 0.0, 0.0)
    assert wait_for(lambda: link.offboard.active, DEADLINE_S, stream(link, q=tilt))
    # ArduPilot's shaped attitude target (ATC_INPUT_TC 0.15 s) settles within about a second.
    wait_for(lambda: False, 1.0, stream(link, q=tilt))
    assert quat_to_euler(sim.state().quaternion_wxyz)[0] == pytest.approx(0.3, abs=0.05)
    time.sleep(1.5)                                           # > GUID_TIMEOUT without setpoints
    state = sim.state()
    roll, pitch, _ = quat_to_euler(state.quaternion_wxyz)
    assert abs(roll) < 0.05 and abs(pitch) < 0.05
    assert abs(state.velocity_mps[2]) < 0.2


def test_actuator_setpoints_are_applied_as_frd_torques(closing):
    scale = [0.5, 0.5, 0.1]          # bridge and vehicle must agree on the torque of +-1
    setpoint = load_param_file(config_dir() / 'mavlink_bridge.yaml', 'mavlink_bridge')['setpoint']
    sim, link, _ = connect(closing, {'offboard_loss_timeout_s': 30.0, 'max_torque_nm': scale},
                           {'setpoint': {**setpoint, 'mode': 'actuator', 'max_torque_nm': scale},
                            'stream_before_mode_s': 1.05})
    torque_flu = np.array([0.01, -0.02, 0.004])
    level = lambda: link.submit(WEIGHT_N, np.zeros(3), HOVER_Q)  # noqa: E731
    assert link.arm(True).wait(DEADLINE_S)
    link.start_offboard()
    assert wait_for(lambda: link.offboard.active, DEADLINE_S, level)
    # 0.4 s of the vehicle's time, however long a loaded machine takes to fly it: the
    # sample count and the rates built up depend on the simulated time, not the wall clock.
    samples = []
    deadline = time.monotonic() + DEADLINE_S * 3
    while not samples or samples[-1][0] < samples[0][0] + 0.4:
        assert time.monotonic() < deadline, samples[-1:]
        link.submit(WEIGHT_N, torque_flu, HOVER_Q)
        with sim.lock:
            samples.append((sim.plant.t_s, np.array(sim.state().body_rates_radps)))
        time.sleep(0.004)
    # Independent prediction: each axis I w' = tau - k w (no coupling while only small rates
    # build up), solved exactly from the first sample after the torque took effect (50 ms of
    # the vehicle's time after the first setpoint: a stream of them has reached it by then).
    vehicle = sim.vehicle
    inertia = np.array(vehicle.inertia_kgm2)
    damping = np.array(vehicle.drag_angular_nm_s_per_rad)
    t0, w0 = next(sample for sample in samples if sample[0] >= samples[0][0] + 0.05)
    t1, w1 = samples[-1]
    decay = np.exp(-damping * (t1 - t0) / inertia)
    predicted = w0 * decay + torque_flu / damping * (1.0 - decay)
    np.testing.assert_allclose(w1, predicted, rtol=0.15, atol=0.02)
    assert w1[0] > 0.2 and w1[1] < -0.2 and w1[2] > 0.05     # the FLU way the controller asked


def test_odometry_telemetry_matches_the_vehicle(closing):
    sim, link, _ = connect(closing, {}, {'telemetry_source': 'odometry'})
    assert link.arm(True).wait(DEADLINE_S)
    assert link.land().wait(DEADLINE_S)                 # descending: a velocity to check
    assert wait_for(lambda: link.telemetry.state is not None
                    and link.telemetry.state.velocity_mps[2] < -0.3, 3.0)
    with sim.lock:
        truth = sim.state()
    seen = link.telemetry.state
    np.testing.assert_allclose(seen.position_m, truth.position_m, atol=0.05)
    np.testing.assert_allclose(seen.velocity_mps, truth.velocity_mps, atol=0.1)
    np.testing.assert_allclose(np.abs(seen.quaternion_wxyz @ truth.quaternion_wxyz), 1.0,
                               atol=1e-3)


def test_link_config_errors_name_the_key():
    params = load_param_file(config_dir() / 'mavlink_bridge.yaml', 'mavlink_bridge')
    assert LinkConfig.from_params(params, 2.0, 9.81).component_id == 191
    for key, value, match in (('connection', '', 'connection'),
                              ('failsafe_action', 'crash', 'failsafe_action'),
                              ('heartbeat_timeout_s', 1.5, 'heartbeat_timeout_s'),
                              ('system_id', 300, 'system_id')):
        with pytest.raises(ConfigError, match=match):
            LinkConfig.from_params({**params, key: value}, 2.0, 9.81)


def test_rates_mode_turns_the_vehicle_toward_the_desired_attitude(closing):
    setpoint = load_param_file(config_dir() / 'mavlink_bridge.yaml', 'mavlink_bridge')['setpoint']
    sim, link, _ = connect(closing, {'offboard_loss_timeout_s': 30.0},
                           {'setpoint': {**setpoint, 'mode': 'rates'},
                            'stream_before_mode_s': 1.05})
    assert wait_for(lambda: link.telemetry.state is not None, DEADLINE_S)
    assert link.arm(True).wait(DEADLINE_S)
    link.start_offboard()
    assert wait_for(lambda: link.offboard.active, DEADLINE_S, stream(link))
    target = euler_to_quat(0.0, 0.0, 0.4)        # 0.4 rad to the left of the start yaw (0)
    assert wait_for(lambda: abs(quat_to_euler(sim.state().quaternion_wxyz)[2] - 0.4) < 0.02,
                    5.0, stream(link, q=target))
    roll, pitch, _ = quat_to_euler(sim.state().quaternion_wxyz)
    assert abs(roll) < 0.05 and abs(pitch) < 0.05


def test_tcp_connection_string(closing):
    probe = socket.socket()
    probe.bind(('127.0.0.1', 0))
    port = probe.getsockname()[1]
    probe.close()
    sim = make_sim(connection=f'tcpin:127.0.0.1:{port}')
    closing(sim)
    link, _ = make_link(0, connection=f'tcp:127.0.0.1:{port}')
    closing(link)
    assert wait_for(lambda: link.flavour == 'px4' and link.telemetry.state is not None, DEADLINE_S)
    assert link.arm(True).wait(DEADLINE_S) and sim.armed


def test_serial_link_at_921600_on_a_pseudo_terminal(closing):
    import tty
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    link, _ = make_link(0, connection=os.ttyname(slave))
    closing(link)
    assert link.conn.transport.baud == 921600
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    os.write(master, mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 3, 3).pack(mav))
    assert wait_for(lambda: link.flavour == 'px4', DEADLINE_S)
    assert link.submit(WEIGHT_N, np.zeros(3), HOVER_Q)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    os.set_blocking(master, False)
    seen = []

    def read():
        try:
            seen.extend(parser.parse_buffer(os.read(master, 65536)) or [])
        except BlockingIOError:
            pass
    assert wait_for(lambda: any(m.get_type() == 'SET_ATTITUDE_TARGET' for m in seen)
                    and any(m.get_type() == 'HEARTBEAT' and m.get_srcComponent() == 191
                            for m in seen), 2.0, read)
    target = next(m for m in seen if m.get_type() == 'SET_ATTITUDE_TARGET')
    assert target.thrust == pytest.approx(0.5) and target.type_mask == 7
    link.close()
    os.close(master)
    os.close(slave)


def test_ardupilot_guided_refused_while_thrust_would_be_a_climb_rate(closing):
    sim, link, events = connect(closing, {'profile': 'ardupilot', 'guid_options': 0,
                                          'angle_boost': True}, {'stream_before_mode_s': 1.05})
    link.start_offboard()
    assert wait_for(link.offboard.done.is_set, DEADLINE_S, stream(link))
    assert not link.offboard.active and 'GUID_OPTIONS = 0' in link.offboard.text
    assert sim.counters['mode_requests'] == 0 and sim.mode_name() == 'LOITER'
    assert link.ardupilot.values == {'GUID_OPTIONS': 0.0, 'ATC_ANGLE_BOOST': 1.0}
    assert any(level == 'warn' and 'ATC_ANGLE_BOOST' in text for level, text in events)


def test_commands_retry_with_confirmation_and_name_the_refusal(closing):
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(('127.0.0.1', 0))
    peer.settimeout(0.05)
    link, _ = make_link(peer.getsockname()[1], command_retries=3, command_timeout_s=0.1)
    closing(link)
    peer.settimeout(2.0)
    _, address = peer.recvfrom(4096)
    peer.settimeout(0.05)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    parser = mavlink.MAVLink(None)
    peer.sendto(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 3, 3).pack(mav), address)
    assert wait_for(lambda: link.flavour == 'px4', DEADLINE_S)
    arms: list = []

    def receive(answer=None):
        try:
            data, _ = peer.recvfrom(4096)
        except socket.timeout:
            return
        for msg in parser.parse_buffer(data) or []:
            if (msg.get_type() == 'COMMAND_LONG'
                    and msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM):
                arms.append(msg.confirmation)
                if answer is not None:
                    peer.sendto(mavlink.MAVLink_command_ack_message(msg.command, answer).pack(mav),
                                address)
    silent = link.arm(True)                     # never answered: 1 + 3 retries, then given up
    assert wait_for(silent.done.is_set, 3.0, receive)
    assert arms == [0, 1, 2, 3]
    assert not silent.accepted and 'no COMMAND_ACK after 4 attempts' in silent.text
    assert silent.result is None and link.counters['commands_timed_out'] >= 1
    arms.clear()
    refused = link.arm(True)
    assert wait_for(refused.done.is_set, 3.0, lambda: receive(mavlink.MAV_RESULT_DENIED))
    assert arms == [0] and refused.text == 'arm refused: MAV_RESULT_DENIED'
    assert link.counters['commands_refused'] == 1
    peer.close()


def test_vehicle_sim_config_errors_name_the_key():
    params = load_param_file(config_dir() / 'vehicle_sim.yaml', 'mavlink_vehicle_sim')
    assert SimConfig.from_params(params).profile == 'px4'
    for key, value in (('profile', 'inav'), ('rate_hz', -1.0), ('max_torque_nm', [1.0, 2.0]),
                       ('telemetry_rates_hz', {'SCALED_PRESSURE': 5.0})):
        with pytest.raises(ConfigError, match=key):
            SimConfig.from_params({**params, key: value})


def test_stream_stall_before_control_commands_nothing(closing):
    # offboard_on_start's situation: the mode is wanted, the stream has not yet run long
    # enough to ask for it, and the controller pauses. The vehicle is still the pilot's.
    sim, link, events = connect(closing, {}, {'stream_before_mode_s': 1.2})
    link.start_offboard()
    wait_for(lambda: False, 0.3, stream(link))
    time.sleep(0.8)                                          # > setpoint_timeout_s 0.5
    assert wait_for(lambda: link.stream_start_s is None, DEADLINE_S)   # the stall is seen
    assert not wait_for(lambda: sim.mode_name() != 'POSCTL', 0.5)     # no LAND, no HOLD
    assert not link.failsafe and link.counters['failsafes'] == 0
    assert link.counters['stream_stalls'] == 1
    assert sim.counters['mode_requests'] == 0
    assert any(level == 'warn' and 'nothing commanded' in text for level, text in events)
    # The stream resumes: the mode is asked for once it has run its full interval again.
    resumed_s = time.monotonic()
    assert wait_for(lambda: link.offboard.active, DEADLINE_S, stream(link))
    assert time.monotonic() - resumed_s > 1.2 and sim.mode_name() == 'OFFBOARD'


def test_only_acks_addressed_to_the_bridge_answer_its_commands(closing):
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(('127.0.0.1', 0))
    peer.settimeout(2.0)
    link, _ = make_link(peer.getsockname()[1], command_timeout_s=2.0)
    closing(link)
    _, address = peer.recvfrom(4096)
    autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    camera = mavlink.MAVLink(None, srcSystem=1, srcComponent=100)
    peer.sendto(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 3, 3).pack(autopilot),
        address)
    assert wait_for(lambda: link.flavour == 'px4', DEADLINE_S)
    arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM

    def ack(mav, target_system, target_component):
        return mavlink.MAVLink_command_ack_message(
            arm, mavlink.MAV_RESULT_ACCEPTED, 0, 0, target_system, target_component).pack(mav)
    request = link.arm(True)
    peer.sendto(ack(autopilot, 255, 190), address)     # the ground station's arm, not ours
    peer.sendto(ack(camera, 1, 191), address)          # not the component we commanded
    # a HEARTBEAT after them: once its mode shows, both ACKs were handled
    peer.sendto(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 1, 3 << 16, 3, 3).pack(autopilot),
        address)
    assert wait_for(lambda: link.vehicle_mode == 'POSCTL', DEADLINE_S)
    assert not request.done.is_set()
    assert link.counters['acks_ignored'] == 2
    peer.sendto(ack(autopilot, 1, 191), address)       # PX4: addressed to the sender
    assert request.wait(DEADLINE_S) and request.accepted
    broadcast = link.arm(False)
    peer.sendto(ack(autopilot, 0, 0), address)         # MAVLink 1 / older ArduPilot: 0/0
    assert broadcast.wait(DEADLINE_S)
    peer.close()
