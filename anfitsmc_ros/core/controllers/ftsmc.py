# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""FTSMC baseline (docs/CONTROL_LAW.md#baselines): fast terminal sliding mode, no adaptation.

    s = de + alpha e + beta sig(e)^(q/p)                          0 < q/p < 1
    a = dd_ref + alpha de + beta (q/p) max(|e|, eps)^(q/p - 1) de
        + k1 s + k2 sig(s)^r + (k_drag/J) rate                     0 < r < 1

so that ds/dt = -k1 s - k2 sig(s)^r - f (the fast terminal reaching law) away from the floor.
"""
from __future__ import annotations

from anfitsmc_ros.core.controllers import laws
from anfitsmc_ros.core.controllers.base import ControllerBase


class Ftsmc(ControllerBase):
    """Fast terminal sliding mode control with the shared allocation, filter and saturations."""

    name = 'ftsmc'
    law_code = laws.FTSMC

    def _configure(self, gains: dict) -> None:
        table = self._axis_gains
        table[:, laws.F_ALPHA] = gains['alpha']
        table[:, laws.F_BETA] = gains['beta']
        table[:, laws.F_QP] = gains['q_over_p']
        table[:, laws.F_K1] = gains['k1']
        table[:, laws.F_K2] = gains['k2']
        table[:, laws.F_R] = gains['r']
