# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The batch closed loop (lockstep, knots, divergence) and the ``sim`` command line."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.frames import (euler_rates_from_body_rates, euler_to_quat,
                                      odometry_velocity, quat_to_euler)
from anfitsmc_ros.core.internals import pack
from anfitsmc_ros.core.plant import make_plant
from anfitsmc_ros.core.reference import PiecewiseTrajectory, trajectory_knots
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.core.timebase import ns_to_s
from anfitsmc_ros.core.types import Command
from anfitsmc_ros.core.vehicle import load_vehicle

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / 'config' / 'scenarios'
METRIC_KEYS = {'start_s', 'end_s', 'rmse_position_m', 'max_position_error_m',
               'rmse_attitude_rad', 'rmse_yaw_rad', 'effort', 'chattering_per_s',
               'saturation_share', 'k_hat_final', 'sigma_hat_final'}


class StandInPD:
    """A plain PD hover law for exercising the loop (not one of the package's controllers)."""

    name = 'stand_in_pd'

    def __init__(self, vehicle, dt_s, thrust_scale=1.0):
        self.vehicle = vehicle
        self.dt_s = dt_s
        self.thrust_scale = thrust_scale
        self.calls = []

    def reset(self):
        self.calls = []

    def update(self, t_s, state, reference, dt_s=None):
        self.calls.append((t_s, reference))
        m, g = self.vehicle.mass_kg, self.vehicle.gravity_mps2
        accel = (4.0 * (reference.position_m - state.position_m)
                 + 3.0 * (reference.velocity_mps - state.velocity_mps)
                 + reference.acceleration_mps2)
        yaw_d = reference.yaw_rad
        thrust = m * math.sqrt(accel[0] ** 2 + accel[1] ** 2 + (accel[2] + g) ** 2)
        roll_d = math.asin(m * (accel[0] * math.sin(yaw_d) - accel[1] * math.cos(yaw_d)) / thrust)
        pitch_d = math.atan2(accel[0] * math.cos(yaw_d) + accel[1] * math.sin(yaw_d), accel[2] + g)
        euler = quat_to_euler(state.quaternion_wxyz)
        rates = euler_rates_from_body_rates(euler, state.body_rates_radps)
        error = np.array([roll_d, pitch_d, yaw_d]) - euler
        error[2] = (error[2] + math.pi) % (2 * math.pi) - math.pi
        torque = np.array(self.vehicle.inertia_kgm2) * (400.0 * error - 40.0 * rates)
        return Command(self.thrust_scale * thrust, torque, euler_to_quat(roll_d, pitch_d, yaw_d),
                       internals={'position_m': state.position_m, 'euler_rad': euler,
                                  'euler_desired_rad': [roll_d, pitch_d, yaw_d],
                                  'virtual_accel_mps2': accel})


@pytest.fixture(scope='module')
def vehicle():
    return load_vehicle()


def test_loop_steps_in_integer_ns_and_settles(vehicle):
    scenario = load_scenario(SCENARIOS / 'hover.yaml')
    period_ns = scenario.control_period_ns
    controller = StandInPD(vehicle, ns_to_s(period_ns))
    log, diverged = run_closed_loop(scenario, 'stand_in_pd', vehicle, controller=controller)
    assert not diverged
    assert len(log) == 2501                                 # t = 0, 4 ms, ..., 10 s
    assert list(log.stamp_s) == [ns_to_s(k * period_ns) for k in range(2501)]
    assert_allclose(log.position_m[0], [0.0, 0.0, 1.0])
    # Settled at the setpoint before the push at 5 s; the push leaves a PD offset of d/kp.
    assert_allclose(log.position_m[1249], [0.0, 0.0, 2.0], atol=2e-3)
    assert_allclose(log.position_m[-1], [0.5 / 4.0, 0.0, 2.0], atol=5e-3)


def test_loop_is_the_lockstep_of_odometry_command_and_one_period(vehicle):
    """Re-run the lockstep by hand with the same parts: identical to the last bit."""
    scenario = load_scenario(SCENARIOS / 'waypoints.yaml')
    period_ns = scenario.control_period_ns
    log, diverged = run_closed_loop(scenario, 'x', vehicle,
                                    controller=StandInPD(vehicle, ns_to_s(period_ns)))
    assert not diverged
    plant = make_plant(scenario, vehicle)
    reference = PiecewiseTrajectory(*trajectory_knots(scenario.trajectory, scenario.duration_s,
                                                      period_ns))
    controller = StandInPD(vehicle, ns_to_s(period_ns))
    rows = []
    steps = int(round(scenario.duration_s * 1e9)) // period_ns
    for k in range(steps + 1):
        assert plant.t_ns == k * period_ns
        t_s = ns_to_s(k * period_ns)
        target = reference.sample(t_s)
        state = plant.state()      # as odometry carries it: twist in the body frame
        state.velocity_mps = odometry_velocity(state.quaternion_wxyz, state.velocity_mps)
        command = controller.update(t_s, state, target)
        rows.append(pack(t_s, target, command))
        if k < steps:
            plant.step(command.inputs(), period_ns)
    assert np.array_equal(np.array(rows)[:, :], np.column_stack([
        log.stamp_s, log.position_desired_m, log.velocity_desired_mps, log.position_m,
        log.euler_desired_rad, log.euler_rad, log.virtual_accel_mps2, log.surface, log.k_hat,
        log.sigma_hat, log.saturated, log.inputs, log.rotor_effectiveness, log.fault_decision,
        log.fault_motor]))


