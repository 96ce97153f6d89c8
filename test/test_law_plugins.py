# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Laws as plugins: a law declared in this file alone flies the closed loop.

The law below (a PD on every channel with its own gain record) is registered from this test
module only: no file of the package names it. It must then be a controller type with its gain
rules, build through ``make_controller``, fly ``run_closed_loop`` to the reference and appear
in the registry's derived lists; and the registry's table must be the one in the docs.
"""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from anfitsmc_ros.core import controllers
from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.controllers import (GainError, gain_rules, load_gains, make_controller,
                                           registry)
from anfitsmc_ros.core.controllers.laws import integrate_nothing
from anfitsmc_ros.core.controllers.rules import POSITIVE, SearchRange, per_axis
from anfitsmc_ros.core.jit import kernel
from anfitsmc_ros.core.scenario import scenario_from_dict
from anfitsmc_ros.core.vehicle import load_vehicle

DOCS = Path(__file__).resolve().parents[1] / 'docs'


@kernel
def _stiff_axis(gains, states, e, de, dd_ref, rate):
    return dd_ref + gains.stiffness * e + gains.damping * de + gains.drag * rate, de, 0.0, 0


def _configure(records, gains, scale, dt_s):
    records['stiffness'] = gains['stiffness']
    records['damping'] = gains['damping']


TOY = registry.Law(
    name='toy_pd', title='a proportional-derivative law declared by a test',
    gains={'stiffness': per_axis('stiffness', 'stiffness (1/s^2)', **POSITIVE),
           'damping': per_axis('damping', 'damping (1/s)', **POSITIVE)},
    record=(('stiffness', np.float64), ('damping', np.float64)),
    configure=_configure, axis=_stiff_axis, advance=integrate_nothing,
    search=(SearchRange('stiffness_position', 'stiffness', (0, 1, 2), 1.0, 50.0),))
#: Its section of the gain file.
TOY_GAINS = {'stiffness': [6.0, 6.0, 6.0, 400.0, 400.0, 100.0],
             'damping': [5.0, 5.0, 5.0, 40.0, 40.0, 20.0]}


@pytest.fixture
def toy():
    registry.register(TOY)
    yield TOY
    registry.unregister(TOY.name)


#: The shipped gain file, read before the toy law is registered (a gain file must hold a
#: section for every registered law).
SHIPPED_GAINS = load_gains()


def _gains() -> dict:
    gains = copy.deepcopy(SHIPPED_GAINS)
    gains[TOY.name] = copy.deepcopy(TOY_GAINS)
    return gains


def test_a_law_registered_from_a_test_file_flies_the_closed_loop(toy):
    assert controllers.CONTROLLER_TYPES[-1] == 'toy_pd'
    assert set(gain_rules('toy_pd')) == {'stiffness', 'damping'}
    scenario = scenario_from_dict({
        'name': 'toy', 'duration_s': 6.0, 'physics_dt_s': 0.001, 'control_rate_hz': 250.0,
        'model': 'paper', 'initial_state': {'position_m': [0.0, 0.0, 1.0]},
        'reference': {'type': 'hover', 'position_m': [0.5, -0.3, 1.5]}}, 'toy')
    log, diverged = run_closed_loop(scenario, 'toy_pd', load_vehicle(), _gains())
    assert not diverged
    assert len(log) == 6 * 250 + 1
    # A PD brings the vehicle from 0.76 m away to the reference; the surface is its de.
    assert log.position_error_m()[0] > 0.7
    assert log.position_error_m()[-1] < 0.02
    assert np.all(log.k_hat == 0.0) and np.any(log.surface != 0.0)
    assert registry.search_space('toy_pd') == [
        {'name': 'stiffness_position', 'gain': 'stiffness', 'axes': [0, 1, 2], 'low': 1.0,
         'high': 50.0}]
    assert '| toy_pd | `damping` (per axis) | damping > 0 |' in registry.gains_table()


def test_its_gains_are_checked_by_its_own_rules(toy):
    gains = _gains()
    gains['toy_pd']['damping'][4] = -1.0
    with pytest.raises(GainError, match=r'toy_pd.damping\[4\] = -1 breaks the rule damping > 0'):
        make_controller('toy_pd', load_vehicle(), gains, 0.004)
    del gains['toy_pd']
    with pytest.raises(GainError, match='toy_pd: missing section'):
        make_controller('toy_pd', load_vehicle(), gains, 0.004)


def test_an_unregistered_law_is_no_controller_type():
    assert 'toy_pd' not in controllers.CONTROLLER_TYPES
    with pytest.raises(GainError, match="controller_type = 'toy_pd': must be one of anfitsmc"):
        make_controller('toy_pd', load_vehicle(), _gains(), 0.004)


def test_two_laws_with_one_gain_record_are_refused(toy):
    twin = registry.Law(name='toy_twin', title='', gains=TOY.gains, record=TOY.record,
                        configure=_configure, axis=_stiff_axis, advance=integrate_nothing)
    with pytest.raises(GainError, match='its gain record equals that of toy_pd'):
        registry.register(twin)
    assert 'toy_twin' not in registry.names()


def test_the_gains_table_in_the_docs_is_the_registry_s():
    text = (DOCS / 'CONTROLLERS.md').read_text(encoding='utf-8')
    assert registry.names() == ('anfitsmc', 'tsmc', 'ftsmc', 'pid', 'se3')
    assert registry.gains_table() in text
