# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""TSMC baseline (docs/CONTROL_LAW.md#baselines): terminal sliding mode, no adaptation.

    s = de + beta sig(e)^(q/p)                                    0 < q/p < 1
    a = dd_ref + beta (q/p) max(|e|, eps)^(q/p - 1) de + k tanh(s/b) + (k_drag/J) rate

With the nominal drag cancelled this gives ds/dt = -k tanh(s/b) - f away from the floor.
"""
from __future__ import annotations

import math

from anfitsmc_ros.core.controllers.base import ControllerBase
from anfitsmc_ros.core.controllers.sliding import floored_power, sig


class Tsmc(ControllerBase):
    """Terminal sliding mode control with the shared allocation, filter and saturations."""

    name = 'tsmc'

    def _configure(self, gains: dict) -> None:
        self._beta = list(gains['beta'])
        self._qp = list(gains['q_over_p'])
        self._k = list(gains['k'])
        self._b = list(gains['b'])
        self._eps = float(gains['epsilon'])

    def _axis_law(self, i: int, e: float, de: float, dd_ref: float, rate: float
                  ) -> tuple[float, float]:
        qp = self._qp[i]
        s = de + self._beta[i] * sig(e, qp)
        a = (dd_ref + self._beta[i] * qp * floored_power(e, qp - 1.0, self._eps) * de
             + self._k[i] * math.tanh(s / self._b[i]) + self._nominal_drag[i] * rate)
        return a, s
