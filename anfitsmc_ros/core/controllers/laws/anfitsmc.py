# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""ANFITSMC: adaptive non-singular fast integral terminal sliding mode control.

The law per channel, its adaptation, the robust variant and the order of the updates are
written out in docs/CONTROL_LAW.md; the gain record is filled by :func:`_configure`.
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.controllers.laws import power_status
from anfitsmc_ros.core.controllers.registry import Law, register
from anfitsmc_ros.core.controllers.rules import NON_NEGATIVE, POSITIVE, SearchRange, \
    per_axis, scalar
from anfitsmc_ros.core.jit import kernel

POSITION, ATTITUDE, ALL_AXES = (0, 1, 2), (3, 4, 5), (0, 1, 2, 3, 4, 5)


@kernel
def anfitsmc_axis(gains, states, e: float, de: float, dd_ref: float,
                  rate: float) -> tuple[float, float, float, int]:
    """ANFITSMC on one channel; ``aux`` is ``tanh(s/b)``, which the adaptation integrates."""
    abs_e = e if e >= 0.0 else -e
    abs_de = de if de >= 0.0 else -de
    sig_e_p = abs_e ** gains.p
    status = power_status(abs_e, sig_e_p)
    if status:
        return 0.0, 0.0, 0.0, status
    if e < 0.0:
        sig_e_p = -sig_e_p
    pow_de_n = abs_de ** gains.n
    status = power_status(abs_de, pow_de_n)
    if status:
        return 0.0, 0.0, 0.0, status
    pow_de_2n = abs_de ** gains.two_minus_n
    status = power_status(abs_de, pow_de_2n)
    if status:
        return 0.0, 0.0, 0.0, status
    if de < 0.0:
        pow_de_n, pow_de_2n = -pow_de_n, -pow_de_2n
    s = states.integral + e + gains.eta * sig_e_p + gains.mu * pow_de_n
    eps = gains.epsilon
    floored = abs_de if abs_de > eps else eps
    tanh_s = math.tanh(s * gains.inv_b)
    floored_pow = floored ** gains.one_minus_n
    status = power_status(floored, floored_pow)
    if status:
        return 0.0, 0.0, 0.0, status
    e_pow = abs_e ** gains.p_minus_one
    status = power_status(abs_e, e_pow)
    if status:
        return 0.0, 0.0, 0.0, status
    a = (dd_ref
         + gains.m_coef * (e + de) * floored_pow
         + gains.n_coef * e_pow * pow_de_2n
         + states.k_hat * gains.inv_j * rate
         + states.sigma_hat * tanh_s
         + gains.h * s)
    return a, s, tanh_s, 0


@kernel
def anfitsmc_advance(gains: np.ndarray, dt_s: float, period_s: float, states: np.ndarray,
                     channels: np.ndarray) -> None:
    """Integrate the integrals and estimates over ``dt_s`` in place (explicit Euler).

    ``robust`` 0 is the paper's loop; 1 adds the leakages (their exact decay over the step)
    and the dead zone. A channel's ``aux`` is its ``tanh(s/b)``.
    """
    if gains[0].robust == 0.0:
        for i in range(6):
            g, x, signals = gains[i], states[i], channels[i]
            s = signals.surface
            if not signals.frozen:      # anti-windup: a saturated channel's integral holds
                x.integral += dt_s * signals.error
            k = x.k_hat + dt_s * g.gamma_over_j * signals.rate * s
            k_max = g.k_max
            x.k_hat = 0.0 if k < 0.0 else (k_max if k > k_max else k)
            sig_new = x.sigma_hat + dt_s * g.lambda_gain * s * signals.aux
            sigma_max = g.sigma_max
            x.sigma_hat = 0.0 if sig_new < 0.0 else (sigma_max if sig_new > sigma_max
                                                     else sig_new)
        return
    for i in range(6):
        g, x, signals = gains[i], states[i], channels[i]
        s = signals.surface
        if not signals.frozen:
            x.integral += dt_s * signals.error
        if (s if s >= 0.0 else -s) < g.deadzone:
            continue                    # inside the dead zone nothing adapts, nor leaks
        if dt_s != period_s:            # the exact decay over this step, not over the period
            k_decay = math.exp(-g.k_leak * dt_s)
            sigma_decay = math.exp(-g.sigma_leak * dt_s)
        else:
            k_decay, sigma_decay = g.k_decay, g.sigma_decay
        k = x.k_hat
        if k_decay != 1.0:
            k = g.k_rest + (k - g.k_rest) * k_decay
        k += dt_s * g.gamma_over_j * signals.rate * s
        k_max = g.k_max
        x.k_hat = 0.0 if k < 0.0 else (k_max if k > k_max else k)
        sig_new = x.sigma_hat
        if sigma_decay != 1.0:
            sig_new = g.sigma_rest + (sig_new - g.sigma_rest) * sigma_decay
        sig_new += dt_s * g.lambda_gain * s * signals.aux
        sigma_max = g.sigma_max
        x.sigma_hat = 0.0 if sig_new < 0.0 else (sigma_max if sig_new > sigma_max else sig_new)


