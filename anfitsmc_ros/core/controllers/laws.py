# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The four control laws per channel, compiled (core.jit): the one implementation of each.

Each law is a kernel ``<law>_axis(g, i, e, de, dd_ref, rate, ...) -> (a, s, tanh_s, status)``
giving the commanded second derivative ``a`` and the surface ``s`` of channel ``i`` from row
``i`` of its gain table ``g`` (6, GAIN_COLUMNS; the columns of each law below, filled by its
class in anfitsmc.py, tsmc.py, ftsmc.py, pid.py), and what it integrates after the update
(``anfitsmc_advance``, ``integrate_errors``). The formulas are in those modules' docstrings and
in docs/CONTROL_LAW.md; the arithmetic is written in the order the Python laws used, so the
numbers are the same to the last bit.

``status`` is 0, or the code of the error Python's ``**`` would have raised for finite
operands whose power overflows (:data:`POWER_OVERFLOW`) or is 0 to a negative power
(:data:`POWER_ZERO_DIVISION`): the controller refuses that input as it did before.
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.controllers.sliding import floored_power, sig
from anfitsmc_ros.core.jit import kernel

#: Law codes of the controller kernel (base.ControllerBase.law_code).
ANFITSMC, TSMC, FTSMC, PID = 0, 1, 2, 3
#: Status of a power that Python's ``**`` refuses with OverflowError / ZeroDivisionError.
POWER_OVERFLOW, POWER_ZERO_DIVISION = 5, 6

#: Columns of the gain table. Shared: the nominal drag k/J of the channel.
DRAG = 0
#: ANFITSMC: the exponents and M = 1/(mu n), N = eta p/(mu n), 1/b, h, 1/J; the adaptation;
#: the leakages' decay over one period, their rates and rests, the dead zone.
(A_ETA, A_MU, A_P, A_N, A_TWO_MINUS_N, A_ONE_MINUS_N, A_P_MINUS_ONE, A_M, A_N_COEF, A_INV_B,
 A_H, A_INV_J, A_GAMMA_OVER_J, A_LAMBDA, A_K_MAX, A_SIGMA_MAX, A_K_DECAY, A_SIGMA_DECAY,
 A_K_REST, A_SIGMA_REST, A_DEADZONE, A_K_LEAK, A_SIGMA_LEAK) = range(1, 24)
#: TSMC.
T_BETA, T_QP, T_K, T_B = range(1, 5)
#: FTSMC.
F_ALPHA, F_BETA, F_QP, F_K1, F_K2, F_R = range(1, 7)
#: PID.
P_KP, P_KI, P_KD = range(1, 4)
#: Width of the gain table.
GAIN_COLUMNS = 24


@kernel
def power_status(base: float, value: float) -> int:
    """0, or the status of the exception Python's ``base ** y`` raises for this ``value``."""
    if math.isinf(value) and math.isfinite(base):
        return POWER_ZERO_DIVISION if base == 0.0 else POWER_OVERFLOW
    return 0


@kernel
def anfitsmc_axis(g: np.ndarray, i: int, e: float, de: float, dd_ref: float, rate: float,
                  integral: float, k_hat: float, sigma_hat: float,
                  eps: float) -> tuple[float, float, float, int]:
    """ANFITSMC on channel ``i`` (anfitsmc.py); also returns ``tanh(s/b)`` for the advance."""
    abs_e = e if e >= 0.0 else -e
    abs_de = de if de >= 0.0 else -de
    sig_e_p = abs_e ** g[i, A_P]
    status = power_status(abs_e, sig_e_p)
    if status:
        return 0.0, 0.0, 0.0, status
    if e < 0.0:
        sig_e_p = -sig_e_p
    pow_de_n = abs_de ** g[i, A_N]
    status = power_status(abs_de, pow_de_n)
    if status:
        return 0.0, 0.0, 0.0, status
    pow_de_2n = abs_de ** g[i, A_TWO_MINUS_N]
    status = power_status(abs_de, pow_de_2n)
    if status:
        return 0.0, 0.0, 0.0, status
    if de < 0.0:
        pow_de_n, pow_de_2n = -pow_de_n, -pow_de_2n
    s = integral + e + g[i, A_ETA] * sig_e_p + g[i, A_MU] * pow_de_n
    floored = abs_de if abs_de > eps else eps
    tanh_s = math.tanh(s * g[i, A_INV_B])
    floored_pow = floored ** g[i, A_ONE_MINUS_N]
    status = power_status(floored, floored_pow)
    if status:
        return 0.0, 0.0, 0.0, status
    e_pow = abs_e ** g[i, A_P_MINUS_ONE]
    status = power_status(abs_e, e_pow)
    if status:
        return 0.0, 0.0, 0.0, status
    a = (dd_ref
         + g[i, A_M] * (e + de) * floored_pow
         + g[i, A_N_COEF] * e_pow * pow_de_2n
         + k_hat * g[i, A_INV_J] * rate
         + sigma_hat * tanh_s
         + g[i, A_H] * s)
    return a, s, tanh_s, 0


