# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The one decorator of the core's compiled kernels.

A kernel is a plain function of floats, ints and float64 arrays (no Python objects), so numba
compiles it once and the nodes, the batch simulator and the campaigns all run the same machine
code. Compiled code is cached next to the source (or in the user's cache when that is not
writable), so only the first process after a change pays for the compilation.
``NUMBA_DISABLE_JIT=1`` runs the very same source as Python, for a debugger.

``error_model='numpy'``: a division by zero gives Inf/NaN as numpy does, instead of raising;
every kernel reports non-finite results through its return value, as the Python code did.
"""
from __future__ import annotations

import numba

kernel = numba.njit(cache=True, nogil=True, error_model='numpy')
