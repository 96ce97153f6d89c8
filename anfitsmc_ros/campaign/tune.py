# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
r"""Robust tuning of every law by one method: CMA-ES over a training campaign, judged held out.

    python -m anfitsmc_ros.campaign.tune --controller all --popsize 6 --generations 3 \
        --train-samples 8 --seed 1 --output runs/tune

The method, its cost and its output folder: docs/CONTROLLERS.md, "Robust tuning"; the space and
the cost are :mod:`~anfitsmc_ros.campaign.tuning_space`, the files
:mod:`~anfitsmc_ros.campaign.tuned_files`.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from anfitsmc_ros.campaign.runner import Progress, dask_client, fly_cases, write_table
from anfitsmc_ros.campaign.spec import (Campaign, check_samples, is_controller_path,
                                        load_campaign, parse_path)
from anfitsmc_ros.campaign.summary import SUMMARY_NAME, TABLE_NAME, summarize
from anfitsmc_ros.campaign.tuned_files import (format_report, gain_file_text, shown_path,
                                               trace_columns)
from anfitsmc_ros.campaign.tuning_space import (SCALE, Parameter, SearchSpace, campaign_cost,
                                                candidate_gains, invalid_cost, load_space)
from anfitsmc_ros.core.config import config_dir
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES, GainError, load_gains, validate_gains
from anfitsmc_ros.core.entry import command

HELDOUT_DIR = 'heldout'


@dataclass
class LawResult:
    """What tuning one law gave: its best gains and cost, and every evaluation."""

    law: str
    gains: dict
    cost: dict
    trace: list[dict]


def drawn_searched_gains(campaign: Campaign, parameters: Sequence[Parameter]) -> list[str]:
    """Say which of the campaign's draws land on a searched gain (one text each; [] if none).

    A quantity at ``controller.<section>.<gain>`` (``[i]`` for one axis) hits a parameter that
    searches that gain of that section on that axis, or on any axis when no index is given.
    """
    hits = []
    for quantity in campaign.vary:
        for text in quantity.at:
            path = parse_path(text)
            if not is_controller_path(path) or len(path) < 3:
                continue
            section, gain = path[1], path[2]
            index = path[3] if len(path) > 3 and isinstance(path[3], int) else None
            for parameter in parameters:
                if (parameter.section, parameter.gain) != (section, gain):
                    continue
                if index is None or parameter.axes is None or index in parameter.axes:
                    hits.append(f'quantity {quantity.name!r} draws into {text}, which the '
                                f'search sets ({parameter.name})')
    return hits


def tune_law(law: str, space: SearchSpace, train: Campaign, start: dict, *, popsize: int,
             generations: int, seed: int, client=None,
             log: Callable[[str], object] = lambda text: None) -> LawResult:
    """Tune one law by CMA-ES on the training campaign (module docstring).

    Parameters
    ----------
    law : str
        One of the laws of ``space``.
    space : SearchSpace
    train : Campaign
        Flown with its ``samples`` and ``seed`` for every candidate.
    start : dict
        The start gains (all sections, as :func:`load_gains` returns them).
    popsize, generations : int
        The budget: ``popsize * generations`` evaluations.
    seed : int
        CMA-ES's seed (>= 1; cma takes 0 as "seed from the clock").
    client : distributed.Client, optional
        Flies each generation's cases on its cluster; None: in this process.
    """
    import cma
    if law not in space.laws:
        raise ValueError(f'{space.source}: no search space for {law}')
    if seed < 1:
        raise ValueError(f'the seed must be >= 1 (cma reads 0 as the clock), got {seed}')
    parameters = space.laws[law]
    overridden = drawn_searched_gains(train, parameters)
    if overridden:
        raise ValueError(f"{train.source}: {overridden[0]}; a draw replaces every candidate's "
                         f'value, so the search would not move what it flies')
    x0 = [p.coordinate(p.read(start)) for p in parameters]
    bound_m = train.success.position_error_below_m
    options = {'bounds': [0.0, SCALE], 'popsize': popsize, 'seed': seed, 'verbose': -9,
               'maxiter': generations, 'tolx': 0.0, 'tolfun': 0.0, 'tolfunhist': 0.0,
               'tolstagnation': generations + 1, 'tolflatfitness': generations + 1}
    if len(parameters) == 1:
        raise ValueError(f'{law}: CMA-ES needs at least two parameters')
    strategy = cma.CMAEvolutionStrategy(x0, space.sigma0, options)
    trace: list[dict] = []
    best: LawResult | None = None
    for generation in range(generations):
        coordinates = [np.clip(np.asarray(x, dtype=float), 0.0, SCALE) for x in strategy.ask()]
        candidates = [candidate_gains(start, parameters, x) for x in coordinates]
        refusals = []
        for gains in candidates:
            try:
                validate_gains(law, gains)
                refusals.append('')
            except GainError as err:
                refusals.append(str(err))
        cases = [(law, sample, gains) for gains, refused in zip(candidates, refusals)
                 if not refused for sample in range(train.samples)]
        rows = iter(_chunks(fly_cases(train, cases, client), train.samples))
        costs = []
        for x, gains, refused in zip(coordinates, candidates, refusals):
            if refused:
                result = {'cost': invalid_cost(train.samples, bound_m, space.cost),
                          'rmse_percentile_m': math.nan,
                          'chattering_torque_nm_per_s': math.nan, 'lost': train.samples}
            else:
                result = campaign_cost(next(rows), bound_m, space.cost)
            costs.append(result['cost'])
            entry = {'law': law, 'evaluation': len(trace), 'generation': generation,
                     **result, 'refused': refused}
            entry.update({p.name: p.value(u) for p, u in zip(parameters, x)})
            trace.append(entry)
            # Strictly lower only: on a tie the earlier evaluation stays the best.
            if best is None or result['cost'] < best.cost['cost']:
                best = LawResult(law, gains, result, trace)
        strategy.tell([list(x) for x in coordinates], costs)
        log(f'{law}: generation {generation + 1}/{generations}: best {min(costs):.4f}, '
            f'so far {best.cost["cost"]:.4f}')
    return best


def _chunks(rows: list[dict], size: int):
    for index in range(0, len(rows), size):
        yield rows[index:index + size]


def judge(heldout: Campaign, gains_by_law: dict, client=None,
          advance: Callable[[int], None] | None = None) -> list[dict]:
    """Fly every sample of the held-out campaign with each law's gains; rows in law order."""
    cases = [(law, sample, gains) for law, gains in gains_by_law.items()
             for sample in range(heldout.samples)]
    return fly_cases(heldout, cases, client, advance)


