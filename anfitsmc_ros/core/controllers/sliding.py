# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Sign-preserving powers and the epsilon-floored power of the sliding-mode laws.

Plain floats and the ``math`` module: these run six times per control update.
"""
from __future__ import annotations

import math


def sig(value: float, exponent: float) -> float:
    """Sign-preserving power ``sig(a)^r = |a|^r * sign(a)``; ``sig(0)^r = 0`` for ``r > 0``."""
    if value > 0.0:
        return value ** exponent
    if value < 0.0:
        return -((-value) ** exponent)
    return 0.0


def floored_power(value: float, exponent: float, floor: float) -> float:
    """``max(|a|, floor)^r``: a bounded stand-in for ``|a|^r`` when ``r < 0``.

    ``|ė|^{1-n}`` with ``1 < n < 2`` is unbounded at ``ė = 0``; the floor is the only place the
    laws depart from the exact expression, and only while ``|a| < floor``.
    """
    magnitude = value if value >= 0.0 else -value
    if magnitude < floor:
        magnitude = floor
    return magnitude ** exponent


def abs_power(value: float, exponent: float) -> float:
    """``|a|^r`` for ``r >= 0`` (``0^r = 0`` for ``r > 0``, ``1`` for ``r = 0``)."""
    return math.fabs(value) ** exponent
