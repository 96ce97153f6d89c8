# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The ``campaign`` command line: run a Monte Carlo campaign, or replay one of its samples.

    python -m anfitsmc_ros.campaign --campaign config/campaigns/paper_faults.yaml \
        --controller all --samples 200 --seed 1 --output runs/campaign [--json]

What a run writes: docs/CAMPAIGNS.md.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

from anfitsmc_ros.campaign.outcome import fly_case, table_columns
from anfitsmc_ros.campaign.report import write_campaign_report
from anfitsmc_ros.campaign.runner import Progress, run_cases, write_table
from anfitsmc_ros.campaign.spec import Campaign, check_samples, load_campaign
from anfitsmc_ros.campaign.summary import SUMMARY_NAME, TABLE_NAME, summarize
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES
from anfitsmc_ros.core.entry import command
from anfitsmc_ros.core.metrics import json_safe
from anfitsmc_ros.core.warm import compile_ahead, compile_kernels


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='campaign', description='Fly a Monte Carlo campaign through the batch simulator.')
    parser.add_argument('--campaign', required=True, help='campaign YAML file')
    parser.add_argument('--controller', default='all', choices=list(CONTROLLER_TYPES) + ['all'],
                        help='controller to fly, or all of them (default all)')
    parser.add_argument('--samples', type=int, default=None,
                        help="number of samples (default the campaign file's)")
    parser.add_argument('--seed', type=int, default=None,
                        help="seed of the draws (default the campaign file's)")
    parser.add_argument('--scheduler', default=None, metavar='ADDRESS',
                        help='a running Dask scheduler, tcp://host:8786 (default: an embedded '
                             'cluster of one worker process per core)')
    parser.add_argument('--workers', type=int, default=None,
                        help='worker processes of the embedded cluster (default one per core; '
                             '0: no Dask, fly in this process)')
    parser.add_argument('--output', default=None, metavar='DIR',
                        help=f'folder for {TABLE_NAME} and {SUMMARY_NAME} (required unless '
                             '--replay)')
    parser.add_argument('--replay', type=int, default=None, metavar='ID',
                        help='fly sample ID alone and print its row')
    parser.add_argument('--json', action='store_true', help='print JSON on stdout')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.add_argument('--no-report', action='store_true',
                        help='do not draw the campaign report (figures, campaign_report.md)')
    return parser


@command('campaign')
def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.replay is None and args.output is None:
        parser.error('--output is required (unless --replay)')
    if args.replay is not None and args.replay < 0:
        parser.error(f'--replay: sample ids start at 0, got {args.replay}')
    for name in ('samples', 'workers', 'seed'):
        value = getattr(args, name)
        if value is not None and value < (1 if name == 'samples' else 0):
            parser.error(f'--{name} must be >= {1 if name == "samples" else 0}, got {value}')
    controllers = list(CONTROLLER_TYPES) if args.controller == 'all' else [args.controller]
    # ConfigError and GainError name the file and key (exit 2); a scheduler that does not
    # answer is an OSError (exit 1): the command wrapper prints the one line.
    campaign = load_campaign(args.campaign)
    changes = {k: v for k, v in (('samples', args.samples), ('seed', args.seed))
               if v is not None}
    campaign = dataclasses.replace(campaign, **changes)
    if args.replay is not None:
        if args.replay >= campaign.samples:
            # A sample of a larger run than the file's: say so, and how to reach it.
            parser.error(f'--replay {args.replay}: the campaign has samples 0..'
                         f'{campaign.samples - 1} (--samples N reaches those of a larger run)')
        return _replay(campaign, controllers, args.replay, args.json)
    check_samples(campaign.samples, '--samples')
    return _run(campaign, controllers, args)


def _run(campaign: Campaign, controllers: list[str], args: argparse.Namespace) -> int:
    output = Path(args.output)
    output.mkdir(parents=True, exist_ok=True)
    # The workers load the compiled loop of the laws flown instead of each compiling it,
    # silently, at once.
    compile_ahead(('loop',), laws=controllers)
    progress = Progress(len(controllers) * campaign.samples, enabled=not args.quiet)
    rows = run_cases(campaign, controllers, workers=args.workers, scheduler=args.scheduler,
                     advance=progress.advance)
    write_table(output / TABLE_NAME, table_columns(campaign), rows)
    summary = summarize(campaign, controllers, rows)
    text = json.dumps(json_safe(summary), indent=1, allow_nan=False)
    (output / SUMMARY_NAME).write_text(text + '\n', encoding='utf-8')
    report = None if args.no_report else \
        write_campaign_report(output / TABLE_NAME, output, progress=not args.quiet)['report']
    if args.json:
        print(text)
    else:
        print(format_summary(summary))
        print(f'table: {output / TABLE_NAME}; summary: {output / SUMMARY_NAME}'
              + ('' if report is None else f'; report: {report}'))
    return 0


def _replay(campaign: Campaign, controllers: list[str], sample_id: int, as_json: bool) -> int:
    compile_kernels(('loop',), laws=controllers)
    rows = [fly_case(campaign, name, sample_id) for name in controllers]
    if as_json:
        print(json.dumps(json_safe(rows), indent=1, allow_nan=False))
        return 0
    columns = table_columns(campaign)
    width = max(len(c) for c in columns)
    for row in rows:
        print(f'campaign {campaign.name}, seed {campaign.seed}, sample {sample_id}, '
              f'controller {row["controller"]}')
        for column in columns[2:]:
            print(f'  {column:<{width}}  {row[column]}')
    return 0


def format_summary(summary: dict) -> str:
    """Return the summary as a table: success, its interval, RMSE p50/p90 per phase."""
    meta = summary['campaign']
    rule = meta['success']
    lines = [f'campaign {meta["name"]}: {meta["samples"]} samples, seed {meta["seed"]}; success '
             f'= no divergence and position error < {rule["position_error_below_m"]:g} m from '
             f'{rule["from_s"]}' + (' s' if not isinstance(rule['from_s'], str) else '')]
    header = f'{"controller":10} {"success":>14} {"95 % CI":>15} {"diverged":>8}  ' \
             'position RMSE p50 / p90 (m) per phase'
    lines += [header, '-' * len(header)]
    for name, result in summary['controllers'].items():
        rate = result['success_rate']
        share = f'{result["successes"]}/{result["samples"]} ({100 * rate:.0f} %)'
        low, high = result['success_ci95']
        cells = []
        for index, phase in enumerate(result['phases']):
            stats = phase['rmse_position_m']
            # Phases are [start, end) except the last, which is closed (core.metrics).
            closing = ']' if index == len(result['phases']) - 1 else ')'
            cells.append(f'[{phase["start_s"]:g}, {phase["end_s"]:g}{closing} '
                         f'{_fmt(stats["p50"])} / {_fmt(stats["p90"])}')
        lines.append(f'{name:10} {share:>14} {f"[{low:.2f}, {high:.2f}]":>15} '
                     f'{result["diverged"]:>8}  ' + '; '.join(cells))
        lines.append(f'{"":10} worst samples: {", ".join(map(str, result["worst"]))}')
    return '\n'.join(lines)


def _fmt(value) -> str:
    return '-' if value is None or not math.isfinite(value) else f'{value:.3f}'
