# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The one decorator of the core's compiled kernels.

A kernel is a plain function of floats, ints and float64/int64 arrays (no Python objects), so
numba compiles it once and the nodes, the batch simulator and the campaigns all run the same
machine code. ``NUMBA_DISABLE_JIT=1`` runs the very same source as Python, for a debugger.

``error_model='numpy'``: a division by zero gives Inf/NaN as numpy does, instead of raising;
every kernel reports non-finite results through its return value, as the Python code did.

**Cache.** Compiled code is cached on disk, so only the first process after a change pays for
the compilation (about 10-20 s for all kernels). numba checks a cache entry against its own
source file only, so a kernel calling a changed kernel of another module would keep the old
machine code; the cache therefore lives in a folder named after a hash of every source file of
the core (``$XDG_CACHE_HOME/anfitsmc_ros/numba/<hash>``, default ``~/.cache``): any change to
the core starts a fresh cache. A ``NUMBA_CACHE_DIR`` set by the user wins.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
from numba.core import types
from numba.extending import intrinsic

_CORE = Path(__file__).resolve().parent


def _sources_hash() -> str:
    digest = hashlib.sha256()
    for path in sorted(_CORE.rglob('*.py')):
        digest.update(path.relative_to(_CORE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _cache_dir() -> Path:
    base = os.environ.get('XDG_CACHE_HOME') or str(Path.home() / '.cache')
    return Path(base) / 'anfitsmc_ros' / 'numba' / _sources_hash()


def _use_keyed_cache() -> None:
    if os.environ.get('NUMBA_CACHE_DIR'):
        return
    folder = _cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:     # no writable home: numba's own locations (next to the sources)
        return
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

    Where the Python code it replaced went through numpy's BLAS (``v @ v``, ``R.T @ v``),
    OpenBLAS computed a chain of fused multiply-adds; the kernels write the same chain so the
    numbers stayed the same bits.
    """
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)
    return sig, codegen
