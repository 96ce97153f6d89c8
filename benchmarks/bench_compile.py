# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The kernels' compile from an empty cache, part by part: what core.warm's estimates quote.

    NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/bench_compile.py controller [--laws a,b]
    NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/bench_compile.py plant
    NUMBA_CACHE_DIR=DIR python benchmarks/bench_compile.py loop    # DIR: both of those in it

Runs a part's warm-up (core.warm) in this process, law by law for the update, and prints the
wall time and the CPU time (``time.process_time``) of each, with the load average: the CPU
time is what the part takes on an idle core (``COMPILE_ESTIMATE_S``). Without an empty
``NUMBA_CACHE_DIR`` it measures loading the cache instead, and says so. The two parts run at
once as ``make venv`` runs them: two of these in two shells, one cache folder each. The
batch loop calls both, so it is timed in a cache that holds them (it loads theirs).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from anfitsmc_ros.core import warm  # noqa: E402


def _timed(label: str, call, *args) -> None:
    wall_s, cpu_s = time.monotonic(), time.process_time()
    call(*args)
    print(f'{label}: {time.monotonic() - wall_s:.1f} s wall, '
          f'{time.process_time() - cpu_s:.1f} s CPU (load average {os.getloadavg()[0]:.1f})',
          flush=True)


def _plant() -> None:
    from anfitsmc_ros.core.vehicle import load_vehicle
    vehicle = load_vehicle()
    for model in ('paper', 'rigid_body'):     # as core.warm calls them
        warm.exercise_plant(warm._scenario(model), vehicle)


def main(argv: list[str] | None = None) -> int:
    """Entry point; prints the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('part', choices=('controller', 'plant', 'loop'))
    parser.add_argument('--laws', default='anfitsmc,tsmc,ftsmc,pid,se3',
                        help="the update's laws, in order (the first costs the most)")
    args = parser.parse_args(argv)
    cache = os.environ.get('NUMBA_CACHE_DIR', '')
    empty = bool(cache) and not any(Path(cache).iterdir())
    print(f'{args.part} from {"an empty cache" if empty else "the cache (not empty: loads)"}'
          f' on {os.cpu_count()} cores', flush=True)
    if args.part == 'plant':
        _timed('plant', _plant)
        return 0
    laws = [law for law in args.laws.split(',') if law]
    if args.part == 'loop':
        from anfitsmc_ros.core.batch import run_closed_loop
        from anfitsmc_ros.core.vehicle import load_vehicle
        vehicle = load_vehicle()
        for law in laws:
            for model in ('paper', 'rigid_body'):
                _timed(f'loop {law} ({model})', run_closed_loop, warm._scenario(model), law,
                       vehicle)
        return 0
    from anfitsmc_ros.core.controllers.step import warm_up
    for law in laws:
        _timed(f'controller {law}', warm_up, (law,))
    return 0


if __name__ == '__main__':
    sys.exit(main())
