# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The bad-input sweep, kept: each input a user or an attacker can give, answered in one line.

Every case calls a command line's real ``main`` with its argv in this process (the entry
wrapper turns a failure into one line and an exit code, so no child process is needed) and
asserts: no traceback, an answer at all (a generous timeout on a worker thread), exit code 2,
a last line on stderr naming the field, the value and the bound, and no file written in the
working folder or at the named output.
"""
from __future__ import annotations

import copy
import io
import sys
import threading
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Callable

import pytest
import yaml

from anfitsmc_ros import fly, sim
from anfitsmc_ros.bag import __main__ as bag_cli
from anfitsmc_ros.campaign import cli as campaign_cli
from anfitsmc_ros.campaign import report as campaign_report
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.mavlink import vehicle_sim

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'
#: Long enough for a loaded machine to load a scenario and refuse it; a hang never ends.
ANSWER_TIMEOUT_S = 300.0

#: A short hover with one push: every list and section a mutation below reaches.
BASE = {
    'name': 'sweep', 'duration_s': 0.2, 'physics_dt_s': 0.001, 'control_rate_hz': 250.0,
    'model': 'rigid_body',
    'initial_state': {'position_m': [0.0, 0.0, 1.0]},
    'reference': {'type': 'hover', 'position_m': [0.0, 0.0, 2.0], 'yaw_rad': 0.0},
    'disturbances': [{'start_s': 0.1, 'axes': ['x'], 'kind': 'sin', 'amplitude': 0.5,
                      'frequency_hz': 1.0}],
    'actuator_faults': [{'start_s': 0.1, 'input': 'thrust', 'kind': 'constant',
                         'amplitude': -1.0}],
    'motor_faults': [{'start_s': 0.1, 'motor': 1, 'stuck_speed_radps': 400.0}],
    'plant': {'rotor_drag_n_s_per_m': 0.1},
    'sensing': {'delay_s': 0.0, 'seed': 1},
    'phases': [[0.0, 0.2]],
}
HELIX = {'type': 'helix', 'radius_m': 3.0, 'angular_rate_radps': 1.0, 'start_altitude_m': 2.0,
         'climb_rate_mps': 0.5, 'yaw_rad': 0.5}
WAYPOINTS = {'type': 'waypoints', 'waypoints': [
    {'time_s': 0.0, 'position_m': [0.0, 0.0, 1.0]}, {'time_s': 1.0, 'position_m': [0, 0, 2.0]}]}


def answer(main: Callable, argv: list[str], cwd: Path, monkeypatch) -> tuple[int, str]:
    """Run ``main(argv)`` in ``cwd``; return its exit code and stderr. Fails on a hang."""
    monkeypatch.chdir(cwd)
    result: dict = {}
    err, out = io.StringIO(), io.StringIO()

    def body() -> None:
        with redirect_stderr(err), redirect_stdout(out):
            try:
                result['code'] = main(argv)
            except SystemExit as stop:      # argparse's usage errors
                result['code'] = stop.code
            except BaseException as bug:    # noqa: B036 (the test reports any escape)
                result['escaped'] = bug

    worker = threading.Thread(target=body, daemon=True)
    worker.start()
    worker.join(ANSWER_TIMEOUT_S)
    assert not worker.is_alive(), f'{argv}: no answer within {ANSWER_TIMEOUT_S} s'
    assert 'escaped' not in result, f'{argv}: {result.get("escaped")!r} escaped the wrapper'
    return result['code'], err.getvalue()


def files_in(folder: Path) -> set[Path]:
    return {path for path in folder.rglob('*')}


def assert_refused(main: Callable, argv: list[str], folder: Path, monkeypatch,
                   *named: str) -> str:
    """``main(argv)`` exits 2 with one last line naming ``named``, writing nothing new."""
    before = files_in(folder)
    code, stderr = answer(main, argv, folder, monkeypatch)
    assert 'Traceback' not in stderr, stderr
    assert code == 2, stderr
    last = stderr.strip().splitlines()[-1]
    for text in named:
        assert text in last, last
    assert files_in(folder) == before, 'written: ' + ', '.join(
        str(p) for p in files_in(folder) - before)
    return last


def scenario_with(path: Path, change: Callable[[dict], None]) -> Path:
    data = copy.deepcopy(BASE)
    change(data)
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_base_scenario_is_valid(tmp_path):
    # Each case below differs from it by one value, so each refusal is that value's.
    load_scenario(scenario_with(tmp_path / 'base.yaml', lambda data: None))
    for reference in (HELIX, WAYPOINTS):
        load_scenario(scenario_with(tmp_path / 'ref.yaml',
                                    lambda data: data.update(reference=copy.deepcopy(reference))))


def _set(path: tuple, value) -> Callable[[dict], None]:
    def change(data: dict) -> None:
        node = data
        for token in path[:-1]:
            node = node[token]
        node[path[-1]] = value
    return change


def _reference(spec: dict, **changes) -> Callable[[dict], None]:
    return lambda data: data.update(reference={**copy.deepcopy(spec), **changes})


# (what, change of BASE, what the line names): every number of a scenario file, and what the
# reference's numbers make, against the envelope (docs/SYSTEM_RULES.md).
SCENARIO_CASES = [
    ('hover yaw 1e300', _set(('reference', 'yaw_rad'), 1e300),
     ['reference.yaw_rad', '1e+300 rad', '628.319 rad']),
    ('hover position 1e6 m', _set(('reference', 'position_m'), [1e6, 0.0, 2.0]),
     ['reference.position_m[0]', '1e+06 m', '10000 m']),
    ('helix yaw 1e300', _reference(HELIX, yaw_rad=1e300), ['reference.yaw_rad', '1e+300']),
    ('helix radius 1e300', _reference(HELIX, radius_m=1e300), ['reference.radius_m', '10000 m']),
    ('helix 3 m at 50 rad/s', _reference(HELIX, angular_rate_radps=50.0),
     ['reference (speed', '150.001 m/s', '|speed| <= 100 m/s']),
    ('helix climb to 10 km', _reference(HELIX, start_altitude_m=9999.0, climb_rate_mps=99.0),
     ['altitude at the end', '10000 m']),
    ('helix centre and radius past 10 km', _reference(HELIX, radius_m=6000.0,
                                                      center_m=[6000.0, 0.0],
                                                      angular_rate_radps=0.001),
     ['|center_m[0]| + radius_m', '12000 m', '|position| <= 10000 m']),
    ('waypoint 1 km in 0.1 s', lambda data: data.update(reference={
        'type': 'waypoints', 'waypoints': [
            {'time_s': 0.0, 'position_m': [0.0, 0.0, 1.0]},
            {'time_s': 0.1, 'position_m': [1000.0, 0.0, 1.0]}]}),
     ['reference.waypoints[1] (peak speed', '18750 m/s', '100 m/s']),
    ('waypoint yaw 1e300', lambda data: data.update(reference={
        'type': 'waypoints', 'waypoints': [{'time_s': 0.0, 'position_m': [0, 0, 1.0],
                                            'yaw_rad': 1e300}]}),
     ['reference.waypoints[0].yaw_rad', '1e+300']),
    ('initial position 1e210 m', _set(('initial_state', 'position_m'), [1e210, 0.0, 1.0]),
     ['initial_state.position_m[0]', '1e+210 m', '10000 m']),
    ('initial speed 1e150 m/s', _set(('initial_state', 'velocity_mps'), [1e150, 0.0, 0.0]),
     ['initial_state.velocity_mps', '1e+150 m/s', '|speed| <= 100 m/s']),
    ('initial body rate 1e200 rad/s', _set(('initial_state', 'body_rates_radps'),
                                           [1e200, 0.0, 0.0]),
     ['initial_state.body_rates_radps[0]', '1e+200 rad/s', '100 rad/s']),
    ('initial roll 1e300 rad', _set(('initial_state', 'euler_rad'), [1e300, 0.0, 0.0]),
     ['initial_state.euler_rad[0]', '1e+300 rad']),
    ('disturbance 1e300 m/s^2', _set(('disturbances', 0, 'amplitude'), 1e300),
     ['disturbances[0].amplitude', '1e+300 m/s^2', '100 m/s^2']),
    ('disturbance at 1e6 Hz', _set(('disturbances', 0, 'frequency_hz'), 1e6),
     ['disturbances[0].frequency_hz', '1e+06 Hz', '500 Hz']),
    ('disturbance phase 1e300 rad', _set(('disturbances', 0, 'phase_rad'), 1e300),
     ['disturbances[0].phase_rad', '1e+300 rad']),
    ('disturbance from 1e300 s', _set(('disturbances', 0, 'start_s'), 1e300),
     ['disturbances[0].start_s', '1e+300 s', '3600 s']),
    ('thrust fault 1e300 N', _set(('actuator_faults', 0, 'amplitude'), 1e300),
     ['actuator_faults[0].amplitude', '1e+300 N', '100000 N']),
    ('stuck motor at 1e200 rad/s', _set(('motor_faults', 0, 'stuck_speed_radps'), 1e200),
     ['motor_faults[0].stuck_speed_radps', '1e+200 rad/s', '10000 rad/s']),
    ('rotor drag 1e300', _set(('plant', 'rotor_drag_n_s_per_m'), 1e300),
     ['plant.rotor_drag_n_s_per_m', '1e+300']),
    ('control rate 0.001 Hz', _set(('control_rate_hz',), 0.001), ['control_rate_hz', '>= 1.0']),
    # Names that YAML reads as no string (the recorder's bag description needs one).
    ('name true', _set(('name',), True), ['name: must be a non-empty string, got True']),
    ('name 123', _set(('name',), 123), ['name: must be a non-empty string, got 123']),
    ('name [a, b]', _set(('name',), ['a', 'b']), ['name: must be a non-empty string']),
]


@pytest.mark.parametrize('what, change, named', SCENARIO_CASES,
                         ids=[case[0] for case in SCENARIO_CASES])
def test_a_scenario_number_outside_the_envelope_is_refused(tmp_path, monkeypatch, what, change,
                                                           named):
    path = scenario_with(tmp_path / 'bad.yaml', change)
    assert_refused(sim.main, ['--scenario', str(path), '--json'], tmp_path, monkeypatch,
                   'sim: error: ', 'bad.yaml', *named)


@pytest.mark.parametrize('key, value, named', [
    ('thrust_coeff_n_s2', 1e308, '<= 1.0'), ('arm_length_m', 1e300, '<= 10.0'),
    ('motor_speed_max_radps', 1e200, '<= 10000.0')])
def test_a_vehicle_file_outside_the_envelope_is_refused(tmp_path, monkeypatch, key, value,
                                                        named):
    text = (CONFIG / 'vehicle.yaml').read_text()
    data = yaml.safe_load(text)
    (section,) = data.values()
    section['ros__parameters']['vehicle'][key] = value
    (tmp_path / 'vehicle.yaml').write_text(yaml.safe_dump(data))
    scenario = scenario_with(tmp_path / 'ok.yaml', lambda data: None)
    assert_refused(sim.main, ['--scenario', str(scenario), '--vehicle',
                              str(tmp_path / 'vehicle.yaml')], tmp_path, monkeypatch, key, named)


def _gains_with(path: Path, **params) -> Path:
    data = yaml.safe_load((CONFIG / 'controller.yaml').read_text())
    data['/**/controller']['ros__parameters'].update(params)
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize('rate, named', [
    (0.0, 'must be >= 1.0, got 0.0'), ('fast', "got 'fast'"),
    (100.0, "100 Hz differs from the scenario's 250 Hz")])
def test_sim_refuses_a_gains_file_rate_it_cannot_fly(tmp_path, monkeypatch, rate, named):
    gains = _gains_with(tmp_path / 'gains.yaml', control_rate_hz=rate)
    scenario = scenario_with(tmp_path / 'ok.yaml', lambda data: None)
    assert_refused(sim.main, ['--scenario', str(scenario), '--gains', str(gains)], tmp_path,
                   monkeypatch, 'gains.yaml', 'control_rate_hz', named)


def test_every_shipped_gains_file_flies_every_shipped_scenario():
    # A copy of a shipped gains file (the documented way to tell the controller a delay) is
    # never refused for its rate: the shipped files set none.
    from anfitsmc_ros.core.controllers import load_gains
    from anfitsmc_ros.core.scenario import check_gains_rate
    scenarios = [load_scenario(path) for path in sorted((CONFIG / 'scenarios').glob('*.yaml'))]
    assert {s.control_rate_hz for s in scenarios} >= {100.0, 250.0}
    for path in sorted(CONFIG.glob('controller*.yaml')):
        gains = load_gains(path)
        for scenario in scenarios:
            check_gains_rate(scenario, gains, path)


def test_fly_refuses_a_gains_file_rate_before_any_node(tmp_path, monkeypatch):
    gains = _gains_with(tmp_path / 'gains.yaml', control_rate_hz=100.0)
    scenario = scenario_with(tmp_path / 'ok.yaml', lambda data: None)
    assert_refused(fly.main, ['--scenario', str(scenario), '--gains', str(gains), '--output',
                              str(tmp_path / 'out'), '--quiet'], tmp_path, monkeypatch,
                   'fly: error: ', 'control_rate_hz', "100 Hz differs from the scenario's 250 Hz")


def test_fly_refuses_a_scenario_outside_the_envelope_before_any_node(tmp_path, monkeypatch):
    scenario = scenario_with(tmp_path / 'bad.yaml', _set(('reference', 'yaw_rad'), 1e300))
    assert_refused(fly.main, ['--scenario', str(scenario), '--output', str(tmp_path / 'out'),
                              '--quiet'], tmp_path, monkeypatch, 'reference.yaw_rad', '1e+300')


def test_fly_keeps_a_folder_that_only_looks_like_its_output(tmp_path, monkeypatch):
    # pid/bag without flight.json is not fly's: refused, its bag untouched.
    bag = tmp_path / 'out' / 'pid' / 'bag' / 'bag.mcap'
    bag.parent.mkdir(parents=True)
    bag.write_bytes(b'earlier')
    scenario = scenario_with(tmp_path / 'ok.yaml', lambda data: None)
    assert_refused(fly.main, ['--scenario', str(scenario), '--controller', 'pid', '--output',
                              str(tmp_path / 'out'), '--quiet'], tmp_path, monkeypatch,
                   'no flight.json', '--overwrite')
    assert bag.read_bytes() == b'earlier'


def test_fly_flies_the_gains_file_odom_timeout(tmp_path, ros_domain_id):
    # The controller's real rcl parameter resolution over the command fly starts it with:
    # the gains file's odom_timeout_s wins over fly.yaml's, its rate is the scenario's.
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from anfitsmc_ros.flight.simulated_flight import controller_command
    gains = _gains_with(tmp_path / 'gains.yaml', odom_timeout_s=0.123)
    scenario = load_scenario(scenario_with(tmp_path / 'ok.yaml', lambda data: None))
    argv = controller_command(scenario, 'pid', None, gains, record=True)
    context = Context()
    rclpy.init(args=argv[argv.index('--ros-args'):], context=context,
               domain_id=ros_domain_id)
    try:
        node = Node('controller', context=context,
                    automatically_declare_parameters_from_overrides=True)
        assert node.get_parameter('odom_timeout_s').value == 0.123
        assert node.get_parameter('control_rate_hz').value == 250.0
        assert node.get_parameter('controller_type').value == 'pid'
        # fly.yaml's other settings still reach it.
        assert node.get_parameter('odom_future_tolerance_s').value == 0.5
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def _campaign(tmp_path: Path, quantity: dict, scenario_change=lambda data: None) -> Path:
    scenario_with(tmp_path / 'base.yaml', scenario_change)
    path = tmp_path / 'campaign.yaml'
    path.write_text(yaml.safe_dump({'name': 'sweep', 'scenario': 'base.yaml', 'samples': 2,
                                    'vary': [quantity]}))
    return path


@pytest.mark.parametrize('quantity, named', [
    ({'name': 'yaw_rad', 'unit': 'rad', 'at': ['reference.yaw_rad'], 'distribution': 'uniform',
      'low': -1e308, 'high': 1e308}, ['vary[0]', 'yaw_rad = -1e+308', '628.319 rad']),
    ({'name': 'push_mps2', 'unit': 'm/s^2', 'at': 'disturbances[0].amplitude',
      'distribution': 'normal', 'mean': 0.0, 'std': 1e308, 'low': -1e308, 'high': 1e308},
     ['vary[0]', 'disturbances[0].amplitude', '100 m/s^2']),
    ({'name': 'position_m', 'unit': 'm', 'at': ['initial_state.position_m[0]',
                                                'reference.position_m[0]'],
      'distribution': 'choice', 'values': [0.0, 1e300]},
     ['vary[0]', 'initial_state.position_m[0]', '10000 m']),
    ({'name': 'delay_s', 'unit': 's', 'at': 'controller.allocation.odometry_delay_s',
      'distribution': 'uniform', 'low': -1e308, 'high': 1e308},
     ['vary[0]', 'odometry_delay_s', '0.1']),
    ({'name': 'seed_n', 'unit': '-', 'at': 'sensing.seed', 'distribution': 'integer',
      'low': 0, 'high': 1e300}, ['vary[0].high', '1e+300', '2^53']),
])
def test_a_campaign_draws_only_inside_the_envelope(tmp_path, monkeypatch, quantity, named):
    path = _campaign(tmp_path, quantity)
    assert_refused(campaign_cli.main, ['--campaign', str(path), '--output',
                                       str(tmp_path / 'out'), '--workers', '0', '--quiet'],
                   tmp_path, monkeypatch, 'campaign: error: ', *named)


def test_a_campaign_larger_than_its_bound_is_refused_at_once(tmp_path, monkeypatch):
    assert_refused(campaign_cli.main, ['--campaign', str(CONFIG / 'campaigns' / 'smoke.yaml'),
                                       '--samples', '1000000000000', '--output',
                                       str(tmp_path / 'out'), '--workers', '0'],
                   tmp_path, monkeypatch, '--samples 1000000000000', '20000')


@pytest.mark.parametrize('argv, named', [
    (['--json', '--positions', '/proc/nope/x.npz'], ["no folder '/proc/nope'"]),
    (['--json', '--positions', '/'], ['is a folder']),
    (['--json', '--positions', 'x.txt'], ['must end in .npz']),
])
def test_sim_positions_name_a_file_it_can_write(tmp_path, monkeypatch, argv, named):
    scenario = scenario_with(tmp_path / 'ok.yaml', lambda data: None)
    assert_refused(sim.main, ['--scenario', str(scenario), *argv], tmp_path, monkeypatch,
                   '--positions', *named)


@pytest.mark.parametrize('argv, named', [
    (['--duration', 'nan'], '--duration'), (['--duration', '-1'], '--duration'),
    (['--lockstep', '--resend-s', '0'], '--resend-s'),
    (['--lockstep', '--resend-s', 'nan'], '--resend-s'),
    (['--lockstep', '--resend-s', 'inf'], '--resend-s'),
])
def test_the_simulated_vehicle_refuses_times_that_mean_nothing(tmp_path, monkeypatch, argv,
                                                               named):
    assert_refused(vehicle_sim.main, ['--connection', 'udpin:127.0.0.1:0', *argv], tmp_path,
                   monkeypatch, named)


def test_campaign_report_of_a_binary_table_is_named(tmp_path, monkeypatch):
    assert_refused(campaign_report.main, ['--table', sys.executable, '--output',
                                          str(tmp_path / 'r')], tmp_path, monkeypatch,
                   'not a CSV text table')


def test_reindex_of_an_mcap_that_is_a_folder_is_named(tmp_path, monkeypatch):
    bag_dir = tmp_path / 'bag'
    (bag_dir / 'bag.mcap').mkdir(parents=True)
    assert_refused(bag_cli.main, ['--reindex', str(bag_dir)], tmp_path, monkeypatch, 'bag.mcap')
