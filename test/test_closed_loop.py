"""The paper scenario through the batch simulator: ANFITSMC at 100, 250 and 1000 Hz, and every
baseline, on the disturbed flight (CONTROL.md §7)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import config_dir
from anfitsmc_ros.core.controllers import load_gains
from anfitsmc_ros.core.metrics import compute_metrics
from anfitsmc_ros.core.scenario import load_scenario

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
    # faults: every phase well under 0.5 m (CONTROL.md: ~0.1 m for a correct implementation).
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
