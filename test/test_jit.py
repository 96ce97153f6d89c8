# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The compiled kernels' cache: keyed by the core's sources, so no kernel runs stale code."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from anfitsmc_ros.core import jit


def test_any_change_to_a_core_source_moves_the_cache(tmp_path, monkeypatch):
    (tmp_path / 'controllers').mkdir()
    (tmp_path / 'dynamics.py').write_text('a = 1\n')
    (tmp_path / 'controllers' / 'law.py').write_text('b = 2\n')
    monkeypatch.setattr(jit, '_CORE', tmp_path)
    first = jit._sources_hash()
    assert jit._sources_hash() == first
    (tmp_path / 'controllers' / 'law.py').write_text('b = 3\n')     # a kernel another calls
    second = jit._sources_hash()
    assert second != first
    (tmp_path / 'controllers' / 'law.py').rename(tmp_path / 'law.py')   # moved, same bytes
    assert jit._sources_hash() not in (first, second)


def test_the_cache_folder_is_the_venvs_else_the_users_and_an_explicit_one_wins(
        tmp_path, monkeypatch):
    code = 'import numba, anfitsmc_ros.core.jit; print(numba.config.CACHE_DIR)'
    env = {**os.environ, 'XDG_CACHE_HOME': str(tmp_path)}
    env.pop('NUMBA_CACHE_DIR', None)
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, check=True).stdout.split()[-1]
    writable_venv = sys.prefix != sys.base_prefix and os.access(sys.prefix, os.W_OK)
    root = (Path(sys.prefix) / 'var' / 'cache' if writable_venv else tmp_path)
    assert out == str(root / 'anfitsmc_ros' / 'numba' / jit._sources_hash())
    env['NUMBA_CACHE_DIR'] = str(tmp_path / 'mine')
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, check=True).stdout.split()[-1]
    assert out == str(tmp_path / 'mine')
    # Outside a venv, or in one that cannot be written, the user's cache.
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    venv_root = Path(sys.prefix) / 'var' / 'cache' / 'anfitsmc_ros' / 'numba'
    monkeypatch.setattr(os, 'access', lambda path, mode: True)
    assert jit._cache_root() == (venv_root if sys.prefix != sys.base_prefix else
                                 tmp_path / 'anfitsmc_ros' / 'numba')
    monkeypatch.setattr(os, 'access', lambda path, mode: False)
    assert jit._cache_root() == tmp_path / 'anfitsmc_ros' / 'numba'
    monkeypatch.setattr(sys, 'prefix', sys.base_prefix)
    monkeypatch.setattr(os, 'access', lambda path, mode: True)
    assert jit._cache_root() == tmp_path / 'anfitsmc_ros' / 'numba'


def _cache_without_records(tmp_path: Path) -> dict[str, str]:
    """Return an environment using a cache without core.warm's records of the parts.

    As a fresh install or a change of the core leaves it before core.warm ran: numba's
    entries copied (so the test need not compile for minutes), the records left out.
    """
    import numba
    cache = tmp_path / 'cache'
    shutil.copytree(numba.config.CACHE_DIR, cache,
                    ignore=shutil.ignore_patterns('compiled-*'))
    return {**os.environ, 'NUMBA_CACHE_DIR': str(cache)}


def _records(env: dict[str, str]) -> list[str]:
    suffix = f'-{jit._sources_hash()}-{jit._location()}'
    names = sorted(p.name for p in Path(env['NUMBA_CACHE_DIR']).glob('compiled-*'))
    assert all(name.endswith(suffix) for name in names), names
    return [name[len('compiled-'):-len(suffix)] for name in names]


def test_a_part_not_in_the_cache_is_announced_on_the_first_line_then_loads_silently(tmp_path):
    env = _cache_without_records(tmp_path)
    code = ('from anfitsmc_ros.core.warm import compile_kernels; '
            'compile_kernels(("controller",), laws=("pid", "anfitsmc"))')
    first = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                           text=True, check=True, timeout=300).stderr.splitlines()
    assert first[0].startswith('compiling the kernels of controller (pid, anfitsmc) once'), \
        first
    assert re.search(r'about \d+ s', first[0]) and env['NUMBA_CACHE_DIR'] in first[0]
    assert re.fullmatch(r'kernels compiled in \d+ s', first[-1]), first
    # Only the laws asked for are recorded: another law's update may still have to compile.
    assert _records(env) == ['controller.anfitsmc', 'controller.pid']
    again = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                           text=True, check=True, timeout=300)
    assert again.stderr == ''


