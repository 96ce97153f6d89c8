# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark: flights through ROS 2 with the real node processes (as ``fly`` runs them).

    python benchmarks/bench_ros.py [--repeat 3] [--real-time-s 10] [--domain-id 77]
                                   [--rt-priority 20]

1. Lockstep speed: the paper scenario (20 s, control 250 Hz, RK4 1 kHz) in lockstep, with and
   without the recorder; median wall time and real-time factor (goal >= 4x,
   docs/SYSTEM_RULES.md#performance-goals).
2. Real time at 250 Hz: odometry -> command latency p50 / p99 / max as the plant measures it
   (publish of odometry to receipt of the answering cmd_wrench, steady clock) and the share of
   missed control periods (goal p99 <= 2 ms, < 0.1 % missed).

Each is measured at normal priority and with plant_sim and controller SCHED_FIFO
(``fly --rt-priority``; needs root or CAP_SYS_NICE). Prints the medians and the machine.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from anfitsmc_ros.core.scenario import load_scenario  # noqa: E402
from anfitsmc_ros.flight.processes import child_env  # noqa: E402
from anfitsmc_ros.flight.simulated_flight import fly_one  # noqa: E402
from anfitsmc_ros.core.scenario import scenario_path  # noqa: E402


def _cut(scenario_file: Path, duration_s: float, out: Path) -> Path:
    text = scenario_file.read_text()
    lines = [f'duration_s: {duration_s}' if line.startswith('duration_s:') else line
             for line in text.splitlines() if not line.startswith('phases:')]
    out.write_text('\n'.join(lines) + '\n')
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--real-time-s', type=float, default=10.0,
                        help='length of the real-time flight (s)')
    parser.add_argument('--domain-id', type=int, default=77)
    parser.add_argument('--skip-real-time', action='store_true')
    parser.add_argument('--rt-priority', type=int, default=20,
                        help='SCHED_FIFO priority of the second set of runs (0: skip them)')
    args = parser.parse_args(argv)
    print(f'machine: {platform.platform()}, {platform.processor() or platform.machine()}, '
          f'{os.cpu_count()} CPUs, Python {platform.python_version()}')
    env = child_env(args.domain_id)
    paper_file = scenario_path('paper').resolve()
    paper = load_scenario(paper_file)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        configs = [(True, 0), (False, 0)]
        if args.rt_priority:
            configs += [(True, args.rt_priority), (False, args.rt_priority)]
        for record, priority in configs:
            label = (f'{"with" if record else "without"} recorder, '
                     + (f'SCHED_FIFO {priority}' if priority else 'normal priority'))
            factors, walls, late = [], [], []
            for i in range(args.repeat):
                result = fly_one(paper, paper_file, 'anfitsmc', tmp / f'lock{record}{priority}{i}',
                                 env, record=record, quiet=True, rt_priority=priority)
                factors.append(result.summary['real_time_factor'])
                walls.append(result.summary['wall_s'])
                late.append(result.summary['late_commands'])
            print(f'lockstep paper 20 s, anfitsmc, {label}: median wall '
                  f'{statistics.median(walls):.2f} s = {statistics.median(factors):.2f}x real '
                  f'time (runs: {", ".join(f"{f:.2f}x" for f in factors)}; late commands {late})',
                  flush=True)
        if not args.skip_real_time:
            short_file = _cut(paper_file, args.real_time_s, tmp / 'paper_rt.yaml')
            short = load_scenario(short_file)
            for record, priority in configs:
                label = (f'{"with" if record else "without"} recorder, '
                         + (f'SCHED_FIFO {priority}' if priority else 'normal priority'))
                result = fly_one(short, short_file, 'anfitsmc', tmp / f'rt{record}{priority}', env,
                                 real_time=True, record=record, quiet=True, rt_priority=priority)
                s = result.summary
                print(f'real time {args.real_time_s:g} s at {short.control_rate_hz:g} Hz, '
                      f'{label}: '
                      f'latency p50 {s["latency_p50_ms"]:.3f} ms, p99 {s["latency_p99_ms"]:.3f} '
                      f'ms, max {s["latency_max_ms"]:.3f} ms; missed {s["missed_periods"]} of '
                      f'{s["steps"]} periods ({100 * s["missed_share"]:.2f} %), '
                      f'{s["overruns"]} overruns', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
