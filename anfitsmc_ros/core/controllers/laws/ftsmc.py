# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""FTSMC baseline (docs/CONTROL_LAW.md#baselines): fast terminal sliding mode, no adaptation.

    s = de + alpha e + beta sig(e)^(q/p)                          0 < q/p < 1
    a = dd_ref + alpha de + beta (q/p) max(|e|, eps)^(q/p - 1) de
        + k1 s + k2 sig(s)^r + (k_drag/J) rate                     0 < r < 1

so that ds/dt = -k1 s - k2 sig(s)^r - f (the fast terminal reaching law) away from the floor.
"""
from __future__ import annotations

import numpy as np

from anfitsmc_ros.core.controllers.laws import integrate_nothing, power_status, \
    terminal_powers
from anfitsmc_ros.core.controllers.registry import Law, register
from anfitsmc_ros.core.controllers.rules import POSITIVE, SearchRange, per_axis, scalar
from anfitsmc_ros.core.controllers.sliding import sig
from anfitsmc_ros.core.jit import kernel

POSITION, ATTITUDE = (0, 1, 2), (3, 4, 5)


@kernel
def ftsmc_axis(gains, states, e: float, de: float, dd_ref: float,
               rate: float) -> tuple[float, float, float, int]:
    """FTSMC on one channel."""
    qp = gains.q_over_p
    sig_e, floored, status = terminal_powers(e, qp, gains.epsilon)
    if status:
        return 0.0, 0.0, 0.0, status
    s = de + gains.alpha * e + gains.beta * sig_e
    sig_s = sig(s, gains.r)
    status = power_status(s if s >= 0.0 else -s, sig_s)
    if status:
        return 0.0, 0.0, 0.0, status
    a = (dd_ref + gains.alpha * de
         + gains.beta * qp * floored * de
         + gains.k1 * s + gains.k2 * sig_s + gains.drag * rate)
    return a, s, 0.0, 0


_FIELDS = ('alpha', 'beta', 'q_over_p', 'k1', 'k2', 'r', 'epsilon')


LAW = register(Law(
    name='ftsmc',
    title='fast terminal sliding mode control',
    gains={
        'alpha': per_axis('alpha', 'linear weight of e in the surface (1/s)', **POSITIVE),
        'beta': per_axis('beta', 'weight of sig(e)^(q/p) in the surface', **POSITIVE),
        'q_over_p': per_axis('q_over_p', 'terminal power q/p of the surface (-)',
                             lower=0.0, upper=1.0),
        'k1': per_axis('k1', 'linear reaching gain on s (1/s)', **POSITIVE),
        'k2': per_axis('k2', 'gain of the terminal reaching term sig(s)^r', **POSITIVE),
        'r': per_axis('r', 'power of the terminal reaching term (-)', lower=0.0, upper=1.0),
        'epsilon': scalar('epsilon', 'floor of |e| in |e|^(q/p-1) (axis unit)', **POSITIVE),
    },
    record=tuple((name, np.float64) for name in _FIELDS),
    axis=ftsmc_axis,
    advance=integrate_nothing,
    search=(SearchRange('alpha_position', 'alpha', POSITION, 0.5, 50.0),
            SearchRange('alpha_attitude', 'alpha', ATTITUDE, 5.0, 500.0),
            SearchRange('beta_position', 'beta', POSITION, 0.05, 20.0),
            SearchRange('beta_attitude', 'beta', ATTITUDE, 0.5, 100.0),
            SearchRange('k1_position', 'k1', POSITION, 0.5, 50.0),
            SearchRange('k1_attitude', 'k1', ATTITUDE, 5.0, 1000.0),
            SearchRange('k2_position', 'k2', POSITION, 0.1, 20.0),
            SearchRange('k2_attitude', 'k2', ATTITUDE, 0.5, 100.0)),
    rank=2))
