# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Real-time MAVLink flights against their lockstep twin: how much the wall clock costs.

    python benchmarks/bench_mavlink_rt.py [--runs 5] [--duration 10] [--busy] [--domain-id 77]

Flies ``--runs`` real-time ``fly --mavlink --real-time`` flights (PX4 profile) per bridge mode
(attitude, actuator) of the paper helix cut to ``--duration`` s, optionally with one extra
CPU-burning process beside them (``--busy``), and prints per phase the median position RMSE,
its ratio to the lockstep twin's (``sim --autopilot px4 --bridge-mode MODE``, which a lockstep
flight equals) and how many runs diverged. ``--router`` is the hook for flying through a
MAVLink router between bridge and vehicle: not available yet (it exits 2).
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
from anfitsmc_ros.flight.mavlink_flight import fly_mavlink  # noqa: E402
from anfitsmc_ros.flight.processes import ChildFailed, child_env  # noqa: E402
from anfitsmc_ros.mavlink.twin import run_mavlink_twin  # noqa: E402

MODES = ('attitude', 'actuator')


def helix_cut(folder: Path, duration_s: float) -> Path:
    """Write the paper scenario cut to ``duration_s`` (two equal phases) into ``folder``."""
    data = yaml.safe_load((config_dir() / 'scenarios' / 'paper.yaml').read_text())
    data.update(name='helix_cut', duration_s=duration_s,
                phases=[[0.0, duration_s / 2], [duration_s / 2, duration_s]])
    path = folder / 'helix_cut.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _burn(seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit status."""
    cli = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    cli.add_argument('--runs', type=int, default=5, help='real-time flights per mode')
    cli.add_argument('--duration', type=float, default=10.0, help='flight length (s)')
    cli.add_argument('--busy', action='store_true', help='one CPU-burning process beside')
    cli.add_argument('--router', action='store_true',
                     help='fly through a MAVLink router (hook; not available yet)')
    cli.add_argument('--domain-id', type=int, default=77)
    args = cli.parse_args(argv)
    if args.router:
        print('bench_mavlink_rt: --router: no router integration yet', file=sys.stderr)
        return 2
    env = child_env(args.domain_id)
    print(f'machine: {platform.node()}, {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.1f}; {args.runs} runs per mode, {args.duration:g} s, '
          f'busy={args.busy}', flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = helix_cut(folder, args.duration)
        scenario = load_scenario(path)
        for mode in MODES:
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
                                         timeout_s=args.duration + 60.0)
                    entry = result.metrics['anfitsmc']
                except (ChildFailed, TimeoutError, KeyError) as err:
                    print(f'{mode} run {run}: failed: {err}', flush=True)
                    diverged += 1
                    continue
                finally:
                    if burner is not None:
                        burner.terminate()
                        burner.join()
                diverged += bool(entry['diverged'])
                for index, phase in enumerate(entry['phases'][:len(twin)]):
                    rmse[index].append(phase['rmse_position_m'])
            for index, (start_s, end_s) in enumerate(scenario.phases):
                values = rmse[index]
                median = statistics.median(values) if values else float('nan')
                print(f'{mode:9} phase [{start_s:g}, {end_s:g}]: real-time median RMSE '
                      f'{median:.3f} m (runs {", ".join(f"{v:.3f}" for v in values)}), '
                      f'lockstep twin {twin[index]:.3f} m, ratio {median / twin[index]:.2f}',
                      flush=True)
            print(f'{mode:9} diverged or failed: {diverged} of {args.runs}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
