# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The baselines' coordinate search as a command line outside the core (``tune_baselines``)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from anfitsmc_ros import tune_baselines
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=120)


def test_python_dash_m_runs_the_new_name_and_lists_every_law():
    done = _run('anfitsmc_ros.tune_baselines', '--help')
    assert done.returncode == 0, done.stderr
    assert 'tune_baselines' in done.stdout
    for name in (*CONTROLLER_TYPES, 'all'):
        assert name in done.stdout


def test_the_old_core_name_points_to_the_new_command():
    done = _run('anfitsmc_ros.core.controllers.tune')
    assert done.returncode != 0
    assert done.stderr.strip() == 'moved: python -m anfitsmc_ros.tune_baselines'


def test_a_missing_gains_file_is_one_line_and_exit_2(tmp_path, capsys):
    missing = tmp_path / 'none.yaml'
    assert tune_baselines.main(['--controller', 'pid', '--gains', str(missing)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('tune_baselines: error: ')
    assert len(err.splitlines()) == 1
    assert 'none.yaml' in err
