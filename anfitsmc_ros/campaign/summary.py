# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The campaign summary: success rate with its Wilson interval, per-phase RMSE percentiles.

Also the binning of a drawn quantity, the tolerated fault and the paired McNemar comparison, so
the summary and the report compute them one way. Shape and rules: docs/CAMPAIGNS.md.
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
SUMMARY_NAME = 'summary.json'
#: Most bins per drawn quantity.
MAX_BINS = 10
#: Fewest samples a bin needs to be drawn in the report and to count for the tolerated fault.
MIN_BIN_SAMPLES = 5
#: The success rate a fault size must keep to be tolerated.
TOLERATED_SUCCESS = 0.9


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


def sample_values(rows: list[dict], name: str) -> np.ndarray:
    """Return one value of column ``name`` per sample id, in id order.

    Every controller flies the same drawn cases, so the bins of a quantity are computed over
    the samples, not over the (controller, sample) rows: a value drawn once counts once.
    """
    by_sample = {int(row['sample']): float(row[name]) for row in rows}
    return np.array([by_sample[i] for i in sorted(by_sample)], dtype=float)


def quantity_bins(values) -> list[tuple[float, float]]:
    """Return the bins ``[(low, high), ...]`` (ascending) of one drawn quantity's values.

    With ``n`` values: a quantity of at most :data:`MAX_BINS` distinct values and on average
    at least :data:`MIN_BIN_SAMPLES` samples per value gets one bin per value (``low ==
    high``: a ``choice`` such as the failed motor). Otherwise ``k = min(MAX_BINS, n //
    MIN_BIN_SAMPLES)`` bins of equal counts, between the ``j / k`` quantiles (numpy's linear
    interpolation; repeated edges merged); each bin is ``[low, high)``, the last ``[low,
    high]``. Fewer than ``MIN_BIN_SAMPLES`` values give no bin.

    Parameters
    ----------
    values : array_like
        One value per sample (:func:`sample_values`), finite.
    """
    array = np.asarray(values, dtype=float)
    distinct = np.unique(array)
    if distinct.size <= MAX_BINS and array.size >= MIN_BIN_SAMPLES * distinct.size:
        return [(float(v), float(v)) for v in distinct]
    count = min(MAX_BINS, array.size // MIN_BIN_SAMPLES)
    if count < 1:
        return []
    # At least two distinct values here (one value with n >= 5 is a discrete bin above).
    edges = np.unique(np.quantile(array, np.linspace(0.0, 1.0, count + 1)))
    return [(float(a), float(b)) for a, b in zip(edges[:-1], edges[1:])]


def bin_members(values, bins: list[tuple[float, float]]) -> list[np.ndarray]:
    """Return, per bin of :func:`quantity_bins`, the mask of ``values`` that fall in it."""
    array = np.asarray(values, dtype=float)
    masks = []
    for index, (low, high) in enumerate(bins):
        if low == high:
            masks.append(array == low)
        elif index == len(bins) - 1:
            masks.append((array >= low) & (array <= high))
        else:
            masks.append((array >= low) & (array < high))
    return masks


def binned_success(rows: list[dict], name: str,
                   bins: list[tuple[float, float]]) -> list[dict]:
    """Return the success rate of ``rows`` (one controller's) in each bin of quantity ``name``.

    Each entry: ``{low, high, samples, successes, success_rate (None if empty), success_ci95
    (Wilson), drawn (samples >= MIN_BIN_SAMPLES)}``.
    """
    values = np.array([float(row[name]) for row in rows], dtype=float)
    success = np.array([bool(row['success']) for row in rows], dtype=bool)
    out = []
    for (low, high), mask in zip(bins, bin_members(values, bins)):
        samples, successes = int(mask.sum()), int(success[mask].sum())
        out.append({'low': low, 'high': high, 'samples': samples, 'successes': successes,
                    'success_rate': successes / samples if samples else None,
                    'success_ci95': list(wilson_interval(successes, samples)),
                    'drawn': samples >= MIN_BIN_SAMPLES})
    return out


def tolerated_fault(binned: list[dict], fault: str,
                    threshold: float = TOLERATED_SUCCESS) -> dict:
    """Return the largest fault size up to which every bin keeps a success rate >= threshold.

    The bins (:func:`binned_success`) are walked from the healthy end: up from the lowest for
    a fault that grows with the value (``fault='increasing'``), down from the highest for one
    that grows as the value falls (``'decreasing'``, an effectiveness). The walk stops at the
    first bin with fewer than :data:`MIN_BIN_SAMPLES` samples or a success rate below the
    threshold; the tolerated size is the far edge of the last bin passed (its upper edge,
    or its lower edge when decreasing). ``value`` is None when the first bin already fails;
    ``every_bin_passed`` says that the campaign drew no size the law did not tolerate (the
    value is then a lower bound).
    """
    if fault not in ('increasing', 'decreasing'):
        raise ValueError(f"fault must be 'increasing' or 'decreasing', got {fault!r}")
    ordered = binned if fault == 'increasing' else binned[::-1]
    value = None
    passed = 0
    for entry in ordered:
        if not entry['drawn'] or entry['success_rate'] < threshold:
            break
        value = entry['high'] if fault == 'increasing' else entry['low']
        passed += 1
    return {'value': value, 'every_bin_passed': bool(ordered) and passed == len(ordered)}


def tolerated_faults(rows: list[dict], controllers: list[str],
                     faults: dict[str, str]) -> dict[str, dict]:
    """Return ``{controller: {quantity: tolerated_fault(...)}}`` for the fault quantities.

    Parameters
    ----------
    rows : list of dict
        Every controller's rows (the bins are computed over the samples, the same for all).
    controllers : list of str
    faults : dict
        ``{quantity name: 'increasing' or 'decreasing'}``: the campaign's fault sizes.
    """
    bins = {name: quantity_bins(sample_values(rows, name)) for name in faults}
    out: dict[str, dict] = {}
    for controller in controllers:
        mine = [row for row in rows if row['controller'] == controller]
        out[controller] = {name: tolerated_fault(binned_success(mine, name, bins[name]),
                                                 direction)
                           for name, direction in faults.items()}
    return out


def mcnemar_p_value(only_first: int, only_second: int) -> float:
    """Return the exact two-sided McNemar p-value of a split of discordant pairs.

    Under "neither law keeps more vehicles", each case kept by exactly one of them is that of
    the first with probability 1/2: the p-value is twice the binomial tail of the smaller
    count, capped at 1 (1 when no case is discordant).
    """
    cases = only_first + only_second
    if cases == 0:
        return 1.0
    smaller = min(only_first, only_second)
    tail = sum(math.comb(cases, i) for i in range(smaller + 1)) / 2.0 ** cases
    return min(1.0, 2.0 * tail)


def paired_comparison(rows: list[dict], controllers: list[str]) -> list[dict]:
    """Compare every two laws (in ``controllers`` order) on the cases both flew.

    A case is a row's ``(table, sample)``: ``table`` (optional, default 0) tells apart the
    samples of several campaigns pooled into one list of rows.
    """
    kept: dict = {}
    for row in rows:
        kept.setdefault(row['controller'], {})[(row.get('table', 0), row['sample'])] = \
            bool(row['success'])
    out = []
    for i, first in enumerate(controllers):
        for second in controllers[i + 1:]:
            a, b = kept.get(first, {}), kept.get(second, {})
            common = sorted(set(a) & set(b))
            only_first = sum(1 for case in common if a[case] and not b[case])
            only_second = sum(1 for case in common if b[case] and not a[case])
            out.append({'first': first, 'second': second, 'cases': len(common),
                        'only_first': only_first, 'only_second': only_second,
                        'p_value': mcnemar_p_value(only_first, only_second)})
    return out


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
                    'distribution': q.distribution, **q.params, 'fault': q.fault}
                   for q in campaign.vary],
        'table': TABLE_NAME,
    }, 'controllers': {}}
    faults = {q.name: q.fault for q in campaign.vary if q.fault is not None}
    tolerated = tolerated_faults(rows, controllers, faults)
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
            'tolerated_fault': tolerated[name],
        }
    out['paired'] = paired_comparison(rows, list(controllers))
    return out
