# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The control laws shipped with the package, one module each, and what they share.

Each module of this package declares one law and registers it (``registry.register``); the
registry imports them all. What is here: the refusal statuses of a law's arithmetic and the
kernels several laws use.

``status`` is 0, or the code of the error Python's ``**`` would raise for finite operands
whose power overflows (:data:`POWER_OVERFLOW`) or is 0 to a negative power
(:data:`POWER_ZERO_DIVISION`): the controller refuses that input.
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.controllers.sliding import floored_power, sig
from anfitsmc_ros.core.jit import kernel

#: Status of a power that Python's ``**`` refuses with OverflowError / ZeroDivisionError.
POWER_OVERFLOW, POWER_ZERO_DIVISION = 5, 6


@kernel
def power_status(base: float, value: float) -> int:
    """0, or the status of the exception Python's ``base ** y`` raises for this ``value``."""
    if math.isinf(value) and math.isfinite(base):
        return POWER_ZERO_DIVISION if base == 0.0 else POWER_OVERFLOW
    return 0


@kernel
def terminal_powers(e: float, qp: float, eps: float) -> tuple[float, float, int]:
    """``sig(e)^(q/p)`` and ``max(|e|, eps)^(q/p-1)`` of TSMC's and FTSMC's surfaces, checked.

    The status is :func:`power_status` of the first power that Python's ``**`` refused.
    """
    sig_e = sig(e, qp)
    status = power_status(e if e >= 0.0 else -e, sig_e)
    if status:
        return 0.0, 0.0, status
    floored = floored_power(e, qp - 1.0, eps)
    return sig_e, floored, power_status(max(abs(e), eps), floored)


@kernel
def integrate_errors(gains: np.ndarray, dt_s: float, period_s: float, states: np.ndarray,
                     channels: np.ndarray) -> None:
    """Explicit Euler on the error integrals; anti-windup holds a saturated channel's."""
    for i in range(6):
        if not channels[i].frozen:
            states[i].integral += dt_s * channels[i].error


@kernel
def integrate_nothing(gains: np.ndarray, dt_s: float, period_s: float, states: np.ndarray,
                      channels: np.ndarray) -> None:
    """Integrate nothing: the ``advance`` of a law without states."""
