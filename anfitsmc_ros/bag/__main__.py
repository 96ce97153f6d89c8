# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``python -m anfitsmc_ros.bag [--reindex] BAG_DIR...``: inspect or repair flight bags."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from anfitsmc_ros.bag.read import lost_messages, topic_counts
from anfitsmc_ros.bag.repair import reindex, reindex_record
from anfitsmc_ros.core.entry import command


@command('python -m anfitsmc_ros.bag')
def main(argv: Sequence[str] | None = None) -> int:
    """``python -m anfitsmc_ros.bag [--reindex] BAG_DIR...``."""
    parser = argparse.ArgumentParser(
        prog='python -m anfitsmc_ros.bag',
        description='Inspect flight bags, or repair one whose recorder was killed.')
    parser.add_argument('bags', nargs='+', type=Path, help='bag directories')
    parser.add_argument('--reindex', action='store_true',
                        help='rebuild metadata.yaml and the MCAP summary from the intact chunks')
    options = parser.parse_args(argv)
    # A bag that cannot be read or repaired is a BagError naming it: the command wrapper
    # prints the one line and exits 2.
    for bag_dir in options.bags:
        counts = reindex(bag_dir) if options.reindex else topic_counts(bag_dir)
        print(f'{bag_dir}: {sum(counts.values())} messages')
        for topic, count in counts.items():
            print(f'  {topic}: {count}')
        lost = lost_messages(bag_dir)
        print('  lost: ' + ('unknown' if lost is None else str(lost or 'none')))
        record = reindex_record(bag_dir)
        if record:
            print(f"  repaired: {record['bytes_discarded']} of {record['source_bytes']} "
                  f"bytes discarded, last complete message at "
                  f"{record['last_log_time_ns']} ns")
    return 0


if __name__ == '__main__':
    sys.exit(main())
