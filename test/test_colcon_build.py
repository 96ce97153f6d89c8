# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The ROS-native build.

`colcon build` of this ament_python package installs what `ros2 run` needs.
"""
from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_SKIP_DIRS = {'.venv', '.git', 'build', 'install', 'log', 'runs', '__pycache__', '.pytest_cache'}


def _console_scripts() -> list[str]:
    """Read the executable names declared in setup.py from its source (not an installed copy)."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == 'entry_points':
            scripts = ast.literal_eval(node.value)['console_scripts']
            return [entry.split('=')[0].strip() for entry in scripts]
    raise AssertionError('setup.py declares no console_scripts')


def test_colcon_build_installs_executables_index_and_config(tmp_path):
    src = tmp_path / 'src' / 'anfitsmc_ros'
    shutil.copytree(REPO, src, ignore=lambda _d, names: [n for n in names if n in _SKIP_DIRS
                                                         or n.endswith('.egg-info')])
    colcon = Path(sys.executable).with_name('colcon')
    result = subprocess.run([str(colcon), 'build', '--base-paths', 'src'], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr

    prefix = tmp_path / 'install' / 'anfitsmc_ros'
    lib = prefix / 'lib' / 'anfitsmc_ros'
    scripts = _console_scripts()
    assert {'controller', 'plant_sim', 'reference', 'mavlink_bridge', 'recorder', 'fly',
            'report'} <= set(scripts)
    for name in scripts:
        assert (lib / name).is_file(), f'{name} missing from lib/anfitsmc_ros'
        assert os.access(lib / name, os.X_OK), f'{name} is not executable'

    share = prefix / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'anfitsmc_ros').is_file()
    assert (share / 'anfitsmc_ros' / 'package.xml').is_file()
    # colcon-ros adds the ament prefix hook only when it recognised an ament_python package;
    # a package.xml it rejects would be built as plain Python without it.
    assert (share / 'anfitsmc_ros' / 'hook' / 'ament_prefix_path.dsv').is_file()
    repo_configs = sorted(p.relative_to(REPO) for p in (REPO / 'config').rglob('*.yaml'))
    assert repo_configs, 'config/ holds no YAML files'
    for rel in repo_configs:
        assert (share / 'anfitsmc_ros' / rel).is_file(), f'{rel} not installed under share/'

    # The installed package finds its installed config through the ament index.
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix), PYTHONPATH='')
    probe = subprocess.run(
        [sys.executable, '-c',
         'import sys; sys.path.insert(0, sys.argv[1]);'
         'from anfitsmc_ros.core.config import config_dir; print(config_dir())',
         str(next((prefix / 'lib').glob('python3*/site-packages')))],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert probe.returncode == 0, probe.stderr
    assert Path(probe.stdout.strip()) == share / 'anfitsmc_ros' / 'config'
