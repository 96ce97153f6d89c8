# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The benchmarks still run: each prints its figures (never judged by their size here).

A change of a kernel's arguments once broke ``bench_core.py`` with no test noticing; these run
the small ones at their smallest and check that every figure line came out.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize('script, options, lines', [
    ('bench_core.py', ['--repeats', '1'],
     ['anfitsmc update: median', 'pid controller_step from a compiled loop: median',
      'batch simulator, paper scenario, pid']),
    ('bench_plant.py', ['--repeats', '1', '--scenarios', 'paper'], ['paper']),
    ('bench_campaign.py', ['--samples', '4', '--workers', '0'], ['flights']),
], ids=['core', 'plant', 'campaign'])
def test_a_benchmark_runs_and_prints_its_figures(script, options, lines):
    run = subprocess.run([sys.executable, str(REPO / 'benchmarks' / script), *options],
                         cwd=REPO, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    for line in lines:
        assert line in run.stdout, (line, run.stdout)
