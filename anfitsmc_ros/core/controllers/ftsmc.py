# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""FTSMC baseline (docs/CONTROL_LAW.md#baselines): fast terminal sliding mode, no adaptation.

    s = de + alpha e + beta sig(e)^(q/p)                          0 < q/p < 1
    a = dd_ref + alpha de + beta (q/p) max(|e|, eps)^(q/p - 1) de
        + k1 s + k2 sig(s)^r + (k_drag/J) rate                     0 < r < 1

so that ds/dt = -k1 s - k2 sig(s)^r - f (the fast terminal reaching law) away from the floor.
"""
from __future__ import annotations

from anfitsmc_ros.core.controllers.base import ControllerBase
from anfitsmc_ros.core.controllers.sliding import floored_power, sig


class Ftsmc(ControllerBase):
    """Fast terminal sliding mode control with the shared allocation, filter and saturations."""

    name = 'ftsmc'

    def _configure(self, gains: dict) -> None:
        self._alpha = list(gains['alpha'])
        self._beta = list(gains['beta'])
        self._qp = list(gains['q_over_p'])
        self._k1 = list(gains['k1'])
        self._k2 = list(gains['k2'])
        self._r = list(gains['r'])
        self._eps = float(gains['epsilon'])

    def _axis_law(self, i: int, e: float, de: float, dd_ref: float, rate: float
                  ) -> tuple[float, float]:
        qp = self._qp[i]
        s = de + self._alpha[i] * e + self._beta[i] * sig(e, qp)
        a = (dd_ref + self._alpha[i] * de
             + self._beta[i] * qp * floored_power(e, qp - 1.0, self._eps) * de
             + self._k1[i] * s + self._k2[i] * sig(s, self._r[i]) + self._nominal_drag[i] * rate)
        return a, s
