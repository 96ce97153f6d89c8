# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Driver of the robust tuning of all four laws: one budget, the held-out table, the rate.

    python benchmarks/tune_all.py [--samples 8] [--popsize 6] [--generations 3] \
        [--heldout-samples 16] [--seed 1] [--workers N] [--output runs/tune_all]

Runs ``anfitsmc_ros.campaign.tune`` for ANFITSMC, TSMC, FTSMC and PID with the same budget
(popsize x generations evaluations per law, each flying ``--samples`` training cases), flies
the held-out campaign with each tuned law and with the start gains (config/controller.yaml),
prints both tables and the flights per minute, so the budget of a full run can be planned. A
small budget is a smoke run of the method, not a tuning.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from anfitsmc_ros.campaign import load_campaign, summarize  # noqa: E402
from anfitsmc_ros.campaign import tune  # noqa: E402
from anfitsmc_ros.campaign.runner import dask_client, default_workers  # noqa: E402
from anfitsmc_ros.core.config import config_dir  # noqa: E402
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES, load_gains  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--samples', type=int, default=8, help='training samples per candidate')
    parser.add_argument('--heldout-samples', type=int, default=16)
    parser.add_argument('--popsize', type=int, default=6)
    parser.add_argument('--generations', type=int, default=3)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--workers', type=int, default=None)
    parser.add_argument('--output', default='runs/tune_all')
    args = parser.parse_args()
    campaigns = config_dir() / 'campaigns'
    train = dataclasses.replace(load_campaign(campaigns / 'train.yaml'), samples=args.samples)
    heldout = dataclasses.replace(load_campaign(campaigns / 'heldout.yaml'),
                                  samples=args.heldout_samples)
    space = tune.load_space()
    start = load_gains()
    laws = list(CONTROLLER_TYPES)
    workers = default_workers() if args.workers is None else args.workers
    print(f'machine: {platform.platform()}; os.cpu_count() = {os.cpu_count()}; Python '
          f'{platform.python_version()}; load average {os.getloadavg()[0]:.2f}; {workers} '
          'workers')
    budget = args.popsize * args.generations
    flights = len(laws) * (budget * args.samples + 2 * heldout.samples)
    print(f'budget: {args.popsize} x {args.generations} = {budget} evaluations per law x '
          f'{args.samples} training samples; held-out {heldout.samples} samples; {flights} '
          f'flights of {train.base["duration_s"]:g} s')
    began = time.monotonic()
    with (dask_client(workers) if workers else contextlib.nullcontext()) as client:
        report = tune.run(laws, space, train, heldout, start, Path(args.output),
                          popsize=args.popsize, generations=args.generations, seed=args.seed,
                          workers=workers, client=client,
                          log=lambda text: print(text, flush=True))
        start_rows = tune.judge(heldout, {law: start for law in laws}, client)
    elapsed_s = time.monotonic() - began
    import json
    summary = json.loads((Path(args.output) / tune.HELDOUT_DIR / tune.SUMMARY_NAME).read_text())
    print(f'\nheld-out, tuned ({args.output}/controller_<law>.yaml):')
    print(tune.format_report(report, summary))
    bound_m = heldout.success.position_error_below_m
    start_report = {'laws': {}}
    for law in laws:
        mine = [row for row in start_rows if row['controller'] == law]
        start_report['laws'][law] = {'train': {'cost': float('nan')},
                                     'heldout': tune.campaign_cost(mine, bound_m, space.cost)}
    print('\nheld-out, start gains (config/controller.yaml; train cost not flown):')
    print(tune.format_report(start_report, summarize(heldout, laws, start_rows)))
    rate = flights / (elapsed_s / 60.0)
    print(f'\n{flights} flights in {elapsed_s:.0f} s: {rate:.0f} flights/min (cluster start-up '
          f'included) at load average {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()
