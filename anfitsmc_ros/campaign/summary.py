# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The campaign summary: success rate with its Wilson interval, per-phase RMSE percentiles.

Shape (docs/CAMPAIGNS.md#the-summary)::

    {"campaign": {name, file, scenario, samples, seed, controllers, success, varied, table},
     "controllers": {name: {"samples", "successes", "success_rate", "success_ci95": [lo, hi],
                            "diverged", "phases": [{start_s, end_s, flights,
                            "rmse_position_m": {p50, p90, p99, max}}, ...],
                            "worst": [sample ids]}}}

Percentiles are numpy's linear interpolation over the flights that did not diverge
(``flights`` says how many); with none they are null.
"""
from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from anfitsmc_ros.campaign.columns import phase_column
from anfitsmc_ros.campaign.spec import Campaign

#: The two-sided 95 % standard normal quantile, Phi^-1(0.975).
Z_95 = 1.959963984540054
#: How many sample ids ``worst`` lists per controller.
WORST_COUNT = 5
TABLE_NAME = 'samples.csv'


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Return the Wilson score interval of a binomial proportion.

    ``(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` with ``p = successes/n``;
    ``(0, 1)`` for no trials. Unlike the normal approximation it stays inside [0, 1] and is
    not empty at 0 % or 100 %.
    """
    if trials <= 0:
        return 0.0, 1.0
    if not 0 <= successes <= trials:
        raise ValueError(f'successes must be within 0..{trials}, got {successes}')
    p = successes / trials
    z2n = z * z / trials
    center = p + z2n / 2.0
    half = z * math.sqrt(p * (1.0 - p) / trials + z2n / (4.0 * trials))
    return max(0.0, (center - half) / (1.0 + z2n)), min(1.0, (center + half) / (1.0 + z2n))


def percentiles(values) -> dict:
    """Return ``{p50, p90, p99, max}`` of ``values`` (None each when there are none)."""
    array = np.asarray(values, dtype=float)
    if array.size == 0:
        return {'p50': None, 'p90': None, 'p99': None, 'max': None}
    p50, p90, p99 = np.percentile(array, [50.0, 90.0, 99.0])
    return {'p50': float(p50), 'p90': float(p90), 'p99': float(p99),
            'max': float(np.max(array))}


def worst_samples(rows: list[dict], count: int = WORST_COUNT) -> list[int]:
    """Return the ids of the worst flights: diverged first (earliest first), then by error.

    The error is the success rule's maximum position error; ties go to the lower id.
    """
    def badness(row: dict) -> tuple:
        error_m = row['max_position_error_after_from_m']
        if row['diverged']:
            return (0, row['diverged_at_s'], row['sample'])
        return (1, -error_m if math.isfinite(error_m) else -math.inf, row['sample'])
    return [row['sample'] for row in sorted(rows, key=badness)[:count]]


def summarize(campaign: Campaign, controllers: list[str], rows: list[dict]) -> dict:
    """Return the summary of a finished campaign (rows as :func:`outcome.fly_case` gives)."""
    out: dict = {'campaign': {
        'name': campaign.name,
        'file': campaign.source,
        'scenario': campaign.scenario_path,
        'samples': campaign.samples,
        'seed': campaign.seed,
        'controllers': list(controllers),
        'success': asdict(campaign.success),
        'varied': [{'name': q.name, 'unit': q.unit, 'at': list(q.at),
                    'distribution': q.distribution, **q.params} for q in campaign.vary],
        'table': TABLE_NAME,
    }, 'controllers': {}}
    for name in controllers:
        mine = [row for row in rows if row['controller'] == name]
        successes = sum(1 for row in mine if row['success'])
        flown = [row for row in mine if not row['diverged']]
        low, high = wilson_interval(successes, len(mine))
        phases = []
        for index, (start_s, end_s) in enumerate(campaign.phases):
            column = phase_column(index, 'rmse_position_m')
            phases.append({'start_s': start_s, 'end_s': end_s, 'flights': len(flown),
                           'rmse_position_m': percentiles([row[column] for row in flown])})
        out['controllers'][name] = {
            'samples': len(mine),
            'successes': successes,
            'success_rate': successes / len(mine) if mine else None,
            'success_ci95': [low, high],
            'diverged': len(mine) - len(flown),
            'phases': phases,
            'worst': worst_samples(mine),
        }
    return out
