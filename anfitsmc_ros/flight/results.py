# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""What a flight leaves: its result, the metrics from its bag, and the verdicts fly reports.

Metrics come from the bag (``bag.read_flight_log`` + ``core.metrics.compute_metrics``): one
code path for every flight, simulated or through MAVLink. ``metrics.json`` has the batch
simulator's shape (``{controller: {"diverged": bool, "phases": [...]}}``, NaN as null).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from anfitsmc_ros.core.metrics import json_safe
from anfitsmc_ros.core.scenario import Scenario, disturbance_onset_s

#: The position error (m) past which a flight has failed, from the first disturbance on.
DEFAULT_MAX_ERROR_M = 2.0


@dataclass
class FlightResult:
    """What one flight produced.

    ``error_bound`` (with a bag): ``{'bound_m', 'from_s', 'max_error_m', 'at_s', 'exceeded'}``,
    the worst position error from the scenario's first disturbance or fault on (from 0 when it
    has none) against the bound.
    """

    controller: str
    out_dir: Path
    bag_dir: Path | None
    summary: dict = field(default_factory=dict)
    metrics: dict | None = None   # {controller: {'diverged', 'phases', 'end_time_s', 'steps'}}
    error_bound: dict | None = None


def metrics_from_bag(bag_dir: Path, scenario: Scenario, controller: str, summary: dict,
                     max_error_m: float = DEFAULT_MAX_ERROR_M) -> tuple[dict, dict]:
    """Read ``({controller: {'diverged', 'phases', 'end_time_s', 'steps'}}, bound)``."""
    from anfitsmc_ros.bag import INTERNALS_TOPIC, read_flight_log, topic_counts
    from anfitsmc_ros.core.metrics import (FlightLog, compute_metrics, is_diverged,
                                           worst_position_error)
    recorded = sum(count for topic, count in topic_counts(bag_dir).items()
                   if topic.endswith('/' + INTERNALS_TOPIC))
    # A flight that diverged at its first step has no controller step in the bag: an empty
    # log, a diverged flight (exit 3), not an unreadable bag.
    log = read_flight_log(bag_dir) if recorded else FlightLog.from_internals([])
    diverged = bool(summary.get('diverged', False)) or len(log) == 0 or is_diverged(log)
    metrics = {controller: {'diverged': diverged,
                            'phases': compute_metrics(log, scenario.phases),
                            'end_time_s': float(log.stamp_s[-1]) if len(log) else 0.0,
                            'steps': len(log)}}
    onset_s = disturbance_onset_s(scenario)
    from_s = 0.0 if onset_s is None else onset_s
    worst_m, at_s = worst_position_error(log, from_s)
    bound = {'bound_m': max_error_m, 'from_s': from_s, 'max_error_m': worst_m, 'at_s': at_s,
             'exceeded': bool(worst_m > max_error_m)}      # NaN (no samples): not exceeded
    return metrics, bound


def write_metrics(result: FlightResult, scenario: Scenario,
                  max_error_m: float = DEFAULT_MAX_ERROR_M) -> None:
    """Fill ``result.metrics`` and ``result.error_bound`` from its bag, if any.

    ``metrics.json`` is written beside the bag.
    """
    if result.bag_dir is None:
        return
    result.metrics, result.error_bound = metrics_from_bag(
        result.bag_dir, scenario, result.controller, result.summary, max_error_m)
    shaped = {name: {'diverged': entry['diverged'], 'phases': entry['phases']}
              for name, entry in result.metrics.items()}
    (result.out_dir / 'metrics.json').write_text(
        json.dumps(json_safe(shaped), indent=1, allow_nan=False) + '\n', encoding='utf-8')


def print_summary(result: FlightResult) -> None:
    """Counters of the plant and, in real time, the latency figures."""
    s = result.summary
    if not s:
        return
    factor = s.get('real_time_factor')      # null in the summary when not measurable
    line = (f'{result.controller}: {s.get("mode")} {s.get("t_s", 0):g} s simulated in '
            f'{s.get("wall_s", 0):.2f} s wall ({math.nan if factor is None else factor:.2f}x '
            f'real time), {s.get("late_commands", 0)} late commands')
    if s.get('mode') == 'real_time':
        def ms(key: str) -> str:
            value = s.get(key)
            return 'n/a' if value is None else f'{value:.3f} ms'
        line += (f', latency p50 {ms("latency_p50_ms")}, p99 {ms("latency_p99_ms")}, max '
                 f'{ms("latency_max_ms")}, {s.get("missed_periods", 0)} '
                 f'missed periods of {s.get("steps", 0)}')
    print(line)


def diverged_controllers(results: Sequence[FlightResult]) -> list[str]:
    """List the controllers whose flight diverged: as its metrics say, else as the plant said."""
    names = []
    for result in results:
        if result.metrics:
            diverged = any(entry['diverged'] for entry in result.metrics.values())
        else:
            diverged = bool(result.summary.get('diverged', False))
        if diverged:
            names.append(result.controller)
    return names


def over_error_bound(results: Sequence[FlightResult]) -> list[str]:
    """One line per flight (not diverged) whose position error passed its bound."""
    diverged = set(diverged_controllers(results))
    lines = []
    for result in results:
        bound = result.error_bound
        if bound and bound['exceeded'] and result.controller not in diverged:
            lines.append(f'the flight with {result.controller} passed the error bound: '
                         f'{bound["max_error_m"]:.3g} m position error at '
                         f'{bound["at_s"]:.2f} s (bound {bound["bound_m"]:g} m from '
                         f'{bound["from_s"]:g} s, --max-error-m)')
    return lines
