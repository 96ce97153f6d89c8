# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Scenario files: the shipped ones, schedule values at chosen times, malformed files refused."""
from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.reference import Helix, Waypoints
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.core.schedules import motor_effectiveness_at

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'


@pytest.fixture(scope='module')
def paper():
    return load_scenario(SCENARIOS / 'paper.yaml')


def test_paper_scenario_is_control_md_section_7(paper):
    assert (paper.name, paper.model, paper.duration_s) == ('paper', 'paper', 20.0)
    assert paper.physics_dt_ns == 1_000_000
    assert paper.control_period_ns == 4_000_000
    assert paper.phases == [(0.0, 5.0), (5.0, 10.0), (10.0, 20.0)]
    assert_allclose(paper.initial_state.position_m, [3.0, 0.0, 2.0])
    assert_allclose(paper.initial_state.velocity_mps, 0.0)
    assert_allclose(paper.initial_state.quaternion_wxyz, [1.0, 0.0, 0.0, 0.0])
    assert isinstance(paper.trajectory, Helix)
    sample = paper.trajectory.sample(2.0)
    assert_allclose(sample.position_m, [3 * math.cos(2.0), 3 * math.sin(2.0), 3.0])
    assert sample.yaw_rad == 0.5


@pytest.mark.parametrize('t', [0.0, 2.5, 4.999, 5.0, 6.1, 9.99, 10.0, 12.3, 19.7, 20.0])
def test_paper_disturbance_values_at_chosen_times(paper, t):
    s, c = math.sin(3 * math.pi * t), math.cos(3 * math.pi * t)
    if t < 5.0:
        position, attitude = 0.0, 0.0
    elif t < 10.0:
        position, attitude = s, c
    else:   # the paper's words, term by term: 2 sin + sin + 0.12 and 2 sin + cos + 0.5 added
        position = s + (2 * s + s + 0.12)
        attitude = c + (2 * s + c + 0.5)
    assert_allclose(paper.disturbances.at(t), [position] * 3 + [attitude] * 3, atol=1e-12)
    assert_allclose(paper.actuator_faults.at(t), np.zeros(4))


def test_disturbance_left_limit_at_a_switch(paper):
    assert paper.disturbances.at(10.0, left=True) == pytest.approx(
        paper.disturbances.at(9.9999999), abs=1e-5)
    assert paper.disturbances.at(5.0, left=True) == [0.0] * 6


def test_motor_loss_scenario():
    scenario = load_scenario(SCENARIOS / 'motor_loss.yaml')
    assert scenario.model == 'rigid_body'
    assert motor_effectiveness_at(scenario.motor_faults, 4.9) == [1.0] * 4
    assert motor_effectiveness_at(scenario.motor_faults, 5.0) == [0.7, 1.0, 1.0, 1.0]
    assert motor_effectiveness_at(scenario.motor_faults, 5.0, left=True) == [1.0] * 4


def test_every_shipped_scenario_loads():
    names = sorted(p.stem for p in SCENARIOS.glob('*.yaml'))
    assert {'paper', 'hover', 'waypoints', 'motor_loss'} <= set(names)
    for name in names:
        scenario = load_scenario(SCENARIOS / f'{name}.yaml')
        assert scenario.name == name
        assert scenario.phases[-1][1] <= scenario.duration_s
    assert isinstance(load_scenario(SCENARIOS / 'waypoints.yaml').trajectory, Waypoints)


def test_actuator_fault_schedule(tmp_path, paper_data):
    data = copy.deepcopy(paper_data)
    data['actuator_faults'] = [
        {'start_s': 2.0, 'end_s': 4.0, 'input': 'pitch_torque', 'kind': 'sin',
         'amplitude': 0.1, 'frequency_hz': 2.0, 'phase_rad': 0.5},
        {'start_s': 3.0, 'input': 'thrust', 'kind': 'constant', 'amplitude': -4.0},
    ]
    scenario = _load(tmp_path, data)
    assert_allclose(scenario.actuator_faults.at(1.0), [0, 0, 0, 0])
    assert_allclose(scenario.actuator_faults.at(2.5),
                    [0, 0, 0.1 * math.sin(2 * math.pi * 2.0 * 2.5 + 0.5), 0], atol=1e-15)
    assert_allclose(scenario.actuator_faults.at(3.5),
                    [-4.0, 0, 0.1 * math.sin(2 * math.pi * 2.0 * 3.5 + 0.5), 0], atol=1e-15)
    assert_allclose(scenario.actuator_faults.at(4.0), [-4.0, 0, 0, 0])


@pytest.fixture
def paper_data():
    return yaml.safe_load((SCENARIOS / 'paper.yaml').read_text())


def _load(tmp_path, data):
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump(data))
    return load_scenario(path)


def _set(path, value):
    def change(data):
        node = data
        for part in path[:-1]:
            node = node[part]
        if value is _DELETE:
            del node[path[-1]]
        else:
            node[path[-1]] = value
    return change


