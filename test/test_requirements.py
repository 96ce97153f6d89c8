# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The runtime set is declared truthfully: the package needs no test-only package to run."""
from __future__ import annotations

import ast
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: Distribution name -> the module it installs, where they differ.
MODULE_OF = {'pyyaml': 'yaml', 'pyserial': 'serial', 'mavproxy': 'MAVProxy',
             'mcap-ros2-support': 'mcap_ros2', 'pytest-xdist': 'xdist',
             'colcon-core': 'colcon_core', 'colcon-ros': 'colcon_ros',
             'colcon-bash': 'colcon_bash', 'dask': 'dask'}
#: Installed for the editable install itself (no module of the package imports them).
BUILD_ONLY = {'setuptools', 'wheel'}


def _names(path: Path) -> set[str]:
    names = set()
    for line in path.read_text(encoding='utf-8').splitlines():
        line = line.split('#')[0].strip()
        if line and not line.startswith('-r'):
            names.add(re.split(r'[\[<>=!~ ]', line)[0].lower())
    return names


def _install_requires() -> set[str]:
    tree = ast.parse((REPO / 'setup.py').read_text(encoding='utf-8'))
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == 'install_requires':
            return {re.split(r'[\[<>=!~ ]', ast.literal_eval(item))[0].lower()
                    for item in node.value.elts}
    raise AssertionError('setup.py has no install_requires')


def _imported_modules() -> set[str]:
    modules = set()
    for path in (REPO / 'anfitsmc_ros').rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                modules |= {alias.name.split('.')[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                modules.add(node.module.split('.')[0])
    return modules


def test_the_runtime_set_is_in_setup_py_and_the_test_set_apart():
    runtime = _names(REPO / 'requirements.txt')
    test_only = _names(REPO / 'requirements-test.txt')
    assert '-r requirements.txt' in (REPO / 'requirements-test.txt').read_text()
    assert not runtime & test_only
    pypi_runtime = {name for name in runtime if not name.startswith('ros-jazzy-')}
    assert pypi_runtime - BUILD_ONLY <= _install_requires()
    # No module of the package imports a test-only package (MAVProxy runs as a child of
    # fly --router, an extra of setup.py, never imported).
    imported = _imported_modules()
    used = {name for name in test_only if MODULE_OF.get(name, name) in imported}
    assert not used, f'test-only packages imported by anfitsmc_ros: {sorted(used)}'
    assert {'pytest', 'pytest-xdist', 'hypothesis', 'mcap', 'ruff'} <= test_only
