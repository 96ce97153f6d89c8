# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""core.entry.freeze_heap: the loaded kernels out of the collector's reach, new garbage not."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# In a process of its own: freezing is for good, and the test process is not a node.
PROBE = r"""
import gc, json
from anfitsmc_ros.core.controllers import load_gains, make_controller
from anfitsmc_ros.core.entry import freeze_heap
from anfitsmc_ros.core.vehicle import load_vehicle
from anfitsmc_ros.core.warm import compile_kernels
compile_kernels(('controller',), print, laws=('anfitsmc',))
make_controller('anfitsmc', load_vehicle(), load_gains(), 0.004)
tracked_before = len(gc.get_objects())
freeze_heap()
tracked_after = len(gc.get_objects())
class Node:
    pass
for _ in range(100):
    a, b = Node(), Node()
    a.other, b.other = b, a
del a, b
print(json.dumps({'tracked_before': tracked_before, 'tracked_after': tracked_after,
                  'frozen': gc.get_freeze_count(), 'collected': gc.collect()}))
"""


def test_freeze_heap_takes_the_kernels_objects_out_and_still_collects_new_cycles():
    run = subprocess.run([sys.executable, '-c', PROBE], cwd=REPO, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    counts = json.loads(run.stdout.splitlines()[-1])
    # What a full collection walked before (the kernels' objects by the ten thousand) ...
    assert counts['tracked_before'] > 50_000, counts
    # ... is frozen, and a full collection walks only what came after.
    assert counts['frozen'] >= counts['tracked_before'] - 1_000, counts
    assert counts['tracked_after'] < 1_000, counts
    # 100 cycles of two objects (and their attribute dicts) made after the freeze are freed.
    assert counts['collected'] >= 200, counts
