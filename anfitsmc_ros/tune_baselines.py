# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The ``tune_baselines`` command line: the coordinate search that made the earlier baselines.

    python -m anfitsmc_ros.tune_baselines --controller all

It prints each evaluation on stdout as it goes and then the tuned sections as YAML for
``config/controller_table2.yaml``. The method is :mod:`anfitsmc_ros.core.controllers.tune`
(docs/CONTROLLERS.md, "Tuning the baselines"); the shipped gains come from
``python -m anfitsmc_ros.campaign.tune``.
"""
from __future__ import annotations

import argparse
import sys

import yaml

from anfitsmc_ros.core.controllers.gains import CONTROLLER_TYPES, load_gains
from anfitsmc_ros.core.controllers.tune import TABLE2_PATH, tune
from anfitsmc_ros.core.entry import command


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='tune_baselines',
        description="Coordinate search of the baselines' gains on the undisturbed paper "
                    'scenario; prints the tuned sections as YAML.')
    parser.add_argument('--controller', default='all', choices=(*CONTROLLER_TYPES, 'all'),
                        help='law to tune, or all but anfitsmc (default all)')
    parser.add_argument('--gains', default=str(TABLE2_PATH),
                        help='controller param file for the gains not in START_POINTS '
                             '(default config/controller_table2.yaml)')
    return parser


@command('tune_baselines')
def main(argv: list[str] | None = None) -> int:
    """Tune the chosen laws, print their sections as YAML."""
    args = _parser().parse_args(argv)
    names = [n for n in CONTROLLER_TYPES if n != 'anfitsmc'] if args.controller == 'all' \
        else [args.controller]
    start = load_gains(args.gains)
    tuned = {}
    for name in names:
        gains, _, _ = tune(name, start)
        tuned[name] = {k: ([round(x, 4) for x in v] if isinstance(v, list) else v)
                       for k, v in gains[name].items()}
    sys.stdout.write(yaml.safe_dump(tuned, default_flow_style=None, sort_keys=False))
    return 0


if __name__ == '__main__':
    sys.exit(main())
