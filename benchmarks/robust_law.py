# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""ANFITSMC gain variants beyond the nominal world: the tables of docs/CONTROLLERS.md#robust-law.

    python benchmarks/robust_law.py paper|motor_loss|mismatch [--variants NAME ...]

``paper``: phase RMSEs on the disturbed paper scenario (250 Hz). ``motor_loss``: the largest
loss of motor 1 (from 5 s, ``config/scenarios/motor_loss.yaml``) the helix is still tracked
with, bisected to 0.5 % at 100, 250 and 1000 Hz ("tracks": not diverged and the position error
under 1 m from 5 s on). ``mismatch``: the rigid-body helix with a plant 1.3 times heavier and
with 1.3 times the inertia of the controller's model: RMSEs, sigma_hat peaks and the tilt-clamp
share. Batch simulator only; a few minutes of one core for ``motor_loss``.
"""
from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from anfitsmc_ros.core.batch import run_closed_loop  # noqa: E402
from anfitsmc_ros.core.config import config_dir, load_yaml  # noqa: E402
from anfitsmc_ros.core.controllers import load_gains  # noqa: E402
from anfitsmc_ros.core.metrics import compute_metrics  # noqa: E402
from anfitsmc_ros.core.scenario import scenario_from_dict  # noqa: E402

SCENARIOS = config_dir() / 'scenarios'
TRACKED_M = 1.0         # "tracks": position error under this from the fault on
FAULT_S = 5.0


def _with(gains: dict, **anfitsmc) -> dict:
    out = copy.deepcopy(gains)
    out['anfitsmc'].update(anfitsmc)
    return out


def variants() -> dict[str, dict]:
    """Gain sets by name: Table 2, raised attitude eta, and the shipped robust file."""
    table2 = load_gains(config_dir() / 'controller_table2.yaml')
    out = {'table2': table2}
    for eta in (25.0, 50.0, 100.0, 200.0):
        out[f'eta{eta:g}'] = _with(table2, eta=table2['anfitsmc']['eta'][:3] + [eta] * 3)
    out['robust'] = load_gains(config_dir() / 'controller_robust.yaml')
    no_aw = copy.deepcopy(out['robust'])
    no_aw['allocation']['anti_windup_per_channel'] = False
    out['robust_joint_aw'] = no_aw
    out['eta200_aw'] = copy.deepcopy(out['eta200'])
    out['eta200_aw']['allocation']['anti_windup_per_channel'] = True
    return out


def scenario(name: str, rate_hz: float = 250.0, **changes):
    """Load a scenario file of config/scenarios with top-level keys replaced."""
    data = load_yaml(SCENARIOS / f'{name}.yaml')
    data.update(control_rate_hz=rate_hz, **changes)
    return scenario_from_dict(data)


def tracks(gains: dict, loss: float, rate_hz: float) -> bool:
    """Whether motor 1 losing ``loss`` of its effectiveness from 5 s leaves the helix kept."""
    flight = scenario('motor_loss', rate_hz, motor_faults=[
        {'start_s': FAULT_S, 'motor': 1, 'effectiveness': 1.0 - loss}])
    log, diverged = run_closed_loop(flight, 'anfitsmc', gains=gains)
    if diverged:
        return False
    return float(np.max(log.position_error_m()[log.stamp_s >= FAULT_S])) < TRACKED_M


def tolerated_loss(gains: dict, rate_hz: float, low: float = 0.10, high: float = 0.60,
                   resolution: float = 0.005) -> str:
    """Bisect for the largest tracked loss in [low, high] (assumes one crossing)."""
    if tracks(gains, high, rate_hz):
        return f'>= {high:.0%}'
    if not tracks(gains, low, rate_hz):
        return f'< {low:.0%}'
    while high - low > resolution:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if tracks(gains, middle, rate_hz) else (low, middle)
    return f'{100.0 * low:.1f} %'


def summary(gains: dict, flight) -> str:
    """Phase RMSEs, attitude RMSEs, sigma_hat peaks and the tilt-clamp share of one flight."""
    log, diverged = run_closed_loop(flight, 'anfitsmc', gains=gains)
    if diverged:
        return f'diverged at {log.stamp_s[-1]:.2f} s'
    phases = compute_metrics(log, flight.phases)
    position = ' / '.join(f'{p["rmse_position_m"]:.3f}' for p in phases)
    attitude = ' / '.join(f'{p["rmse_attitude_rad"]:.3f}' for p in phases)
    peaks = ', '.join(f'{v:.2f}' for v in np.max(log.sigma_hat, axis=0))
    tilt = float(np.mean(log.saturated[:, 1]))
    return (f'pos {position} m | att {attitude} rad | sigma_hat peak [{peaks}] | '
            f'tilt clamped {tilt:.1%}')


def main() -> None:
    """Print the chosen table, one line per variant."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('table', choices=('paper', 'motor_loss', 'mismatch'))
    parser.add_argument('--variants', nargs='*')
    args = parser.parse_args()
    chosen = variants()
    for name in args.variants or list(chosen):
        gains = chosen[name]
        if args.table == 'paper':
            line = summary(gains, scenario('paper'))
        elif args.table == 'mismatch':
            line = summary(gains, scenario('motor_loss', motor_faults=[], plant_vehicle={
                'scale': {'mass_kg': 1.3, 'inertia_kgm2': [1.3, 1.3, 1.3]}}))
        else:
            line = ' | '.join(f'{rate:g} Hz: {tolerated_loss(gains, rate)}'
                              for rate in (100.0, 250.0, 1000.0))
        print(f'{name:16s} {line}', flush=True)


if __name__ == '__main__':
    main()