def run(laws: list[str], space: SearchSpace, train: Campaign, heldout: Campaign, start: dict,
        output: Path, *, popsize: int, generations: int, seed: int, workers: int | None = None,
        scheduler: str | None = None, log: Callable[[str], object] = print,
        start_source: str = 'config/controller.yaml', client=None) -> dict:
    """Tune ``laws``, judge them held out and write the output folder; return ``tuning.json``.

    The cases fly on ``client`` if given, else on a cluster of ``workers`` (0: in this
    process) or ``scheduler`` for the run's length. The same arguments give the same files.
    """
    output.mkdir(parents=True, exist_ok=True)
    import cma
    results: dict[str, LawResult] = {}
    if client is not None:
        context = contextlib.nullcontext(client)
    elif scheduler is None and workers == 0:
        context = contextlib.nullcontext()
    else:
        context = dask_client(workers, scheduler)
    with context as client:
        for law in laws:
            results[law] = tune_law(law, space, train, start, popsize=popsize,
                                    generations=generations, seed=seed, client=client, log=log)
        progress = Progress(len(laws) * heldout.samples, enabled=False)
        rows = judge(heldout, {law: r.gains for law, r in results.items()}, client,
                     progress.advance)
    folder = output / HELDOUT_DIR
    folder.mkdir(exist_ok=True)
    from anfitsmc_ros.campaign.outcome import table_columns
    write_table(folder / TABLE_NAME, table_columns(heldout), rows)
    from anfitsmc_ros.core.metrics import json_safe
    summary = summarize(heldout, laws, rows)
    (folder / SUMMARY_NAME).write_text(json.dumps(json_safe(summary), indent=1,
                                                  allow_nan=False) + '\n', encoding='utf-8')
    bound_m = heldout.success.position_error_below_m
    report: dict = {'optimizer': f'CMA-ES (cma {cma.__version__})', 'seed': seed,
                    'popsize': popsize, 'generations': generations,
                    'evaluations_per_law': popsize * generations,
                    'space': shown_path(space.source), 'cost': dataclasses.asdict(space.cost),
                    'train': {'file': shown_path(train.source), 'samples': train.samples,
                              'seed': train.seed},
                    'heldout': {'file': shown_path(heldout.source), 'samples': heldout.samples,
                                'seed': heldout.seed}, 'laws': {}}
    for law, result in results.items():
        mine = [row for row in rows if row['controller'] == law]
        judged = campaign_cost(mine, bound_m, space.cost)
        report['laws'][law] = {'train': result.cost, 'heldout': judged}
        header = textwrap.wrap(
            f'Controller node parameters: {law} gains tuned by anfitsmc_ros.campaign.tune '
            '(docs/CONTROLLERS.md, "Robust tuning"). Only the parameters named here (the '
            f'{law} section and allocation) were searched; every other value is the start '
            f'file\'s ({start_source}). Optimizer: {report["optimizer"]}, '
            f'{len(space.laws[law])} parameters in log space ({shown_path(space.source)}: '
            f'{", ".join(p.name for p in space.laws[law])}); budget popsize {popsize} x '
            f'{generations} generations = {popsize * generations} evaluations; seed {seed}. '
            f'Training campaign: {shown_path(train.source)}, samples 0..{train.samples - 1}, seed '
            f'{train.seed}, the same cases for every candidate. Cost: '
            f'P{space.cost.percentile:g} of the position RMSE after the first disturbance '
            f'(a lost vehicle counts the {bound_m:g} m bound) + '
            f'{space.cost.chattering_weight_m_per_nm_per_s:g} m per N*m/s of mean torque '
            f'chattering + {space.cost.lost_penalty_m:g} m per lost vehicle. Training cost '
            f'{result.cost["cost"]:.4f} ({result.cost["lost"]} lost of {train.samples}); '
            f'held-out cost {judged["cost"]:.4f} ({judged["lost"]} lost of '
            f'{heldout.samples}; {shown_path(heldout.source)}, seed {heldout.seed}). Reproduce: '
            'python -m anfitsmc_ros.campaign.tune with the same options.', width=96)
        (output / f'controller_{law}.yaml').write_text(gain_file_text(law, result.gains, header),
                                                       encoding='utf-8')
        write_table(output / f'trace_{law}.csv', trace_columns(law, space), result.trace)
    (output / 'tuning.json').write_text(json.dumps(json_safe(report), indent=1,
                                                   allow_nan=False) + '\n', encoding='utf-8')
    return report


