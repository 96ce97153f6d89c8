# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Is one law ahead of another? Paired counts over one or more campaign tables.

``python -m anfitsmc_ros.campaign.paired TABLE [TABLE ...] [--json]`` reads the ``samples.csv``
tables of finished campaigns (the same laws in each), pools their cases and prints, for every
two laws, the vehicles only the first kept, only the second kept, and the exact McNemar
p-value (``summary.paired_comparison``). Pooling several held-out campaigns (both frames,
several seeds) is how the README's verdict is measured.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

import pandas as pd

from anfitsmc_ros.campaign.summary import paired_comparison
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES
from anfitsmc_ros.core.entry import command


def pooled_rows(tables: Sequence[Path]) -> tuple[list[dict], list[str]]:
    """Return the rows of every table, each tagged with its table's index, and the laws."""
    rows: list[dict] = []
    laws: set = set()
    for index, path in enumerate(tables):
        frame = pd.read_csv(path)
        missing = {'controller', 'sample', 'success'} - set(frame.columns)
        if missing:
            raise ValueError(f'{path}: not a campaign table (no column {sorted(missing)[0]})')
        for record in frame[['controller', 'sample', 'success']].to_dict('records'):
            rows.append({**record, 'table': index})
        laws |= set(frame['controller'])
    order = [law for law in CONTROLLER_TYPES if law in laws]
    return rows, order


@command('paired')
def main(argv: Sequence[str] | None = None) -> int:
    """Print the paired comparison of the tables given; 2 for a table that cannot be read."""
    parser = argparse.ArgumentParser(prog='python -m anfitsmc_ros.campaign.paired',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('tables', nargs='+', type=Path, metavar='TABLE',
                        help="a campaign's samples.csv")
    parser.add_argument('--json', action='store_true', help='print JSON on stdout')
    args = parser.parse_args(argv)
    try:
        rows, laws = pooled_rows(args.tables)
    except (OSError, ValueError) as err:
        print(f'paired: error: {err}', file=sys.stderr)
        return 2
    pairs = paired_comparison(rows, laws)
    if args.json:
        print(json.dumps(pairs, indent=1))
        return 0
    for pair in pairs:
        print(f'{pair["first"]} vs {pair["second"]}: {pair["only_first"]} vehicles kept only '
              f'by {pair["first"]}, {pair["only_second"]} only by {pair["second"]}, of '
              f'{pair["cases"]} cases; exact McNemar p = {pair["p_value"]:.3g}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