_DELETE = object()

MALFORMED = [
    ('typo at the top', _set(['duraton_s'], 20.0), 'duraton_s'),
    ('missing reference', _set(['reference'], _DELETE), 'reference'),
    ('negative duration', _set(['duration_s'], -1.0), 'duration_s'),
    ('string rate', _set(['control_rate_hz'], 'fast'), 'control_rate_hz'),
    ('unknown model', _set(['model'], 'quadrotor'), 'model'),
    ('period not a multiple', _set(['physics_dt_s'], 0.003), 'control_rate_hz'),
    ('sub-ns physics step', _set(['physics_dt_s'], 1.5e-10), 'physics_dt_s'),
    ('initial state typo', _set(['initial_state', 'postion_m'], [0, 0, 0]),
     'initial_state.postion_m'),
    ('short position', _set(['initial_state', 'position_m'], [0, 0]), 'initial_state.position_m'),
    ('pitch at 90 deg', _set(['initial_state', 'euler_rad'], [0.0, 1.6, 0.0]),
     'initial_state.euler_rad[1]'),
    ('reference typo', _set(['reference', 'radiu_m'], 3.0), 'reference.radiu_m'),
    ('unknown axis', _set(['disturbances', 0, 'axes'], ['x', 'w']), 'disturbances[0].axes'),
    ('unknown kind', _set(['disturbances', 1, 'kind'], 'square'), 'disturbances[1].kind'),
    ('sine without frequency', _set(['disturbances', 2, 'frequency_hz'], _DELETE),
     'disturbances[2].frequency_hz'),
    ('term typo', _set(['disturbances', 0, 'amplitud'], 1.0), 'disturbances[0].amplitud'),
    ('frequency on a constant', _set(['disturbances', 4, 'frequency_hz'], 1.0),
     'disturbances[4].frequency_hz'),
    ('end before start', _set(['disturbances', 0, 'end_s'], 4.0), 'disturbances[0].end_s'),
    ('disturbances not a list', _set(['disturbances'], {'x': 1}), 'disturbances'),
    ('unknown input', _set(['actuator_faults'], [{'start_s': 1.0, 'input': 'thrusts',
                                                  'kind': 'constant', 'amplitude': 1.0}]),
     'actuator_faults[0].input'),
    ('motor fault on the paper model', _set(['motor_faults'], [
        {'start_s': 1.0, 'motor': 1, 'effectiveness': 0.7}]), 'motor_faults'),
    ('phases overlap', _set(['phases'], [[0.0, 6.0], [5.0, 20.0]]), 'phases[1]'),
    ('phase beyond the end', _set(['phases'], [[0.0, 25.0]]), 'phases[0][1]'),
    ('phase not a pair', _set(['phases'], [[0.0, 5.0, 9.0]]), 'phases[0]'),
    # Bounds against files that would exhaust memory or time (scenario.MAX_*).
    ('duration of 1e7 s', _set(['duration_s'], 1e7), 'duration_s'),
    ('too many control steps', lambda d: d.update(duration_s=3600.0, control_rate_hz=500.0),
     'duration_s'),
    ('too many physics steps', _set(['physics_dt_s'], 1e-6), 'physics_dt_s'),
    ('control rate of 1 MHz', _set(['control_rate_hz'], 1e6), 'control_rate_hz'),
    ('a million disturbances', lambda d: d.update(disturbances=d['disturbances'] * 300),
     'disturbances'),
    ('a thousand and one phases', _set(['phases'], [[0.0, 1.0]] * 1001), 'phases'),
    ('infinite duration', _set(['duration_s'], math.inf), 'duration_s'),
    ('NaN amplitude', _set(['disturbances', 0, 'amplitude'], math.nan),
     'disturbances[0].amplitude'),
    ('integer beyond float', _set(['reference', 'radius_m'], 10 ** 400), 'reference.radius_m'),
    ('list as model', _set(['model'], ['paper']), 'model'),
    ('list as reference type', _set(['reference', 'type'], ['helix']), 'reference.type'),
    ('numeric key in the reference', _set(['reference', 7], 1.0), 'reference.7'),
]


