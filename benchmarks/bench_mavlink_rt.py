# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Real-time MAVLink flights against their lockstep twin: how much the wall clock costs.

    python benchmarks/bench_mavlink_rt.py [--runs 10] [--duration 20] [--busy] [--router]
        [--modes attitude,actuator] [--domain-id 77]

Flies ``--runs`` real-time ``fly --mavlink --real-time`` flights (PX4 profile) per bridge mode
(attitude, actuator) of the paper helix cut to ``--duration`` s (20 s: the whole scenario),
optionally with one extra CPU-burning process beside them (``--busy``), and prints per run the
position RMSE of each phase with its ratio to the lockstep twin's (``sim --autopilot px4
--bridge-mode MODE``, which a lockstep flight equals) and the timing counters of the bridge and
the controller at the end of the flight (the bag's ``/diagnostics``); per phase the median RMSE,
its ratio and how many runs were within ``RATIO_GOAL`` of the twin; and how many diverged.
``--router`` flies every run through MAVProxy between bridge and vehicle (``fly --mavlink
--router mavproxy``, the companion-computer set-up); the twin has no router, since a lockstep
flight through it equals the direct one. ``--modes`` picks the bridge modes flown.
"""
from __future__ import annotations

import argparse
import multiprocessing
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from anfitsmc_ros.core.config import config_dir  # noqa: E402
from anfitsmc_ros.core.metrics import compute_metrics  # noqa: E402
from anfitsmc_ros.core.scenario import load_scenario  # noqa: E402
from anfitsmc_ros.flight.mavlink_flight import BridgeGaveUp, fly_mavlink  # noqa: E402
from anfitsmc_ros.flight.processes import ChildFailed, child_env  # noqa: E402
from anfitsmc_ros.mavlink.twin import run_mavlink_twin  # noqa: E402

MODES = ('attitude', 'actuator')
#: A run is "within" the goal when its phase RMSE is at most this times the twin's.
RATIO_GOAL = 1.5
#: The end-of-flight counters shown per run: (status name ends with, key).
COUNTERS = (('mavlink_bridge', 'telemetry_late'), ('mavlink_bridge', 'telemetry_missed'),
            ('mavlink_bridge', 'commands_dropped'), ('controller', 'odometry_late'),
            ('controller', 'odometry_gap_held'))


def helix_cut(folder: Path, duration_s: float) -> Path:
    """Write the paper scenario cut to ``duration_s`` (two equal phases) into ``folder``."""
    data = yaml.safe_load((config_dir() / 'scenarios' / 'paper.yaml').read_text())
    data.update(name='helix_cut', duration_s=duration_s,
                phases=[[0.0, duration_s / 2], [duration_s / 2, duration_s]])
    path = folder / 'helix_cut.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def last_counters(bag_dir: Path | None) -> str:
    """Return the last value of each of :data:`COUNTERS` in the bag's ``/diagnostics``.

    '' if the flight left no bag.
    """
    if bag_dir is None:
        return ''
    from anfitsmc_ros.bag.read import BagError, read_messages
    try:
        messages = read_messages(bag_dir, '/diagnostics')
    except BagError as err:
        return f'(no diagnostics: {err})'
    found: dict[str, str] = {}
    for _, array in messages:
        for status in array.status:
            for owner, key in COUNTERS:
                if status.name.endswith(owner) or f'{owner}:' in status.name:
                    for pair in status.values:
                        if pair.key == key:
                            found[key] = pair.value
    return ', '.join(f'{key} {found[key]}' for _, key in COUNTERS if key in found)


def _burn(seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit status."""
    cli = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    cli.add_argument('--runs', type=int, default=10, help='real-time flights per mode')
    cli.add_argument('--duration', type=float, default=20.0, help='flight length (s)')
    cli.add_argument('--busy', action='store_true', help='one CPU-burning process beside')
    cli.add_argument('--router', action='store_true',
                     help='fly through MAVProxy between bridge and vehicle')
    cli.add_argument('--modes', default=','.join(MODES),
                     help=f'comma-separated bridge modes to fly (default {",".join(MODES)})')
    cli.add_argument('--domain-id', type=int, default=77)
    args = cli.parse_args(argv)
    modes = [m for m in args.modes.split(',') if m]
    unknown = sorted(set(modes) - set(MODES))
    if unknown or not modes:
        cli.error(f'--modes: {", ".join(unknown) or "none"} not among {", ".join(MODES)}')
    router = 'mavproxy' if args.router else None
    env = child_env(args.domain_id)
    print(f'machine: {platform.node()}, {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.1f}; {args.runs} runs per mode, {args.duration:g} s, '
          f'busy={args.busy}, router={router}', flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = helix_cut(folder, args.duration)
        scenario = load_scenario(path)
        for mode in modes:
            twin_log, _ = run_mavlink_twin(path, 'anfitsmc', 'px4', mode)
            twin = [p['rmse_position_m'] for p in compute_metrics(twin_log, scenario.phases)]
            rmse: list[list[float]] = [[] for _ in twin]
            diverged = 0
            for run in range(args.runs):
                burner = None
                if args.busy:
                    burner = multiprocessing.get_context('spawn').Process(
                        target=_burn, args=(args.duration + 60.0,))
                    burner.start()
                try:
                    result = fly_mavlink(scenario, path, 'anfitsmc', folder / f'{mode}{run}',
                                         env, quiet=True, mode=mode, lockstep=False,
                                         timeout_s=args.duration + 60.0, router=router)
                    entry = result.metrics['anfitsmc']
                except (ChildFailed, BridgeGaveUp, TimeoutError, KeyError) as err:
                    # a failsafe mid-flight (the bridge gave up) is a failed run, not the end
                    print(f'{mode} run {run}: failed: {err}', flush=True)
                    diverged += 1
                    continue
                finally:
                    if burner is not None:
                        burner.terminate()
                        burner.join()
                diverged += bool(entry['diverged'])
                phases = [phase['rmse_position_m'] for phase in entry['phases'][:len(twin)]]
                for index, value in enumerate(phases):
                    rmse[index].append(value)
                ratios = ', '.join(f'{v:.3f} m ({v / t:.2f}x)' for v, t in zip(phases, twin))
                print(f'{mode} run {run}: {"DIVERGED " if entry["diverged"] else ""}'
                      f'{ratios}; {last_counters(result.bag_dir)}; load average '
                      f'{os.getloadavg()[0]:.1f}', flush=True)
            for index, (start_s, end_s) in enumerate(scenario.phases):
                values = rmse[index]
                median = statistics.median(values) if values else float('nan')
                within = sum(v <= RATIO_GOAL * twin[index] for v in values)
                print(f'{mode:9} phase [{start_s:g}, {end_s:g}]: real-time median RMSE '
                      f'{median:.3f} m, lockstep twin {twin[index]:.3f} m, ratio '
                      f'{median / twin[index]:.2f}; within {RATIO_GOAL:g}x of the twin: '
                      f'{within} of {args.runs}', flush=True)
            print(f'{mode:9} diverged or failed: {diverged} of {args.runs}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
