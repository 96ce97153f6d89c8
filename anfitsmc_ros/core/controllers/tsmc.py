# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""TSMC baseline (docs/CONTROL_LAW.md#baselines): terminal sliding mode, no adaptation.

    s = de + beta sig(e)^(q/p)                                    0 < q/p < 1
    a = dd_ref + beta (q/p) max(|e|, eps)^(q/p - 1) de + k tanh(s/b) + (k_drag/J) rate

With the nominal drag cancelled this gives ds/dt = -k tanh(s/b) - f away from the floor.
"""
from __future__ import annotations

from anfitsmc_ros.core.controllers import laws
from anfitsmc_ros.core.controllers.base import ControllerBase


class Tsmc(ControllerBase):
    """Terminal sliding mode control with the shared allocation, filter and saturations."""

    name = 'tsmc'
    law_code = laws.TSMC

    def _configure(self, gains: dict) -> None:
        table = self._axis_gains
        table[:, laws.T_BETA] = gains['beta']
        table[:, laws.T_QP] = gains['q_over_p']
        table[:, laws.T_K] = gains['k']
        table[:, laws.T_B] = gains['b']
