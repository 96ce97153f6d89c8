# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Sign-preserving powers and the epsilon-floored power of the sliding-mode laws.

Compiled kernels of plain floats (core.jit): the laws call them from inside the controller's
kernel; called from Python they give the same numbers. An overflowing power gives Inf (the laws
check for it, base.ControllerBase.update refuses), where Python's ``**`` would raise.
"""
from __future__ import annotations

import math

from anfitsmc_ros.core.jit import kernel


@kernel
def sig(value: float, exponent: float) -> float:
    """Sign-preserving power ``sig(a)^r = |a|^r * sign(a)``; ``sig(0)^r = 0`` for ``r > 0``."""
    if value > 0.0:
        return value ** exponent
    if value < 0.0:
        return -((-value) ** exponent)
    return 0.0


@kernel
def floored_power(value: float, exponent: float, floor: float) -> float:
    """``max(|a|, floor)^r``: a bounded stand-in for ``|a|^r`` when ``r < 0``.

    ``|ė|^{1-n}`` with ``1 < n < 2`` is unbounded at ``ė = 0``; the floor is the only place the
    laws depart from the exact expression, and only while ``|a| < floor``.
    """
    magnitude = value if value >= 0.0 else -value
    if magnitude < floor:
        magnitude = floor
    return magnitude ** exponent


@kernel
def abs_power(value: float, exponent: float) -> float:
    """``|a|^r`` for ``r >= 0`` (``0^r = 0`` for ``r > 0``, ``1`` for ``r = 0``)."""
    return math.fabs(value) ** exponent