def test_the_warm_command_compiles_the_parts_apart_and_then_does_nothing(tmp_path):
    env = _cache_without_records(tmp_path)
    command = [sys.executable, '-m', 'anfitsmc_ros.core.warm', 'controller', 'plant',
               '--laws', 'tsmc']
    first = subprocess.run(command, env=env, capture_output=True, text=True, check=True,
                           timeout=300).stderr.splitlines()
    # The whole, with its estimate, before anything compiles; then each process's own lines.
    assert re.match(r'compiling the kernels of controller \(tsmc\), plant once .*, '
                    r'2 processes at once: about \d+ s', first[0]), first
    assert {line.split(' ')[0] for line in first[1:-1]} == {'[controller]', '[plant]'}, first
    assert any(line.startswith('[plant] compiling the kernels of plant once')
               for line in first), first
    assert re.fullmatch(r'kernels compiled in \d+ s', first[-1]), first
    assert _records(env) == ['controller.tsmc', 'plant']
    again = subprocess.run(command, env=env, capture_output=True, text=True, check=True,
                           timeout=60)
    assert again.stderr == ''


def test_a_rewritten_or_moved_source_file_is_no_longer_recorded_as_compiled(tmp_path,
                                                                            monkeypatch):
    # numba drops an entry whose source file's stamp changed (a checkout rewrites files with
    # the same text) and files entries by the sources' folder: in either case the record must
    # not claim the kernels are there. On a copy of the sources, not the ones in use.
    copy = tmp_path / 'core'
    shutil.copytree(jit._CORE, copy, ignore=shutil.ignore_patterns('__pycache__'))
    monkeypatch.setattr(jit, '_CORE', copy)
    here = jit._location()
    assert jit._location() == here
    source = copy / 'jit.py'
    stat = source.stat()
    os.utime(source, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000_000))
    assert jit._location() != here
    os.utime(source, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert jit._location() == here
    moved = tmp_path / 'elsewhere'
    copy.rename(moved)
    monkeypatch.setattr(jit, '_CORE', moved)
    assert jit._location() != here


def test_compile_kernels_names_an_unknown_part_or_law():
    import pytest
    from anfitsmc_ros.core.warm import PARTS, compile_kernels, main
    with pytest.raises(ValueError, match="unknown parts \\['planet'\\]"):
        compile_kernels(('plant', 'planet'))
    with pytest.raises(ValueError, match="unknown laws \\['lqr'\\]"):
        compile_kernels(('controller',), laws=('pid', 'lqr'))
    with pytest.raises(SystemExit):
        main(['controller', '--laws', 'lqr'])
    compile_kernels(PARTS)      # every part, from the cache the session start filled


def test_old_cache_folders_are_pruned_and_recent_or_foreign_ones_kept(tmp_path):
    now = 1.0e9
    day = 86400.0
    ages = {'a' * 16: 5 * day, 'b' * 16: 4 * day, 'c' * 16: 3 * day, 'd' * 16: 2 * day,
            'e' * 16: 1 * day, 'f' * 16: 60.0, 'notahash': 9 * day}
    for name, age in ages.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / 'index.nbi').write_text('x')
        os.utime(tmp_path / name, (now - age, now - age))
    in_use = tmp_path / ('a' * 16)      # the oldest, but the one this process uses
    removed = jit.prune_caches(tmp_path, keep=in_use, now_s=now)
    # Kept: the one in use and the three most recently used others (f, e, d); c and b are
    # older and idle. f is recent anyway; a folder not named like a hash is not ours.
    assert sorted(p.name for p in removed) == ['b' * 16, 'c' * 16]
    assert sorted(p.name for p in tmp_path.iterdir()) == \
        sorted(['a' * 16, 'd' * 16, 'e' * 16, 'f' * 16, 'notahash'])


def test_a_recently_used_cache_folder_survives_however_many_there_are(tmp_path):
    now = 1.0e9
    for i in range(8):
        folder = tmp_path / f'{i:016x}'
        folder.mkdir()
        os.utime(folder, (now - 60.0 * i, now - 60.0 * i))     # all used within 8 minutes
    assert jit.prune_caches(tmp_path, keep=tmp_path / f'{0:016x}', now_s=now) == []
    assert len(list(tmp_path.iterdir())) == 8
