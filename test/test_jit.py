# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The compiled kernels' cache: keyed by the core's sources, so no kernel runs stale code."""
from __future__ import annotations

import os
import subprocess
import sys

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


def test_the_cache_folder_is_the_users_and_an_explicit_one_wins(tmp_path):
    code = 'import numba, anfitsmc_ros.core.jit; print(numba.config.CACHE_DIR)'
    env = {**os.environ, 'XDG_CACHE_HOME': str(tmp_path)}
    env.pop('NUMBA_CACHE_DIR', None)
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, check=True).stdout.split()[-1]
    assert out == str(tmp_path / 'anfitsmc_ros' / 'numba' / jit._sources_hash())
    env['NUMBA_CACHE_DIR'] = str(tmp_path / 'mine')
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, check=True).stdout.split()[-1]
    assert out == str(tmp_path / 'mine')


def test_compile_kernels_names_an_unknown_part():
    import pytest
    from anfitsmc_ros.core.warm import PARTS, compile_kernels
    with pytest.raises(ValueError, match="unknown parts \\['planet'\\]"):
        compile_kernels(('plant', 'planet'))
    compile_kernels(PARTS)      # every part, from the cache the session start filled
