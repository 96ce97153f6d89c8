# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The rotor-fault goals of a campaign table: kept, settled RMSE, isolation, false alarms.

``python -m anfitsmc_ros.campaign.faults TABLE [--motor-column NAME] [--effectiveness-column
NAME] [--json]`` reads a finished campaign's ``samples.csv`` and prints, per law:

- ``kept``: vehicles the campaign's success rule kept, with the Wilson 95 % interval;
- ``p90_settled_rmse_m``: the 90th percentile of the position RMSE from ``columns.SETTLE_S``
  after the onset (a diverged flight counts as infinite);
- ``isolated``: of the faults of at least ``--min-loss`` (the drawn effectiveness at most
  ``1 - min_loss``; every case without an effectiveness column: a stuck rotor), the share the
  observer's first decision names the failed motor (``--motor-column``) within
  ``--isolation-s`` of the onset;
- ``false_alarms``: flights whose first decision came before the onset, and every flight with
  a decision when the table has no failed motor (a campaign without a fault).

docs/FAULTS.md shows what the held-out fault campaigns measured this way.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

from anfitsmc_ros.campaign.summary import wilson_interval
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES
from anfitsmc_ros.core.entry import command

#: The goals' defaults (issue 19): a loss of 30 % or more isolated within 0.3 s.
MIN_LOSS = 0.3
ISOLATION_S = 0.3
_NEEDED = ('controller', 'success', 'diverged', 'success_from_s', 'rmse_position_settled_m',
           'fault_declared_at_s', 'fault_declared_motor')


def _share(count: int, trials: int) -> dict:
    low, high = wilson_interval(count, trials)
    return {'count': count, 'of': trials, 'rate': count / trials if trials else math.nan,
            'low': low, 'high': high}


def fault_goals(frame: pd.DataFrame, motor_column: str | None = None,
                effectiveness_column: str | None = None, min_loss: float = MIN_LOSS,
                isolation_s: float = ISOLATION_S) -> list[dict]:
    """Return one ``{controller, kept, p90_settled_rmse_m, isolated, false_alarms}`` per law.

    ``kept``, ``isolated`` and ``false_alarms`` are ``{count, of, rate, low, high}`` (Wilson
    95 %); ``isolated`` is None without ``motor_column``.
    """
    missing = [c for c in _NEEDED + tuple(c for c in (motor_column, effectiveness_column) if c)
               if c not in frame.columns]
    if missing:
        raise ValueError(f'not a campaign table of this version: no column {missing[0]!r}')
    out = []
    laws = [law for law in CONTROLLER_TYPES if law in set(frame['controller'])]
    for law in laws:
        rows = frame[frame['controller'] == law]
        settled = np.where(rows['diverged'].astype(bool), np.inf,
                           rows['rmse_position_settled_m'].to_numpy(float))
        settled = np.where(np.isnan(settled), np.inf, settled)
        declared = rows['fault_declared_at_s'].to_numpy(float)
        onset = rows['success_from_s'].to_numpy(float)
        found = ~np.isnan(declared)
        early = found & (declared < onset) if motor_column else found
        isolated = None
        if motor_column:
            judged = np.ones(len(rows), bool)
            if effectiveness_column:
                judged = rows[effectiveness_column].to_numpy(float) <= 1.0 - min_loss + 1e-12
            right = (found & (declared >= onset) & (declared <= onset + isolation_s)
                     & (rows['fault_declared_motor'].to_numpy(int)
                        == rows[motor_column].to_numpy(int)))
            isolated = _share(int(np.sum(right & judged)), int(np.sum(judged)))
        out.append({'controller': law,
                    'kept': _share(int(rows['success'].astype(bool).sum()), len(rows)),
                    'p90_settled_rmse_m': float(np.quantile(settled, 0.9, method='inverted_cdf'))
                    if len(rows) else math.nan,
                    'isolated': isolated,
                    'false_alarms': _share(int(np.sum(early)), len(rows))})
    return out


def _text(share: dict | None) -> str:
    if share is None:
        return '-'
    return (f'{share["count"]}/{share["of"]} = {100 * share["rate"]:.1f} % '
            f'[{100 * share["low"]:.1f}, {100 * share["high"]:.1f}]')


@command('faults')
def main(argv: Sequence[str] | None = None) -> int:
    """Print the fault goals of the table given; 2 for a table that cannot be read."""
    parser = argparse.ArgumentParser(prog='python -m anfitsmc_ros.campaign.faults',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('table', type=Path, metavar='TABLE', help="a campaign's samples.csv")
    parser.add_argument('--motor-column', default=None, metavar='NAME',
                        help='the drawn failed motor (1..4); none: a campaign without a fault')
    parser.add_argument('--effectiveness-column', default=None, metavar='NAME',
                        help='the drawn rotor effectiveness (none: every case is judged)')
    parser.add_argument('--min-loss', type=float, default=MIN_LOSS,
                        help='smallest loss judged for isolation (default %(default)s)')
    parser.add_argument('--isolation-s', type=float, default=ISOLATION_S,
                        help='time after the onset to isolate within (s, default %(default)s)')
    parser.add_argument('--json', action='store_true', help='print JSON on stdout')
    args = parser.parse_args(argv)
    try:
        goals = fault_goals(pd.read_csv(args.table), args.motor_column,
                            args.effectiveness_column, args.min_loss, args.isolation_s)
    except (OSError, ValueError) as err:
        print(f'faults: error: {args.table}: {err}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(goals, indent=1))
        return 0
    for goal in goals:
        print(f'{goal["controller"]}: kept {_text(goal["kept"])}; p90 settled RMSE '
              f'{goal["p90_settled_rmse_m"]:.3f} m; isolated {_text(goal["isolated"])}; '
              f'false alarms {_text(goal["false_alarms"])}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
