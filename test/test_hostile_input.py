# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Hostile input to the core: huge finite states, non-finite values, mutated scenario files.

Property-based (Hypothesis) with a fixed, derandomized profile and no example database, so the
default suite is deterministic: the same examples on every run and every machine.
"""
from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.controllers import (CONTROLLER_TYPES, InputRefused, load_gains,
                                           make_controller)
from anfitsmc_ros.core.metrics import state_diverged
from anfitsmc_ros.core.plant import Plant
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.core.types import ReferenceSample, VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
DT_S = 0.004

settings.register_profile('hostile', derandomize=True, database=None, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.function_scoped_fixture])
FUZZ = settings.get_profile('hostile')


@pytest.fixture(scope='module')
def vehicle():
    return load_vehicle()


@pytest.fixture(scope='module')
def gains():
    return load_gains()


def _state(position=(0.0, 0.0, 1.0), velocity=(0.0, 0.0, 0.0), quaternion=(1.0, 0.0, 0.0, 0.0),
           rates=(0.0, 0.0, 0.0)) -> VehicleState:
    return VehicleState(np.array(position, float), np.array(velocity, float),
                        np.array(quaternion, float), np.array(rates, float))


def _reference(position=(0.0, 0.0, 1.0), velocity=(0.0, 0.0, 0.0), yaw=0.0) -> ReferenceSample:
    return ReferenceSample(np.array(position, float), np.array(velocity, float), np.zeros(3),
                           yaw)


def _law_states(controller) -> list:
    """Everything an update may change, as plain values."""
    return [list(controller.integral), [list(v) for v in controller._estimates()],
            [(f.value, f.rate, f.acceleration, f.started)
             for f in (controller.roll_filter, controller.pitch_filter)]]


def _assert_finite_command(command) -> None:
    assert np.all(np.isfinite(command.inputs()))
    assert np.all(np.isfinite(command.attitude_wxyz))
    for name, values in command.internals.items():
        assert np.all(np.isfinite(np.asarray(values, dtype=float))), name


HUGE = [
    ('position 1e210 m', _state(position=(1e210, 0.0, 1.0)), _reference()),
    ('velocity 1e300 m/s', _state(velocity=(1e300, 0.0, 0.0)), _reference()),
    ('reference x 1e300 m', _state(), _reference(position=(1e300, 0.0, 1.0))),
    ('body rates 1e300 rad/s', _state(rates=(1e300, 0.0, 0.0)), _reference()),
    ('errors beyond the largest float', _state(position=(1.7e308, 0.0, 1.0)),
     _reference(position=(-1.7e308, 0.0, 1.0))),
    ('quaternion of norm 1e200', _state(quaternion=(1e200, 1e200, 0.0, 0.0)), _reference()),
]


@pytest.mark.parametrize('name', CONTROLLER_TYPES)
@pytest.mark.parametrize('what, state, reference', HUGE, ids=[h[0] for h in HUGE])
def test_huge_finite_input_gives_a_finite_command_or_a_refusal(vehicle, gains, name, what,
                                                               state, reference):
    controller = make_controller(name, vehicle, gains, DT_S)
    controller.update(0.0, _state(), _reference())
    before = _law_states(controller)
    try:
        command = controller.update(DT_S, state, reference)
    except InputRefused as err:
        assert name in str(err) and 'refusing' in str(err)
        assert _law_states(controller) == before
        return
    _assert_finite_command(command)


def test_refused_input_leaves_the_flight_as_if_it_never_came(vehicle, gains):
    steady, refused = (make_controller('anfitsmc', vehicle, gains, DT_S) for _ in range(2))
    for controller in (steady, refused):
        controller.update(0.0, _state(position=(0.3, -0.2, 1.1)), _reference())
    with pytest.raises(InputRefused, match='anfitsmc: .*position error 1e\\+210 m'):
        refused.update(DT_S, _state(position=(1e210, 0.0, 1.0)), _reference())
    a = steady.update(DT_S, _state(position=(0.31, -0.2, 1.1)), _reference())
    b = refused.update(DT_S, _state(position=(0.31, -0.2, 1.1)), _reference())
    assert np.array_equal(a.inputs(), b.inputs())


def test_divergence_test_is_total_on_huge_states():
    assert state_diverged(_state(position=(1e210, 0.0, 1.0)), _reference())
    assert state_diverged(_state(), _reference(position=(1e300, 0.0, 1.0)))
    assert state_diverged(_state(), _reference(position=(math.nan, 0.0, 1.0)))
    assert not state_diverged(_state(position=(1e300, 0.0, 1.0)),
                              _reference(position=(1e300, 0.0, 1.0)))


@pytest.mark.parametrize('model', ['paper', 'rigid_body'])
def test_plant_turns_an_overflowing_state_into_nan(vehicle, model):
    plant = Plant(model, vehicle, _state(velocity=(1e300, 1e300, 1e300),
                                         rates=(1e300, -1e300, 1e300)), 1_000_000)
    plant.step([20.0, 1.0, 1.0, 0.1], 4_000_000)
    assert not plant.state().is_finite()
    assert state_diverged(plant.state(), _reference())


# ------------------------------------------------------------------ control laws, fuzzed
_ANY_FLOAT = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e3),
    st.sampled_from([0.0, -0.0, 1e-320, 1e154, -1e200, 1e300, 1.7976931348623157e308]))
_VECTOR3 = st.tuples(_ANY_FLOAT, _ANY_FLOAT, _ANY_FLOAT)


@settings(FUZZ, max_examples=150)
@given(name=st.sampled_from(CONTROLLER_TYPES), position=_VECTOR3, velocity=_VECTOR3,
       quaternion=st.tuples(_ANY_FLOAT, _ANY_FLOAT, _ANY_FLOAT, _ANY_FLOAT), rates=_VECTOR3,
       reference=_VECTOR3, reference_velocity=_VECTOR3, yaw=_ANY_FLOAT)
def test_any_state_and_reference_give_a_finite_command_or_a_refusal(
        vehicle, gains, name, position, velocity, quaternion, rates, reference,
        reference_velocity, yaw):
    controller = make_controller(name, vehicle, gains, DT_S)
    controller.update(0.0, _state(), _reference())
    before = _law_states(controller)
    try:
        command = controller.update(DT_S, _state(position, velocity, quaternion, rates),
                                    _reference(reference, reference_velocity, yaw))
    except InputRefused as err:
        event('refused')
        assert str(err)
        assert _law_states(controller) == before
    else:
        event('commanded')
        _assert_finite_command(command)
    # And the law still answers a sane input afterwards.
    _assert_finite_command(controller.update(2 * DT_S, _state(), _reference()))


# ------------------------------------------------------------------ scenario files, fuzzed
# Keys of the hover scenario a mutation may touch, as paths into the mapping.
_PATHS = [('name',), ('duration_s',), ('physics_dt_s',), ('control_rate_hz',), ('model',),
          ('initial_state',), ('initial_state', 'position_m'), ('initial_state', 'euler_rad'),
          ('reference',), ('reference', 'type'), ('reference', 'position_m'),
          ('reference', 'yaw_rad'), ('phases',), ('disturbances',), ('actuator_faults',)]
_HOSTILE_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(min_value=-10 ** 400,
                                                                max_value=10 ** 400),
    st.text(max_size=8), st.booleans(), st.none(),
    st.lists(st.floats(min_value=-1e300, max_value=1e300), max_size=4),
    st.sampled_from([1e7, 1e300, -1e300, 3600.0, 1e-9, 0.0, [], {}, [[0.0, 1.0]] * 2000]),
    st.dictionaries(st.sampled_from(['type', 'start_s', 'axes', 'kind', 'amplitude', 'x']),
                    st.one_of(st.floats(), st.text(max_size=4)), max_size=4))
_TERMS = st.lists(st.fixed_dictionaries({
    'start_s': st.floats(min_value=0.0, max_value=0.05),
    'axes': st.sampled_from([['x'], ['z', 'roll'], ['yaw']]),
    'kind': st.sampled_from(['sin', 'constant']),
    'amplitude': st.one_of(st.floats(min_value=-1e300, max_value=1e300),
                           st.sampled_from([1e300, -1e300]))}), max_size=3)


def _hover() -> dict:
    data = yaml.safe_load((SCENARIOS / 'hover.yaml').read_text())
    data.pop('phases', None)
    return data


def _mutate(data: dict, draw) -> None:
    kind = draw(st.sampled_from(['set', 'delete', 'unknown', 'huge_initial', 'terms']))
    if kind == 'huge_initial':
        if not isinstance(data.get('initial_state'), dict):     # an earlier mutation's
            return
        data['initial_state']['position_m'] = draw(st.lists(
            st.floats(min_value=-1.7e308, max_value=1.7e308), min_size=3, max_size=3))
        return
    if kind == 'terms':
        data['disturbances'] = draw(_TERMS)
        return
    if kind == 'unknown':
        data[draw(st.sampled_from(['durations', 'Reference', '1']))] = 1.0
        return
    path = draw(st.sampled_from(_PATHS))
    node = data
    for part in path[:-1]:
        if not isinstance(node.get(part), dict):
            return
        node = node[part]
    if kind == 'delete':
        node.pop(path[-1], None)
    else:
        node[path[-1]] = draw(_HOSTILE_VALUES)


@st.composite
def scenario_files(draw) -> bytes:
    """Draw a valid scenario with up to three mutations, as file bytes (some not even UTF-8)."""
    data = _hover()
    for _ in range(draw(st.integers(min_value=0, max_value=3))):
        _mutate(data, draw)
    try:
        text = yaml.safe_dump(data, allow_unicode=True)
    except (yaml.YAMLError, OverflowError):
        text = 'name: x\n'
    form = draw(st.sampled_from(['plain', 'plain', 'plain', 'duplicate', 'latin1', 'bytes',
                                 'truncated']))
    if form == 'duplicate':
        key = draw(st.sampled_from(['duration_s', 'model', 'name']))
        return (text + f'{key}: {yaml.safe_dump(data.get(key, 1.0))}').encode()
    if form == 'latin1':
        return text.encode() + '# vitesse très élevée\n'.encode('latin-1')
    if form == 'bytes':
        return draw(st.binary(max_size=64))
    if form == 'truncated':
        return text.encode()[:draw(st.integers(min_value=0, max_value=len(text)))]
    return text.encode()


@settings(FUZZ, max_examples=300)
@given(content=scenario_files(), name=st.sampled_from(CONTROLLER_TYPES))
def test_any_scenario_file_loads_cleanly_or_is_refused_naming_file_and_key(
        tmp_path_factory, vehicle, gains, content, name):
    path = tmp_path_factory.mktemp('fuzz') / 'scenario.yaml'
    path.write_bytes(content)
    try:
        scenario = load_scenario(path)
    except ConfigError as err:
        event(f'refused: {err.key.split(".")[0].split("[")[0]}')
        assert err.source == str(path) and err.key and err.problem
        assert str(err).startswith(f'{path}: {err.key}: ')
        return
    # A clean load flies, bounded to a few control steps and physics steps so it stays fast.
    duration_s = min(scenario.duration_s, 0.04, 2000 * scenario.physics_dt_s)
    short = dataclasses.replace(scenario, duration_s=duration_s,
                                phases=[(0.0, duration_s)])
    log, diverged = run_closed_loop(short, name, vehicle, copy.deepcopy(gains))
    event('flown, diverged' if diverged else 'flown')
    for field in dataclasses.fields(log):
        assert np.all(np.isfinite(getattr(log, field.name))), field.name
    assert diverged or len(log) >= 1
