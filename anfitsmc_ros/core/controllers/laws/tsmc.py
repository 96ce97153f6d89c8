# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""TSMC baseline (docs/CONTROL_LAW.md#baselines): terminal sliding mode, no adaptation.

    s = de + beta sig(e)^(q/p)                                    0 < q/p < 1
    a = dd_ref + beta (q/p) max(|e|, eps)^(q/p - 1) de + k tanh(s/b) + (k_drag/J) rate

With the nominal drag cancelled this gives ds/dt = -k tanh(s/b) - f away from the floor.
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.controllers.laws import integrate_nothing, terminal_powers
from anfitsmc_ros.core.controllers.registry import Law, register
from anfitsmc_ros.core.controllers.rules import POSITIVE, SearchRange, per_axis, scalar
from anfitsmc_ros.core.jit import kernel

POSITION, ATTITUDE, ALL_AXES = (0, 1, 2), (3, 4, 5), (0, 1, 2, 3, 4, 5)


@kernel
def tsmc_axis(gains, states, e: float, de: float, dd_ref: float,
              rate: float) -> tuple[float, float, float, int]:
    """TSMC on one channel."""
    qp = gains.q_over_p
    sig_e, floored, status = terminal_powers(e, qp, gains.epsilon)
    if status:
        return 0.0, 0.0, 0.0, status
    s = de + gains.beta * sig_e
    a = (dd_ref + gains.beta * qp * floored * de
         + gains.k * math.tanh(s / gains.b) + gains.drag * rate)
    return a, s, 0.0, 0


LAW = register(Law(
    name='tsmc',
    title='terminal sliding mode control',
    gains={
        'beta': per_axis('beta', 'weight of sig(e)^(q/p) in the surface', **POSITIVE),
        'q_over_p': per_axis('q_over_p', 'terminal power q/p of the surface (-)',
                             lower=0.0, upper=1.0),
        'k': per_axis('k', 'switching gain of k*tanh(s/b) (m/s^2; rad/s^2)', **POSITIVE),
        'b': per_axis('b', 'boundary-layer width of tanh(s/b) (surface units)', **POSITIVE),
        'epsilon': scalar('epsilon', 'floor of |e| in |e|^(q/p-1) (axis unit)', **POSITIVE),
    },
    record=tuple((name, np.float64) for name in ('beta', 'q_over_p', 'k', 'b', 'epsilon')),
    axis=tsmc_axis,
    advance=integrate_nothing,
    search=(SearchRange('beta_position', 'beta', POSITION, 0.05, 20.0),
            SearchRange('beta_attitude', 'beta', ATTITUDE, 1.0, 500.0),
            SearchRange('k_position', 'k', POSITION, 0.5, 50.0),
            SearchRange('k_attitude', 'k', ATTITUDE, 5.0, 1000.0),
            SearchRange('b_position', 'b', POSITION, 0.005, 2.0),
            SearchRange('b_attitude', 'b', ATTITUDE, 0.005, 2.0),
            SearchRange('q_over_p', 'q_over_p', ALL_AXES, 0.3, 0.95)),
    rank=1))