def _configure(records: np.ndarray, gains: dict, scale: list[float], dt_s: float) -> None:
    for i, (eta, mu, p, n, b, h, j) in enumerate(zip(
            gains['eta'], gains['mu'], gains['p'], gains['n'], gains['b'], gains['h'], scale)):
        g = records[i]
        g['eta'], g['mu'], g['p'], g['n'] = eta, mu, p, n
        g['two_minus_n'], g['one_minus_n'], g['p_minus_one'] = 2.0 - n, 1.0 - n, p - 1.0
        g['m_coef'], g['n_coef'] = 1.0 / (mu * n), eta * p / (mu * n)
        g['inv_b'], g['h'], g['inv_j'] = 1.0 / b, h, 1.0 / j
    records['gamma_over_j'] = [g / j for g, j in zip(gains['gamma'], scale)]
    records['lambda_gain'] = gains['lambda']
    records['k_max'] = gains['k_max']
    records['sigma_max'] = gains['sigma_max']
    # Robust adaptation (docs/CONTROL_LAW.md#robust-adaptation): the leakage's exact decay
    # over one period, the values it decays toward, the dead zone on |s|.
    records['k_decay'] = [math.exp(-rate * dt_s) for rate in gains['k_leakage']]
    records['sigma_decay'] = [math.exp(-rate * dt_s) for rate in gains['sigma_leakage']]
    records['k_rest'] = gains['k_hat_initial']
    records['sigma_rest'] = gains['sigma_hat_initial']
    records['deadzone'] = gains['adaptation_deadzone']
    records['k_leak'] = gains['k_leakage']
    records['sigma_leak'] = gains['sigma_leakage']
    records['epsilon'] = gains['epsilon']
    # All off (Table 2): the advance takes the paper's loop, untouched, bit for bit.
    records['robust'] = float(any(v > 0.0 for v in (
        *gains['k_leakage'], *gains['sigma_leakage'], *gains['adaptation_deadzone'])))