@kernel
def anfitsmc_advance(g: np.ndarray, robust: bool, dt_s: float, period_s: float,
                     integral: np.ndarray, k_hat: np.ndarray, sigma_hat: np.ndarray,
                     errors: np.ndarray, rates: np.ndarray, surfaces: np.ndarray,
                     tanh_s: np.ndarray, frozen: np.ndarray) -> None:
    """Integrate the ANFITSMC states over ``dt_s`` in place (explicit Euler, anti-windup).

    ``robust`` False is the paper's loop; True adds the leakages (their exact decay over the
    step) and the dead zone (anfitsmc.py).
    """
    if not robust:
        for i in range(6):
            s = surfaces[i]
            if not frozen[i]:           # anti-windup: a saturated channel's integral holds
                integral[i] += dt_s * errors[i]
            k = k_hat[i] + dt_s * g[i, A_GAMMA_OVER_J] * rates[i] * s
            k_max = g[i, A_K_MAX]
            k_hat[i] = 0.0 if k < 0.0 else (k_max if k > k_max else k)
            sig_new = sigma_hat[i] + dt_s * g[i, A_LAMBDA] * s * tanh_s[i]
            sigma_max = g[i, A_SIGMA_MAX]
            sigma_hat[i] = 0.0 if sig_new < 0.0 else (sigma_max if sig_new > sigma_max
                                                      else sig_new)
        return
    for i in range(6):
        s = surfaces[i]
        if not frozen[i]:
            integral[i] += dt_s * errors[i]
        if (s if s >= 0.0 else -s) < g[i, A_DEADZONE]:
            continue                    # inside the dead zone nothing adapts, nor leaks
        if dt_s != period_s:            # the exact decay over this step, not over the period
            k_decay = math.exp(-g[i, A_K_LEAK] * dt_s)
            sigma_decay = math.exp(-g[i, A_SIGMA_LEAK] * dt_s)
        else:
            k_decay, sigma_decay = g[i, A_K_DECAY], g[i, A_SIGMA_DECAY]
        k = k_hat[i]
        if k_decay != 1.0:
            k = g[i, A_K_REST] + (k - g[i, A_K_REST]) * k_decay
        k += dt_s * g[i, A_GAMMA_OVER_J] * rates[i] * s
        k_max = g[i, A_K_MAX]
        k_hat[i] = 0.0 if k < 0.0 else (k_max if k > k_max else k)
        sig_new = sigma_hat[i]
        if sigma_decay != 1.0:
            sig_new = g[i, A_SIGMA_REST] + (sig_new - g[i, A_SIGMA_REST]) * sigma_decay
        sig_new += dt_s * g[i, A_LAMBDA] * s * tanh_s[i]
        sigma_max = g[i, A_SIGMA_MAX]
        sigma_hat[i] = 0.0 if sig_new < 0.0 else (sigma_max if sig_new > sigma_max else sig_new)


@kernel
def _terminal_powers(e: float, qp: float, eps: float) -> tuple[float, float, int]:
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
def tsmc_axis(g: np.ndarray, i: int, e: float, de: float, dd_ref: float, rate: float,
              eps: float) -> tuple[float, float, int]:
    """TSMC on channel ``i`` (tsmc.py)."""
    qp = g[i, T_QP]
    sig_e, floored, status = _terminal_powers(e, qp, eps)
    if status:
        return 0.0, 0.0, status
    s = de + g[i, T_BETA] * sig_e
    a = (dd_ref + g[i, T_BETA] * qp * floored * de
         + g[i, T_K] * math.tanh(s / g[i, T_B]) + g[i, DRAG] * rate)
    return a, s, 0


@kernel
def ftsmc_axis(g: np.ndarray, i: int, e: float, de: float, dd_ref: float, rate: float,
               eps: float) -> tuple[float, float, int]:
    """FTSMC on channel ``i`` (ftsmc.py)."""
    qp = g[i, F_QP]
    sig_e, floored, status = _terminal_powers(e, qp, eps)
    if status:
        return 0.0, 0.0, status
    s = de + g[i, F_ALPHA] * e + g[i, F_BETA] * sig_e
    sig_s = sig(s, g[i, F_R])
    status = power_status(s if s >= 0.0 else -s, sig_s)
    if status:
        return 0.0, 0.0, status
    a = (dd_ref + g[i, F_ALPHA] * de
         + g[i, F_BETA] * qp * floored * de
         + g[i, F_K1] * s + g[i, F_K2] * sig_s + g[i, DRAG] * rate)
    return a, s, 0


@kernel
def pid_axis(g: np.ndarray, i: int, e: float, de: float, dd_ref: float, rate: float,
             integral: float) -> float:
    """Return the cascaded PID's commanded second derivative on channel ``i`` (pid.py)."""
    return (dd_ref + g[i, P_KP] * e + g[i, P_KI] * integral + g[i, P_KD] * de
            + g[i, DRAG] * rate)


@kernel
def integrate_errors(dt_s: float, integral: np.ndarray, errors: np.ndarray,
                     frozen: np.ndarray) -> None:
    """Explicit Euler on the error integrals; anti-windup holds a saturated channel's."""
    for i in range(6):
        if not frozen[i]:
            integral[i] += dt_s * errors[i]
