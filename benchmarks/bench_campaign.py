# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the campaign engine: flights per minute on the 20 s paper_faults campaign.

    python benchmarks/bench_campaign.py [--samples 8] [--workers N] [--controller anfitsmc]

Flies ``--samples`` cases of ``config/campaigns/paper_faults.yaml`` (20 s, rigid body, RK4
1 kHz, control 250 Hz) on the embedded Dask cluster (one worker process per core by default;
``--workers 0`` in this process) and prints flights per minute, with and without the cluster's
start-up. Keep the sample count small: this is a rate, not a campaign.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from anfitsmc_ros.campaign import load_campaign, run_cases  # noqa: E402
from anfitsmc_ros.campaign.runner import default_workers  # noqa: E402
from anfitsmc_ros.core.config import config_dir  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--samples', type=int, default=8)
    parser.add_argument('--workers', type=int, default=None)
    parser.add_argument('--controller', default='anfitsmc')
    args = parser.parse_args()
    campaign = dataclasses.replace(
        load_campaign(config_dir() / 'campaigns' / 'paper_faults.yaml'), samples=args.samples)
    workers = default_workers() if args.workers is None else args.workers
    print(f'machine: {platform.platform()}; os.cpu_count() = {os.cpu_count()}; Python '
          f'{platform.python_version()}; load average {os.getloadavg()[0]:.2f}')
    print(f'campaign {campaign.name}: {args.samples} samples x {args.controller}, '
          f'{"in this process" if workers == 0 else f"{workers} Dask worker processes"}')
    first_done: list[float] = []

    def advance(count: int) -> None:
        if not first_done:
            first_done.append(time.perf_counter())

    start = time.perf_counter()
    run_cases(campaign, [args.controller], workers=workers, advance=advance)
    wall_s = time.perf_counter() - start
    print(f'{args.samples} flights in {wall_s:.1f} s: {60.0 * args.samples / wall_s:.0f} '
          'flights/min including the cluster start-up')
    if args.samples > 1 and first_done:
        # From the first finished flight on, the workers are warm and busy.
        steady_s = time.perf_counter() - first_done[0]
        print(f'{60.0 * (args.samples - 1) / steady_s:.0f} flights/min after the first '
              'flight (steady state)')


if __name__ == '__main__':
    main()