def _parser() -> argparse.ArgumentParser:
    campaigns = config_dir() / 'campaigns'
    parser = argparse.ArgumentParser(prog='python -m anfitsmc_ros.campaign.tune',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('--controller', default='all', choices=(*CONTROLLER_TYPES, 'all'))
    parser.add_argument('--train', default=str(campaigns / 'train.yaml'),
                        help='training campaign file')
    parser.add_argument('--heldout', default=str(campaigns / 'heldout.yaml'),
                        help='held-out campaign file')
    parser.add_argument('--space', default=None, help='search space (config/tuning/space.yaml)')
    parser.add_argument('--gains', default=None,
                        help='start gains file (default config/controller.yaml)')
    parser.add_argument('--train-samples', type=int, default=None,
                        help="training samples per candidate (default the file's)")
    parser.add_argument('--heldout-samples', type=int, default=None,
                        help="held-out samples (default the file's)")
    parser.add_argument('--popsize', type=int, default=8, help='CMA-ES population (default 8)')
    parser.add_argument('--generations', type=int, default=10, help='default 10')
    parser.add_argument('--seed', type=int, default=1, help="CMA-ES's seed, >= 1 (default 1)")
    parser.add_argument('--workers', type=int, default=None,
                        help='embedded Dask workers (default one per core; 0: this process)')
    parser.add_argument('--scheduler', default=None, help='a running Dask scheduler')
    parser.add_argument('--output', required=True, metavar='DIR')
    parser.add_argument('--quiet', action='store_true', help='no per-generation lines')
    return parser


@command('tune')
def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status (2 for a bad file or option)."""
    parser = _parser()
    args = parser.parse_args(argv)
    for name, minimum in (('popsize', 2), ('generations', 1), ('seed', 1),
                          ('train_samples', 1), ('heldout_samples', 1)):
        value = getattr(args, name)
        if value is not None and value < minimum:
            parser.error(f'--{name.replace("_", "-")} must be >= {minimum}, got {value}')
    laws = list(CONTROLLER_TYPES) if args.controller == 'all' else [args.controller]
    # Bad files exit 2, a scheduler that does not answer 1 (the command wrapper says which).
    space = load_space(args.space)
    train = _with_samples(load_campaign(args.train), args.train_samples)
    heldout = _with_samples(load_campaign(args.heldout), args.heldout_samples)
    start = load_gains(args.gains)
    start_source = shown_path(args.gains) if args.gains else 'config/controller.yaml'
    report = run(laws, space, train, heldout, start, Path(args.output),
                 popsize=args.popsize, generations=args.generations, seed=args.seed,
                 workers=args.workers, scheduler=args.scheduler,
                 log=(lambda text: None) if args.quiet else
                 (lambda text: print(text, file=sys.stderr, flush=True)),
                 start_source=start_source)
    summary = json.loads((Path(args.output) / HELDOUT_DIR / SUMMARY_NAME).read_text())
    print(f'held-out campaign {heldout.name}: {heldout.samples} samples, seed {heldout.seed}; '
          f'{args.popsize} x {args.generations} evaluations per law on {train.samples} '
          f'training samples')
    print(format_report(report, summary))
    return 0


def _with_samples(campaign: Campaign, samples: int | None) -> Campaign:
    if samples is None:
        return campaign
    return dataclasses.replace(campaign, samples=check_samples(samples, 'samples'))


if __name__ == '__main__':
    sys.exit(main())
