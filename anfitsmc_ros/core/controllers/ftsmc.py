"""FTSMC baseline (CONTROL.md §8): fast terminal sliding mode, no adaptation, no integral.

    s = de + alpha e + beta sig(e)^(q/p)                          0 < q/p < 1
    a = dd_ref + alpha de + beta (q/p) max(|e|, eps)^(q/p - 1) de
        + k1 s + k2 sig(s)^r + (k_drag/J) rate                     0 < r < 1

so that ds/dt = -k1 s - k2 sig(s)^r - f (the fast terminal reaching law) away from the floor.
"""
from __future__ import annotations

from anfitsmc_ros.core.controllers.base import ControllerBase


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
        abs_e = e if e >= 0.0 else -e
        sig_e = abs_e ** qp if e >= 0.0 else -(abs_e ** qp)
        s = de + self._alpha[i] * e + self._beta[i] * sig_e
        floored = abs_e if abs_e > self._eps else self._eps
        abs_s = s if s >= 0.0 else -s
        sig_s = abs_s ** self._r[i] if s >= 0.0 else -(abs_s ** self._r[i])
        a = (dd_ref + self._alpha[i] * de + self._beta[i] * qp * floored ** (qp - 1.0) * de
             + self._k1[i] * s + self._k2[i] * sig_s + self._nominal_drag[i] * rate)
        return a, s
