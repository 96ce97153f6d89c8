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


def test_a_part_not_in_the_cache_is_announced_on_the_first_line_then_loads_silently(tmp_path):
    # The kernels in a cache of their own, as a fresh install or a change of the core leaves
    # it before core.warm ran: numba's entries copied (so the test need not compile for a
    # minute), the parts' records of core.warm left out.
    import numba
    cache = tmp_path / 'cache'
    shutil.copytree(numba.config.CACHE_DIR, cache,
                    ignore=shutil.ignore_patterns('compiled-*'))
    env = {**os.environ, 'NUMBA_CACHE_DIR': str(cache)}
    code = 'from anfitsmc_ros.core.warm import compile_kernels; compile_kernels(("controller",))'
    first = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                           text=True, check=True, timeout=300).stderr.splitlines()
    assert first[0].startswith('compiling the kernels of controller once'), first
    assert re.search(r'about \d+ s', first[0]) and str(cache) in first[0]
    assert re.fullmatch(r'kernels compiled in \d+ s', first[-1]), first
    assert sorted(p.name for p in cache.glob('compiled-*')) == \
        [f'compiled-controller-{jit._sources_hash()}']
    again = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                           text=True, check=True, timeout=300)
    assert again.stderr == ''


def test_compile_kernels_names_an_unknown_part():
    import pytest
    from anfitsmc_ros.core.warm import PARTS, compile_kernels
    with pytest.raises(ValueError, match="unknown parts \\['planet'\\]"):
        compile_kernels(('plant', 'planet'))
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