LAW = register(Law(
    name='anfitsmc',
    title="the paper's adaptive non-singular fast integral terminal sliding mode control",
    gains={
        'eta': per_axis('eta', 'weight of sig(e)^p in the surface (-)', **POSITIVE),
        'mu': per_axis('mu', 'weight of sig(de)^n in the surface (s^n / m^(n-1) per axis unit)',
                       **POSITIVE),
        'p': per_axis('p', 'power of the error in the surface, n < p < 2 (-)', lower=1.0,
                      upper=2.0),
        'n': per_axis('n', 'power of the error rate in the surface (-)', lower=1.0, upper=2.0),
        'gamma': per_axis('gamma', 'adaptation gain of the drag estimate k_hat (0 freezes it)',
                          **NON_NEGATIVE),
        'lambda': per_axis('lambda', 'adaptation gain of the disturbance bound sigma_hat '
                                     '(0 freezes it)', **NON_NEGATIVE),
        'b': per_axis('b', 'boundary-layer width of tanh(s/b) (surface units)', **POSITIVE),
        'h': per_axis('h', 'linear reaching gain on s (1/s)', **POSITIVE),
        'k_max': per_axis('k_max', 'upper projection bound of k_hat (N*s/m; N*m*s/rad)',
                          **POSITIVE),
        'sigma_max': per_axis('sigma_max', 'upper projection bound of sigma_hat (m/s^2; '
                              'rad/s^2)', **POSITIVE),
        # Setting an initial estimate in flight is how an estimate is re-seeded: it restarts
        # there. Every other gain leaves the estimates and the integral as they are (they
        # still mean drag, disturbance bound and error integral); a lowered bound clips them.
        'k_hat_initial': per_axis('k_hat_initial', 'initial drag estimate, 0 <= k_hat <= '
                                  'k_max', restarts=('k_hat',), **NON_NEGATIVE),
        'sigma_hat_initial': per_axis('sigma_hat_initial', 'initial disturbance-bound '
                                      'estimate, 0 <= sigma_hat <= sigma_max',
                                      restarts=('sigma_hat',), **NON_NEGATIVE),
        'epsilon': scalar('epsilon', 'floor of |de| in |de|^(1-n) (axis unit per s)',
                          **POSITIVE),
        # Robust adaptation (docs/CONTROL_LAW.md#robust-adaptation); 0 = off = the paper.
        'sigma_leakage': per_axis('sigma_leakage', 'leakage rate of sigma_hat toward '
                                  'sigma_hat_initial, sigma-modification (1/s; 0 = none)',
                                  default=0.0, **NON_NEGATIVE),
        'k_leakage': per_axis('k_leakage', 'leakage rate of k_hat toward k_hat_initial, '
                              'sigma-modification (1/s; 0 = none)', default=0.0,
                              **NON_NEGATIVE),
        'adaptation_deadzone': per_axis('adaptation_deadzone', 'no adaptation of k_hat, '
                                        'sigma_hat while |s| < this (surface units; 0 = none)',
                                        default=0.0, **NON_NEGATIVE),
    },
    order_rules=(('n', 'p', 'n < p'),
                 ('k_hat_initial', 'k_max', 'k_hat_initial <= k_max'),
                 ('sigma_hat_initial', 'sigma_max', 'sigma_hat_initial <= sigma_max')),
    record=tuple((name, np.float64) for name in (
        'eta', 'mu', 'p', 'n', 'two_minus_n', 'one_minus_n', 'p_minus_one', 'm_coef', 'n_coef',
        'inv_b', 'h', 'inv_j', 'gamma_over_j', 'lambda_gain', 'k_max', 'sigma_max', 'k_decay',
        'sigma_decay', 'k_rest', 'sigma_rest', 'deadzone', 'k_leak', 'sigma_leak', 'epsilon',
        'robust')),
    configure=_configure,
    axis=anfitsmc_axis,
    advance=anfitsmc_advance,
    states=('integral', 'k_hat', 'sigma_hat'),
    initial_states=lambda gains: {'k_hat': gains['k_hat_initial'],
                                  'sigma_hat': gains['sigma_hat_initial']},
    search=(SearchRange('eta_position', 'eta', POSITION, 0.2, 20.0),
            SearchRange('eta_attitude', 'eta', ATTITUDE, 1.0, 1000.0),
            SearchRange('mu_position', 'mu', POSITION, 0.05, 10.0),
            SearchRange('mu_attitude', 'mu', ATTITUDE, 0.05, 10.0),
            SearchRange('h_position', 'h', POSITION, 0.5, 50.0),
            SearchRange('h_attitude', 'h', ATTITUDE, 0.5, 500.0),
            SearchRange('lambda_position', 'lambda', POSITION, 0.05, 20.0),
            SearchRange('lambda_attitude', 'lambda', ATTITUDE, 0.001, 1.0),
            SearchRange('sigma_leakage', 'sigma_leakage', ALL_AXES, 0.001, 1.0),
            SearchRange('adaptation_deadzone', 'adaptation_deadzone', ALL_AXES, 0.0001, 0.05)),
    rank=0))
