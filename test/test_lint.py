# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Lint as tests: ruff and flake8 at the ament rules, and a licence header on every Python file.

The ruff configuration is ``ruff.toml`` at the repository root (99 columns, pep257 docstrings,
single quotes). flake8 runs with ament_flake8's pycodestyle and pyflakes rules (99 columns,
E/W/F, W503/W504 ignored), which catch continuation-line and blank-line faults ruff does not
report. Each check is also run on a file made to break it, so that a check which stopped
looking (a wrong path, an empty selection) fails here instead of passing silently.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LINTED = ('anfitsmc_ros', 'test', 'benchmarks', 'setup.py')
LICENSE_ID = 'Apache-2.0'
HEADER_LINES = ('# Copyright 2026 The anfitsmc_ros Authors',
                f'# SPDX-License-Identifier: {LICENSE_ID}')


def _ruff() -> str:
    found = shutil.which('ruff', path=str(Path(sys.executable).parent)) or shutil.which('ruff')
    if found is None:
        pytest.fail('ruff is not installed: it is pinned in requirements.txt (make venv)')
    return found


def _run_ruff(*paths: str | Path) -> subprocess.CompletedProcess:
    return subprocess.run([_ruff(), 'check', '--no-cache', '--config', str(REPO / 'ruff.toml'),
                           *map(str, paths)], cwd=REPO, capture_output=True, text=True,
                          timeout=120)


def python_files() -> list[Path]:
    """Every Python file of the package, the tests, the benchmarks and setup.py."""
    files: list[Path] = []
    for entry in LINTED:
        path = REPO / entry
        files.extend(sorted(path.rglob('*.py')) if path.is_dir() else [path])
    return files


def header_problem(path: Path) -> str | None:
    """Say what is wrong with the licence header of ``path``, or None if it is right.

    The header is the two comment lines of ``HEADER_LINES`` at the top of the file (after a
    ``#!`` line, if the file has one).
    """
    lines = path.read_text(encoding='utf-8').splitlines()
    if lines and lines[0].startswith('#!'):
        lines = lines[1:]
    head = tuple(lines[:len(HEADER_LINES)])
    if head != HEADER_LINES:
        return f'{path.relative_to(REPO) if path.is_relative_to(REPO) else path}: the first ' \
               f'lines must be {HEADER_LINES!r}, found {head!r}'
    return None


def test_ruff_finds_nothing():
    result = _run_ruff(*LINTED)
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_flags_a_long_line(tmp_path):
    # Inside the repository so that ruff.toml's per-file rules apply as they do to real files.
    probe_dir = REPO / 'anfitsmc_ros' / f'_lint_probe_{tmp_path.name}'
    probe_dir.mkdir()
    try:
        source = (REPO / 'anfitsmc_ros' / 'core' / 'timebase.py').read_text(encoding='utf-8')
        probe = probe_dir / 'probe.py'
        probe.write_text(source + f"\nLONG = '{'x' * 100}'\n", encoding='utf-8')
        result = _run_ruff(probe)
    finally:
        shutil.rmtree(probe_dir)
    assert result.returncode != 0
    assert 'E501' in result.stdout


#: ament_flake8's rules for pycodestyle and pyflakes.
FLAKE8_RULES = ('--max-line-length', '99', '--select', 'E,W,F', '--ignore', 'W503,W504')


def _run_flake8(*paths: str | Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'flake8', *FLAKE8_RULES, *map(str, paths)],
                          cwd=REPO, capture_output=True, text=True, timeout=300)


def test_flake8_at_the_ament_rules_finds_nothing():
    result = _run_flake8(*LINTED)
    assert result.returncode == 0, result.stdout + result.stderr


def test_flake8_flags_continuation_and_blank_line_faults(tmp_path):
    probe = tmp_path / 'probe.py'
    probe.write_text('import os\nvalue = max(1,\n      2)\ndef f():\n    return os\n',
                     encoding='utf-8')
    result = _run_flake8(probe)
    assert result.returncode != 0
    assert 'E128' in result.stdout and 'E302' in result.stdout


def test_every_python_file_carries_the_licence_header():
    problems = [problem for path in python_files() if (problem := header_problem(path))]
    assert not problems, '\n'.join(problems)


def test_header_check_flags_a_file_without_it(tmp_path):
    bare = tmp_path / 'bare.py'
    bare.write_text('"""No header."""\n', encoding='utf-8')
    assert 'first lines must be' in header_problem(bare)
    good = tmp_path / 'good.py'
    good.write_text('#!/usr/bin/env python3\n' + '\n'.join(HEADER_LINES) + '\n"""Ok."""\n',
                    encoding='utf-8')
    assert header_problem(good) is None


def test_the_licence_file_and_package_xml_agree():
    text = (REPO / 'LICENSE').read_text(encoding='utf-8')
    assert 'Apache License' in text and 'Version 2.0, January 2004' in text
    package_xml = (REPO / 'package.xml').read_text(encoding='utf-8')
    assert f'<license>{LICENSE_ID}</license>' in package_xml
    assert f"license='{LICENSE_ID}'" in (REPO / 'setup.py').read_text(encoding='utf-8')