@pytest.mark.parametrize('what, change, key', MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_scenarios_are_refused_naming_file_and_key(tmp_path, paper_data, what, change,
                                                             key):
    data = copy.deepcopy(paper_data)
    change(data)
    with pytest.raises(ConfigError) as err:
        _load(tmp_path, data)
    assert err.value.key == key, what
    assert str(tmp_path / 'scenario.yaml') in str(err.value)


@pytest.mark.parametrize('entry, key', [
    ({'start_s': 1.0, 'motor': 5, 'effectiveness': 0.7}, 'motor_faults[0].motor'),
    ({'start_s': 1.0, 'motor': 2, 'effectiveness': 1.5}, 'motor_faults[0].effectiveness'),
    ({'start_s': 1.0, 'motor': 2, 'efectiveness': 0.5}, 'motor_faults[0].efectiveness'),
])
def test_malformed_motor_faults(tmp_path, entry, key):
    data = yaml.safe_load((SCENARIOS / 'motor_loss.yaml').read_text())
    data['motor_faults'] = [entry]
    with pytest.raises(ConfigError) as err:
        _load(tmp_path, data)
    assert err.value.key == key


def test_files_that_are_not_scenarios(tmp_path):
    path = tmp_path / 'list.yaml'
    path.write_text('- 1\n- 2\n')
    with pytest.raises(ConfigError, match='mapping'):
        load_scenario(path)
    with pytest.raises(ConfigError, match='cannot be read'):
        load_scenario(tmp_path / 'missing.yaml')
    path.write_text('name: [unclosed\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_scenario(path)


@pytest.mark.parametrize('content, key, problem', [
    ('name: caf\xe9\n'.encode('latin-1'), '<file>', 'is not UTF-8 text (byte 0xe9 at offset 9)'),
    (bytes(range(256)), '<file>', 'is not UTF-8 text'),
    (b'name: a\x00\n', '<file>', 'is not valid YAML'),
    (b'', '<file>', 'is empty'),
    (b'- 1\n- 2\n', '<file>', 'must contain a YAML mapping at the top level, got list'),
    (b'name: a\nduration_s: 1.0\nduration_s: 1e7\n', 'duration_s',
     'duplicate key (lines 2 and 3)'),
    (b'name: a\nreference: {type: hover, position_m: [0, 0, 1], yaw_rad: 0, yaw_rad: 1}\n',
     'reference.yaw_rad', 'duplicate key'),
    (b'a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n' + b''.join(
        b'%c: &%c [%s]\n' % (98 + i, 98 + i, b', '.join([b'*%c' % (97 + i)] * 10))
        for i in range(6)), '<file>', 'expands to more than'),
    (b'a: ' + b'[' * 1000 + b']' * 1000 + b'\n', '<file>', 'nests deeper than'),
    (b'name: !!python/object/apply:os.system [true]\n', '<file>', 'is not valid YAML'),
])
def test_hostile_files_are_refused_naming_the_file(tmp_path, content, key, problem):
    path = tmp_path / 'hostile.yaml'
    path.write_bytes(content)
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    assert (err.value.source, err.value.key) == (str(path), key)
    assert problem in err.value.problem


@pytest.mark.parametrize('spec, key', [
    ({'scal': {}}, 'plant_vehicle.scal'),
    ({'scale': {'mass': 1.1}}, 'plant_vehicle.scale.mass'),
    ({'scale': {'mass_kg': 0.0}}, 'plant_vehicle.scale.mass_kg'),
    ({'scale': {'inertia_kgm2': 1.1}}, 'plant_vehicle.scale.inertia_kgm2'),
    ({'scale': {'inertia_kgm2': [1.0, -1.0, 1.0]}}, 'plant_vehicle.scale.inertia_kgm2[1]'),
    ([1.1], 'plant_vehicle'),
])
def test_malformed_plant_vehicle(tmp_path, paper_data, spec, key):
    paper_data['plant_vehicle'] = spec
    with pytest.raises(ConfigError) as err:
        _load(tmp_path, paper_data)
    assert err.value.key == key


def test_plant_vehicle_scales_the_plant_only(tmp_path, paper_data):
    from anfitsmc_ros.core.plant import make_plant
    from anfitsmc_ros.core.vehicle import load_vehicle
    assert load_scenario(SCENARIOS / 'paper.yaml').plant_vehicle_scale == {}
    paper_data['plant_vehicle'] = {'scale': {'mass_kg': 1.25, 'inertia_kgm2': [2.0, 1.0, 0.5]}}
    scenario = _load(tmp_path, paper_data)
    nominal = load_vehicle()
    plant = make_plant(scenario, nominal)
    assert plant.vehicle.mass_kg == nominal.mass_kg * 1.25
    assert plant.vehicle.inertia_kgm2 == (nominal.inertia_kgm2[0] * 2.0,
                                          nominal.inertia_kgm2[1],
                                          nominal.inertia_kgm2[2] * 0.5)
    assert plant.vehicle.thrust_coeff_n_s2 == nominal.thrust_coeff_n_s2
    assert nominal == load_vehicle()            # the controller's vehicle is left nominal


def test_plant_vehicle_that_cannot_hover_is_refused(tmp_path, paper_data):
    from anfitsmc_ros.core.plant import make_plant
    from anfitsmc_ros.core.vehicle import load_vehicle
    paper_data['plant_vehicle'] = {'scale': {'mass_kg': 100.0}}
    scenario = _load(tmp_path, paper_data)
    with pytest.raises(ConfigError, match='cannot hover'):
        make_plant(scenario, load_vehicle())
