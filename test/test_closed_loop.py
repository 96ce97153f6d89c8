# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The paper scenario through the batch simulator, and ANFITSMC under faults beyond it.

ANFITSMC at 100, 250 and 1000 Hz, and every baseline, on the disturbed flight
(docs/CONTROL_LAW.md#paper-scenario); ANFITSMC under actuator faults beyond it.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import config_dir, load_yaml
from anfitsmc_ros.core.controllers import load_gains
from anfitsmc_ros.core.metrics import compute_metrics
from anfitsmc_ros.core.scenario import load_scenario, scenario_from_dict

PAPER = load_scenario(config_dir() / 'scenarios' / 'paper.yaml')


def fly(name: str, rate_hz: float):
    scenario = dataclasses.replace(PAPER, control_rate_hz=rate_hz)
    log, diverged = run_closed_loop(scenario, name)
    return log, diverged, compute_metrics(log, scenario.phases)


@pytest.mark.parametrize('rate_hz', [100.0, 250.0, 1000.0])
def test_anfitsmc_flies_the_disturbed_paper_scenario_at_every_rate(rate_hz):
    log, diverged, phases = fly('anfitsmc', rate_hz)
    assert not diverged
    assert len(log) == int(round(PAPER.duration_s * rate_hz)) + 1
    assert [(p['start_s'], p['end_s']) for p in phases] == [(0.0, 5.0), (5.0, 10.0), (10.0, 20.0)]
    rmse = [p['rmse_position_m'] for p in phases]
    # Start-up (at rest, 3 m/s behind the helix), then disturbances, then disturbances and
    # faults: every phase well under 0.5 m (~0.1 m for a correct implementation,
    # docs/CONTROL_LAW.md#metrics-and-phases).
    assert max(rmse) < 0.5, rmse
    assert rmse[1] < 0.15 and rmse[2] < 0.25, rmse
    assert max(p['max_position_error_m'] for p in phases[1:]) < 0.5
    # Projection keeps the estimates in their bounds through the whole flight.
    gains = load_gains()['anfitsmc']
    assert np.all(log.k_hat >= 0.0) and np.all(log.k_hat <= np.array(gains['k_max']) + 1e-12)
    assert np.all(log.sigma_hat >= 0.0)
    assert np.all(log.sigma_hat <= np.array(gains['sigma_max']) + 1e-12)
    assert np.all(np.isfinite(log.inputs))


@pytest.mark.parametrize('rate_hz', [100.0, 250.0, 1000.0])
@pytest.mark.parametrize('name', ['tsmc', 'ftsmc', 'pid'])
def test_every_baseline_stays_bounded_on_the_disturbed_paper_scenario(name, rate_hz):
    log, diverged, phases = fly(name, rate_hz)
    assert not diverged
    assert np.all(np.isfinite(log.inputs))
    for phase in phases:
        assert phase['rmse_position_m'] < 0.5, (name, phase)
        assert phase['max_position_error_m'] < 1.5, (name, phase)
    # Baselines do not adapt.
    assert np.all(log.k_hat == 0.0) and np.all(log.sigma_hat == 0.0)


# Actuator faults beyond the paper's scenario (docs/CONTROLLERS.md): Table 2's attitude loop
# carries a constant torque fault f in its surface, s ~ -(f/I)/h with h = 7, so the attitude
# error must hold it until the integral takes over; the tracking bound measured by bisection is
# +0.088 N*m of pitch torque on the paper model and 8 % loss of motor 1 on the rigid body.
MOTOR_LOSS = load_scenario(config_dir() / 'scenarios' / 'motor_loss.yaml')
FAULT_TOLERANT = load_gains(config_dir() / 'controller_fault_tolerant.yaml')
TABLE2 = load_gains(config_dir() / 'controller_table2.yaml')


def paper_with_pitch_fault(fault_nm: float, rate_hz: float = 250.0):
    """Build the disturbed paper scenario plus a constant pitch-torque fault from 5 s."""
    data = load_yaml(config_dir() / 'scenarios' / 'paper.yaml')
    data.update(control_rate_hz=rate_hz,
                actuator_faults=[{'start_s': 5.0, 'input': 'pitch_torque', 'kind': 'constant',
                                  'amplitude': fault_nm}])
    return scenario_from_dict(data)


def worst_error_after(log, start_s: float) -> float:
    return float(np.max(log.position_error_m()[log.stamp_s >= start_s]))


def test_table2_pitch_fault_bound_is_the_documented_one():
    # Inside the documented bound the helix is kept...
    log, diverged = run_closed_loop(paper_with_pitch_fault(0.075), 'anfitsmc', gains=TABLE2)
    assert not diverged
    assert worst_error_after(log, 5.0) < 1.0
    # ... and at the 0.33 N*m a 30 % motor loss amounts to, Table 2 is lost while the baselines
    # fly on. If this changes, re-measure and update docs/CONTROLLERS.md.
    scenario = paper_with_pitch_fault(0.33)
    _, diverged = run_closed_loop(scenario, 'anfitsmc', gains=TABLE2)
    assert diverged, 'ANFITSMC (Table 2) now survives 0.33 N*m: the documented bound changed'
    for name in ('ftsmc', 'pid'):
        log, diverged = run_closed_loop(scenario, name, gains=TABLE2)
        assert not diverged and worst_error_after(log, 5.0) < 1.0, name
    # The shipped (robustly tuned) ANFITSMC keeps that fault.
    log, diverged = run_closed_loop(scenario, 'anfitsmc')
    assert not diverged and worst_error_after(log, 5.0) < 1.0


@pytest.mark.parametrize('rate_hz', [100.0, 250.0, 1000.0])
def test_fault_tolerant_gains_fly_the_motor_loss_at_every_rate(rate_hz):
    scenario = dataclasses.replace(MOTOR_LOSS, control_rate_hz=rate_hz)
    log, diverged = run_closed_loop(scenario, 'anfitsmc', gains=FAULT_TOLERANT)
    assert not diverged
    phases = compute_metrics(log, scenario.phases)
    assert max(p['rmse_position_m'] for p in phases) < 0.5, phases
    assert worst_error_after(log, 5.0) < 0.5
    assert np.all(np.isfinite(log.inputs))


def test_fault_tolerant_gains_differ_from_table2_only_in_the_attitude_h():
    shipped = TABLE2
    for section, values in shipped.items():
        if section != 'anfitsmc':
            assert FAULT_TOLERANT[section] == values, section
    for key, values in shipped['anfitsmc'].items():
        if key != 'h':
            assert FAULT_TOLERANT['anfitsmc'][key] == values, key
    assert FAULT_TOLERANT['anfitsmc']['h'][:3] == shipped['anfitsmc']['h'][:3]
    assert FAULT_TOLERANT['anfitsmc']['h'][3:] == [16.0 * h for h in shipped['anfitsmc']['h'][3:]]


def test_fault_tolerant_gains_keep_the_paper_scenario_and_a_large_pitch_fault():
    log, diverged = run_closed_loop(PAPER, 'anfitsmc', gains=FAULT_TOLERANT)
    assert not diverged
    rmse = [p['rmse_position_m'] for p in compute_metrics(log, PAPER.phases)]
    assert max(rmse) < 0.5 and rmse[1] < 0.15 and rmse[2] < 0.25, rmse
    log, diverged = run_closed_loop(paper_with_pitch_fault(0.33), 'anfitsmc',
                                    gains=FAULT_TOLERANT)
    assert not diverged
    assert worst_error_after(log, 5.0) < 1.0
