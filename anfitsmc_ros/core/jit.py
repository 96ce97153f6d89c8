# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The one decorator of the core's compiled kernels, and the disk cache they share.

A kernel is a numba function of floats, ints and float64/int64 arrays that the nodes, the batch
simulator and the campaigns all run; ``NUMBA_DISABLE_JIT=1`` runs the same source as Python.
The error model, the cache folder and its pruning: docs/CORE.md, "Compiled kernels".
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import sys
import time
from pathlib import Path

import numba
from numba.core import types
from numba.extending import intrinsic

_CORE = Path(__file__).resolve().parent
#: Cache folders kept, the one in use included (the most recently used first).
KEEP_CACHES = 4
#: A cache folder used this recently (s) is never pruned.
IDLE_BEFORE_PRUNE_S = 3600.0
_CACHE_NAME = re.compile(r'[0-9a-f]{16}\Z')


def _sources_hash() -> str:
    digest = hashlib.sha256()
    for path in sorted(_CORE.rglob('*.py')):
        digest.update(path.relative_to(_CORE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _cache_root() -> Path:
    """Where the cache folders of every version live: the venv's, else the user's."""
    in_venv = sys.prefix != sys.base_prefix
    if in_venv and os.access(sys.prefix, os.W_OK):
        return Path(sys.prefix) / 'var' / 'cache' / 'anfitsmc_ros' / 'numba'
    base = os.environ.get('XDG_CACHE_HOME') or str(Path.home() / '.cache')
    return Path(base) / 'anfitsmc_ros' / 'numba'


def _cache_dir() -> Path:
    return _cache_root() / _sources_hash()


def _location() -> str:
    """Return a short key of where the core's sources are, and of their files' stamps.

    numba files a kernel under a hash of its source folder's path, and drops an entry whose
    source file's modification time or size differ from those it was compiled from: the same
    sources at another path (a second clone) or rewritten (a checkout, a stash) compile afresh,
    so a part is recorded per location and stamps too.
    """
    digest = hashlib.sha1(str(_CORE).encode())
    for path in sorted(_CORE.rglob('*.py')):
        stat = path.stat()
        digest.update(f'{path.relative_to(_CORE).as_posix()} {stat.st_mtime!r} '
                      f'{stat.st_size}'.encode())
    return digest.hexdigest()[:8]


def _marker(part: str) -> Path | None:
    # The hash is in the name too: a NUMBA_CACHE_DIR of the user is not keyed by version.
    folder = numba.config.CACHE_DIR
    return Path(folder) / f'compiled-{part}-{_sources_hash()}-{_location()}' if folder else None


def kernels_cached(part: str) -> bool:
    """Whether the kernels of ``part`` (a core.warm part) are in the cache in use.

    False when :func:`mark_cached` was not called for this version of the core at this
    location since its files were written, or when there is no cache folder of ours (numba's
    own locations): then a process may have to compile.
    """
    marker = _marker(part)
    return marker is not None and marker.exists()


def mark_cached(part: str) -> None:
    """Record that the kernels of ``part`` are compiled into the cache in use."""
    marker = _marker(part)
    if marker is not None:
        try:
            marker.touch()
        except OSError:     # a read-only cache: the next process announces a compilation
            pass


def prune_caches(root: Path, keep: Path, now_s: float | None = None) -> list[Path]:
    """Remove the cache folders under ``root`` past the :data:`KEEP_CACHES` most recently used.

    ``keep`` (the folder in use) always stays, and so does any folder used within
    :data:`IDLE_BEFORE_PRUNE_S`; only folders named like a sources hash are touched. Failures
    are ignored: a folder left behind costs disk space, never a flight.

    Returns
    -------
    list of Path
        The folders removed.
    """
    now_s = time.time() if now_s is None else now_s
    try:
        folders = [p for p in root.iterdir() if p.is_dir() and _CACHE_NAME.match(p.name)]
        used = {p: p.stat().st_mtime for p in folders}
    except OSError:
        return []
    others = sorted((p for p in folders if p != keep), key=used.get, reverse=True)
    removed = []
    for folder in others[KEEP_CACHES - 1:]:
        if now_s - used[folder] >= IDLE_BEFORE_PRUNE_S:
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


def _use_keyed_cache() -> None:
    if os.environ.get('NUMBA_CACHE_DIR'):
        return
    folder = _cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)        # "used": what pruning orders by
    except OSError:     # no writable home: numba's own locations (next to the sources)
        return
    prune_caches(folder.parent, keep=folder)
    # Read by numba when a cached function is decorated, so it must be set before any kernel.
    numba.config.CACHE_DIR = str(folder)


_use_keyed_cache()

kernel = numba.njit(cache=True, nogil=True, error_model='numpy')

#: A kernel of the plant's hot path that takes arrays: inlined into its caller by numba itself.
#: A compiled call increments and decrements the reference count of every array argument (an
#: atomic operation each, out of line); in the RK4 step those counts were most of its time.
hot_kernel = numba.njit(cache=True, nogil=True, error_model='numpy', inline='always')


@intrinsic
def fma(typingctx, a, b, c):
    """Compute ``a * b + c`` rounded once (LLVM's fma, exact on every CPU).

    Where numpy's BLAS (``v @ v``, ``R.T @ v``) would compute a chain of fused multiply-adds,
    the kernels write that chain, so they and numpy on the same floats give the same bits.
    """
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)
    return sig, codegen
