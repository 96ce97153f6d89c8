# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated vehicle on its own: its command line as ``ros2 run`` starts it, its loops.

The command line runs as a real process; the loops are checked against the rotors of
config/vehicle.yaml (the plant's own mixing matrix), not against their own formulas.
"""
from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

import anfitsmc_ros.mavlink  # noqa: F401
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import config_dir, load_param_file
from anfitsmc_ros.core.frames import euler_to_quat, quat_to_euler
from anfitsmc_ros.core.mixer import inputs_to_motor_speeds_sq
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle
from anfitsmc_ros.mavlink.offboard import ArduPilotParams, PARAM_READ_ATTEMPTS
from anfitsmc_ros.mavlink.sim import SimConfig, VehicleSim, requests
from anfitsmc_ros.mavlink.sim.control import InnerLoops
from anfitsmc_ros.mavlink.sim.params import param_table
from anfitsmc_ros.mavlink.sim.vehicle import print_event

NODE = 'mavlink_vehicle_sim'


def sim_params(**overrides) -> dict:
    params = load_param_file(config_dir() / 'vehicle_sim.yaml', NODE)
    params.update(overrides)
    return params


def test_cli_takes_the_params_file_of_a_ros_command_line(tmp_path, ros_env):
    params_file = tmp_path / 'sim.yaml'
    params_file.write_text(yaml.safe_dump({NODE: {'ros__parameters': sim_params(
        connection='udpin:127.0.0.1:0', profile='ardupilot')}}))
    done = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.mavlink.vehicle_sim',
                           '--duration', '0.2', '--ros-args', '--params-file', str(params_file)],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    records = [json.loads(line) for line in done.stdout.splitlines()]
    assert records[0]['event'] == 'listening' and records[0]['port'] > 0
    assert records[0]['profile'] == 'ardupilot'          # the file's, not the default px4
    assert records[-1]['event'] == 'stopped'


def test_cli_refuses_ros_arguments_it_cannot_honour(ros_env):
    done = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.mavlink.vehicle_sim',
                           '--ros-args', '-r', '__node:=other'],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and 'unrecognized arguments' in done.stderr


def _squared_speeds_within_limits(inputs, vehicle) -> bool:
    w2 = inputs_to_motor_speeds_sq(inputs, vehicle)
    low = vehicle.motor_speed_min_radps ** 2
    high = vehicle.motor_speed_max_radps ** 2
    slack = 1e-9 * high         # rounding of the round trip; a rotor at its limit may be 0
    return bool(np.all(w2 >= low - slack) and np.all(w2 <= high + slack))


@pytest.mark.parametrize('rates_flu', [[50.0, 0.0, 0.0], [0.0, -50.0, 20.0], [30, 30, -30]])
def test_rate_loop_asks_only_what_the_rotors_can_do(rates_flu):
    vehicle = load_vehicle()
    loops = InnerLoops(SimConfig.from_params(sim_params()), vehicle)
    level = VehicleState(np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3))
    weight_n = vehicle.mass_kg * vehicle.gravity_mps2
    inputs = loops.rates(level, np.array(rates_flu, dtype=float), weight_n)
    assert inputs[0] == pytest.approx(weight_n)       # the thrust is never traded for torque
    assert _squared_speeds_within_limits(inputs, vehicle)
    assert np.linalg.norm(inputs[1:]) > 0.0           # ... yet it does turn


def test_position_hold_keeps_tilt_and_thrust_limits():
    vehicle = load_vehicle()
    config = SimConfig.from_params(sim_params())
    loops = InnerLoops(config, vehicle)
    # Far from its target, the position loop wants far more tilt than max_tilt_rad.
    yaw = 0.3
    state = VehicleState(np.zeros(3), np.zeros(3), euler_to_quat(0.0, 0.0, yaw), np.zeros(3))
    captured = {}
    loops.attitude = lambda st, q, thrust_n: captured.update(q=q, thrust_n=thrust_n)
    loops.position(state, np.array([50.0, -40.0, 30.0]), np.zeros(3), yaw, landing=False)
    roll, pitch, _ = quat_to_euler(captured['q'])
    assert abs(roll) <= config.max_tilt_rad + 1e-12 and abs(pitch) <= config.max_tilt_rad + 1e-12
    assert captured['thrust_n'] <= loops.thrust_max_n


def test_guid_options_are_waited_for_then_judged():
    events = []
    params = ArduPilotParams(lambda level, text: events.append((level, text)))
    assert params.waiting() and params.due(0.0) == ['GUID_OPTIONS', 'ATC_ANGLE_BOOST']
    assert params.due(0.5) == []                          # once a second
    params.handle('GUID_OPTIONS', 0.0)
    assert not params.waiting() and 'bit 3 (8) is clear' in params.guid_options_problem()
    ok = ArduPilotParams(lambda *_: None)
    ok.handle('GUID_OPTIONS', 8.0)
    assert ok.guid_options_problem() is None
    silent = ArduPilotParams(lambda *_: None)
    for attempt in range(PARAM_READ_ATTEMPTS):
        assert silent.waiting() and silent.due(float(attempt))
    assert not silent.waiting() and 'could not be read' in silent.guid_options_problem()


def _fuzzed_messages(rng: np.random.Generator, count: int, param_names: list[str]) -> list:
    """Legal messages with hostile values: NaN, infinities, huge numbers, any target.

    Every message the vehicle handles is among them: each command it answers, SET_ATTITUDE_TARGET,
    the parameter protocol (``param_names``: the vehicle's own, so PARAM_SET reaches its
    checks) and REQUEST_DATA_STREAM.
    """
    specials = [math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 0.0, 1.0, -1.0, 21196.0,
                2.0 ** 31, 6.0, 4.0]
    known = [mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_DO_SET_MODE,
             mavlink.MAV_CMD_NAV_LAND, *requests.COMMANDS]

    def value() -> float:
        return float(rng.choice(specials)) if rng.random() < 0.7 else float(rng.normal(0, 1e6))

    def target() -> tuple[int, int]:
        return int(rng.choice([0, 1, 2, 255])), int(rng.choice([0, 1, 191, 255]))
    param_types = [mavlink.MAV_PARAM_TYPE_INT8, mavlink.MAV_PARAM_TYPE_INT16,
                   mavlink.MAV_PARAM_TYPE_INT32, mavlink.MAV_PARAM_TYPE_REAL32, 0, 255]
    messages = []
    for i in range(count):
        kind = i % 8
        if kind < 3:
            command = (known[int(rng.integers(0, len(known)))] if kind < 2
                       else int(rng.integers(0, 65536)))
            messages.append(mavlink.MAVLink_command_long_message(
                *target(), command, int(rng.integers(0, 256)), *[value() for _ in range(7)]))
        elif kind == 3:
            messages.append(mavlink.MAVLink_set_attitude_target_message(
                0, *target(), int(rng.integers(0, 256)), [value() for _ in range(4)],
                value(), value(), value(), value()))
        elif kind == 4:
            messages.append(mavlink.MAVLink_param_request_read_message(
                *target(), bytes(rng.integers(1, 256, 16, dtype=np.uint8)), -1))
        elif kind == 5:
            messages.append(mavlink.MAVLink_param_request_read_message(
                *target(), b'', int(rng.integers(-32768, 32768))))
        elif kind == 6:
            messages.append(mavlink.MAVLink_param_set_message(
                *target(), str(rng.choice(param_names)).encode(), value(),
                int(rng.choice(param_types))))
        else:
            messages.append(mavlink.MAVLink_request_data_stream_message(
                *target(), int(rng.integers(0, 256)), int(rng.integers(0, 65536)),
                int(rng.integers(0, 256))))
    return messages


@pytest.mark.parametrize('profile', ['px4', 'ardupilot'])
def test_no_legal_message_crashes_the_vehicle(profile):
    sim = VehicleSim(SimConfig.from_params(sim_params(connection='udpin:127.0.0.1:0',
                                                      profile=profile,
                                                      heartbeat_period_s=0.2)))
    port = sim.open()
    sim.start()
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.settimeout(0.05)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    seen: list = []

    def receive() -> None:
        try:
            seen.extend(parser.parse_buffer(peer.recvfrom(65536)[0]) or [])
        except socket.timeout:
            pass
    try:
        names = [p.name for p in param_table(sim.config, profile)]
        fuzz = _fuzzed_messages(np.random.default_rng(11), 2400, names)
        # MAVSDK's arm: param2 NaN means "unused".
        fuzz.append(mavlink.MAVLink_command_long_message(
            1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, math.nan, *[0.0] * 5))
        ours = 0
        # 20 frames a datagram, 400 frames a batch, and the next batch only once the vehicle
        # has taken this one's commands: flow control, so no socket buffer overflows.
        for start in range(0, len(fuzz), 400):
            batch = fuzz[start:start + 400]
            ours += sum(1 for m in batch
                        if m.get_type() == 'COMMAND_LONG' and m.target_system in (0, 1)
                        and m.target_component in (0, 1))
            frames = [m.pack(mav) for m in batch]
            for i in range(0, len(frames), 20):
                peer.sendto(b''.join(frames[i:i + 20]), ('127.0.0.1', port))
            # Bounds, not verdicts: generous, as a loaded machine can be slow.
            deadline = time.monotonic() + 60.0
            while sim.counters['commands'] < ours and time.monotonic() < deadline:
                receive()
            assert sim._thread.is_alive() and sim.counters['commands'] == ours
        assert sim.counters['handler_errors'] == 0
        seen.clear()
        # Afterwards it still answers: a command from another component of ours (so its ACK,
        # addressed to the sender, cannot be confused with the answers to the fuzz). The fuzz
        # left streams at their highest rates, so the peer's socket may drop datagrams: the
        # probe is resent with a rising confirmation, as the command protocol has a GCS do.
        probe = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
        probe_mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=190)

        def probe_acks() -> list:
            return [m for m in seen if m.get_type() == 'COMMAND_ACK' and m.command == probe
                    and (m.target_system, m.target_component) == (1, 190)]
        deadline = time.monotonic() + 60.0
        confirmation = 0
        resend_s = 0.0
        while time.monotonic() < deadline and not (
                any(m.get_type() == 'HEARTBEAT' for m in seen) and probe_acks()):
            if not probe_acks() and time.monotonic() >= resend_s:
                peer.sendto(mavlink.MAVLink_command_long_message(
                    1, 1, probe, min(confirmation, 255), mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                    1e5, *[0.0] * 5).pack(probe_mav), ('127.0.0.1', port))
                confirmation += 1
                resend_s = time.monotonic() + 0.5
            receive()
        assert probe_acks(), f'no answer to {confirmation} probes'
        assert {m.result for m in probe_acks()} == {mavlink.MAV_RESULT_ACCEPTED}
        assert any(m.get_type() == 'HEARTBEAT' for m in seen)
    finally:
        peer.close()
        sim.stop()


def test_an_exception_in_a_handler_is_counted_and_reported():
    events: list = []
    sim = VehicleSim(SimConfig.from_params(sim_params(connection='udpin:127.0.0.1:0')),
                     on_event=events.append)
    port = sim.open()

    def broken(msg):
        raise RuntimeError('handler bug')
    sim._command = broken                 # stands in for any handler that has a bug
    sim.start()
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
    try:
        for _ in range(3):
            peer.sendto(mavlink.MAVLink_command_long_message(
                1, 1, mavlink.MAV_CMD_NAV_LAND, 0, *[0.0] * 7).pack(mav), ('127.0.0.1', port))
        deadline = time.monotonic() + 3.0
        while sim.counters['handler_errors'] < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sim.counters['handler_errors'] == 3 and sim._thread.is_alive()
        assert events[0] == {'event': 'handler_error', 'message': 'COMMAND_LONG',
                             'error': 'RuntimeError: handler bug'}
    finally:
        peer.close()
        sim.stop()


def test_handler_errors_print_as_json_lines(capsys):
    print_event({'event': 'handler_error', 'message': 'COMMAND_LONG', 'error': 'E: x'})
    assert json.loads(capsys.readouterr().out) == {'event': 'handler_error',
                                                   'message': 'COMMAND_LONG', 'error': 'E: x'}


def _start_vehicle(ros_env) -> tuple[subprocess.Popen, dict]:
    proc = subprocess.Popen([sys.executable, '-m', 'anfitsmc_ros.mavlink.vehicle_sim',
                             '--connection', 'udpin:127.0.0.1:0'], env=ros_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, json.loads(proc.stdout.readline())


def test_cli_warms_its_kernels_before_the_loop_and_says_so_first(ros_env):
    proc, listening = _start_vehicle(ros_env)
    try:
        assert listening['event'] == 'listening'
        assert listening['kernels_ready_s'] >= 0.0      # measured before the socket opened
        first = proc.stderr.readline()
        assert first.startswith(f'{NODE}: loading the compiled plant') and ' s ' in first
        assert proc.stderr.readline().startswith(f'{NODE}: kernels ready in ')
    finally:
        proc.kill()
        proc.communicate(timeout=60)


def test_cli_writes_its_stopped_event_on_sigterm(ros_env):
    proc, listening = _start_vehicle(ros_env)
    assert listening['event'] == 'listening'
    proc.terminate()
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    stopped = json.loads(out.splitlines()[-1])
    assert stopped['event'] == 'stopped' and 'commands' in stopped


def test_warm_up_flies_the_plant_before_any_heartbeat(monkeypatch):
    from anfitsmc_ros.mavlink.sim import vehicle as vehicle_module
    stepped = []
    real_step = vehicle_module.Plant.step
    monkeypatch.setattr(vehicle_module.Plant, 'step',
                        lambda plant, *a, **k: (stepped.append(1), real_step(plant, *a, **k))[1])
    vehicle_module.warm_up(SimConfig.from_params(sim_params(connection='udpin:127.0.0.1:0')))
    assert len(stepped) == 3       # the compiled plant has run: the first arm cannot compile it
