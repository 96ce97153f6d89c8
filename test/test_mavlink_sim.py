"""The simulated vehicle on its own: its command line as ``ros2 run`` starts it, its loops.

The command line runs as a real process; the loops are checked against the rotors of
config/vehicle.yaml (what the core's allocation allows), not against their own formulas.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from anfitsmc_ros.core.config import config_dir, load_param_file
from anfitsmc_ros.core.frames import euler_to_quat, quat_to_euler
from anfitsmc_ros.core.mixer import inputs_to_motor_speeds_sq
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle
from anfitsmc_ros.mavlink.offboard import ArduPilotParams, PARAM_READ_ATTEMPTS
from anfitsmc_ros.mavlink.sim import SimConfig
from anfitsmc_ros.mavlink.sim.control import InnerLoops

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
    return bool(np.all(w2 >= low * (1 - 1e-9)) and np.all(w2 <= high * (1 + 1e-9)))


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
