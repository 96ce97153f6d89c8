# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""A pytest plugin: the CPU time each test costs, its child processes included.

    PYTHONPATH=benchmarks python -m pytest -p suite_cpu -n 2 --dist loadfile -m "not realtime" test

Per test, the change of ``getrusage`` (user + system) of the test process and of its waited-for
children (every node, fly and tool a test starts and ends); under pytest-xdist each worker
writes its rows to ``$SUITE_CPU_DIR`` (default: a folder in the temporary directory) and the
controlling process prints the total and the costliest files and tests at the end. The suite
is CPU-bound on two cores when the total approaches twice its wall time.
"""
from __future__ import annotations

import collections
import json
import os
import resource
import tempfile
from pathlib import Path

import pytest

_DIR = Path(os.environ.get('SUITE_CPU_DIR', Path(tempfile.gettempdir()) / 'suite_cpu'))
_rows: list[tuple[str, float, float]] = []


def _cpu_s() -> tuple[float, float]:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, children.ru_utime + children.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    before = _cpu_s()
    yield
    after = _cpu_s()
    _rows.append((item.nodeid, after[0] - before[0], after[1] - before[1]))


def pytest_sessionstart(session) -> None:
    if not hasattr(session.config, 'workerinput'):
        _DIR.mkdir(parents=True, exist_ok=True)
        for old in _DIR.glob('*.json'):
            old.unlink()


def pytest_sessionfinish(session) -> None:
    worker = getattr(session.config, 'workerinput', {}).get('workerid')
    if worker is not None:
        (_DIR / f'{worker}.json').write_text(json.dumps(_rows))
        return
    rows = list(_rows)
    for path in _DIR.glob('*.json'):
        rows += [tuple(row) for row in json.loads(path.read_text())]
    if not rows:
        return
    by_file: collections.Counter = collections.Counter()
    for node_id, own_s, children_s in rows:
        by_file[node_id.split('::')[0]] += own_s + children_s
    total_s = sum(by_file.values())
    print(f'\nsuite CPU: {total_s:.0f} s over {len(rows)} tests '
          f'({sum(r[2] for r in rows):.0f} s in child processes); costliest files:')
    for name, seconds in by_file.most_common(10):
        print(f'  {seconds:7.1f} s  {name}')
    print('costliest tests:')
    for node_id, own_s, children_s in sorted(rows, key=lambda r: -(r[1] + r[2]))[:10]:
        print(f'  {own_s + children_s:7.1f} s  {node_id}')