def test_controller_sees_the_scenario_trajectory_at_the_knots(vehicle):
    scenario = load_scenario(SCENARIOS / 'paper.yaml')
    scenario.duration_s = 1.0
    controller = StandInPD(vehicle, ns_to_s(scenario.control_period_ns))
    run_closed_loop(scenario, 'x', vehicle, controller=controller)
    assert len(controller.calls) == 251
    for t_s, reference in controller.calls[::25]:
        exact = scenario.trajectory.sample(t_s)
        assert np.array_equal(reference.position_m, exact.position_m)
        assert np.array_equal(reference.acceleration_mps2, exact.acceleration_mps2)


def test_loop_stops_when_the_flight_diverges(vehicle):
    scenario = load_scenario(SCENARIOS / 'hover.yaml')
    falling = StandInPD(vehicle, ns_to_s(scenario.control_period_ns), thrust_scale=0.0)
    log, diverged = run_closed_loop(scenario, 'x', vehicle, controller=falling)
    assert diverged
    # Free fall (tiny drag) passes 50 m below the setpoint after sqrt(2 * 49 / g) s.
    assert_allclose(log.stamp_s[-1], math.sqrt(2 * 49.0 / 9.81), atol=0.02)
    assert len(log) < 2501


def test_json_output_has_no_nan():
    from anfitsmc_ros.core.metrics import json_safe
    cleaned = json_safe({'a': [1.0, math.nan], 'b': {'c': math.inf}, 'd': 2,
                         'e': np.array([0.5, np.inf]), 'f': np.float64(np.nan), 'g': np.int64(3)})
    assert cleaned == {'a': [1.0, None], 'b': {'c': None}, 'd': 2, 'e': [0.5, None], 'f': None,
                       'g': 3}
    assert type(cleaned['g']) is int
    json.dumps(cleaned, allow_nan=False)


def _sim(*args):
    return subprocess.run([sys.executable, '-m', 'anfitsmc_ros.sim', *args], cwd=REPO,
                          capture_output=True, text=True, timeout=120)


def test_cli_json_for_all_controllers_on_the_paper_scenario():
    result = _sim('--scenario', str(SCENARIOS / 'paper.yaml'), '--controller', 'all', '--json')
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert list(data) == ['anfitsmc', 'tsmc', 'ftsmc', 'pid', 'se3']
    for name, entry in data.items():
        assert set(entry) == {'diverged', 'phases'}
        assert entry['diverged'] is False, name
        assert [(p['start_s'], p['end_s']) for p in entry['phases']] == \
            [(0.0, 5.0), (5.0, 10.0), (10.0, 20.0)]
        for phase in entry['phases']:
            assert METRIC_KEYS <= set(phase)
            assert len(phase['effort']) == 4 and len(phase['k_hat_final']) == 6
            assert 0.0 <= phase['saturation_share'] <= 1.0
            assert math.isfinite(phase['rmse_position_m'])


def test_cli_table_lists_each_phase():
    result = _sim('--scenario', str(SCENARIOS / 'hover.yaml'), '--controller', 'pid')
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert 'rmse_pos_m' in lines[1]
    assert sum(1 for line in lines if line.startswith('pid ')) == 2
    assert any('[0, 5)' in line for line in lines) and any('[5, 10]' in line for line in lines)


def test_cli_refuses_a_bad_scenario_naming_file_and_key(tmp_path):
    data = yaml.safe_load((SCENARIOS / 'hover.yaml').read_text())
    data['control_rate'] = 250.0
    path = tmp_path / 'typo.yaml'
    path.write_text(yaml.safe_dump(data))
    result = _sim('--scenario', str(path), '--controller', 'pid', '--json')
    assert result.returncode == 2
    assert str(path) in result.stderr and 'control_rate' in result.stderr
    assert result.stdout == ''
    result = _sim('--scenario', str(path), '--controller', 'lqr')
    assert result.returncode == 2 and 'lqr' in result.stderr


def test_cli_names_a_file_that_is_not_utf8_text(tmp_path):
    path = tmp_path / 'latin1.yaml'
    path.write_bytes((SCENARIOS / 'hover.yaml').read_bytes() + '# café\n'.encode('latin-1'))
    result = _sim('--scenario', str(path), '--controller', 'pid')
    assert result.returncode == 2
    assert f'{path}: <file>: is not UTF-8 text' in result.stderr
    assert 'Traceback' not in result.stderr and result.stdout == ''


def test_cli_refuses_a_huge_finite_initial_state_and_reports_a_far_one_diverged(tmp_path):
    data = yaml.safe_load((SCENARIOS / 'hover.yaml').read_text())
    data['initial_state']['position_m'] = [1e210, -1e300, 1e300]
    path = tmp_path / 'far.yaml'
    path.write_text(yaml.safe_dump(data))
    result = _sim('--scenario', str(path), '--controller', 'all', '--json')
    assert result.returncode == 2, result.stderr
    assert 'initial_state.position_m[0]: 1e+210 m is outside the envelope' in result.stderr
    # Inside the envelope but 100 m from its reference: past the divergence bound at once.
    data['initial_state']['position_m'] = [100.0, 0.0, 2.0]
    path.write_text(yaml.safe_dump(data))
    result = _sim('--scenario', str(path), '--controller', 'all', '--json')
    assert result.returncode == 0, result.stderr
    assert {name: entry['diverged'] for name, entry in json.loads(result.stdout).items()} == \
        {'anfitsmc': True, 'tsmc': True, 'ftsmc': True, 'pid': True, 'se3': True}
