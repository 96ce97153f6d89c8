# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""ANFITSMC: adaptive non-singular fast integral terminal sliding mode control.

Written out, with the derivation of M and N, in docs/CONTROL_LAW.md.

Per channel (e = reference - state, J = m or I, k the drag on the channel's rate):

    s = ∫e + e + eta sig(e)^p + mu sig(de)^n
    a = dd_ref + M (e + de) max(|de|, eps)^(1-n) + N |e|^(p-1) sig(de)^(2-n)
        + (k_hat/J) rate + sigma_hat tanh(s/b) + h s,          M = 1/(mu n), N = eta p/(mu n)
    d/dt k_hat     = (gamma/J) rate s - k_leak (k_hat - k_hat(0))          onto [0, k_max]
    d/dt sigma_hat = lambda s tanh(s/b) - sigma_leak (sigma_hat - sigma_hat(0))
                                                                        onto [0, sigma_max]
    both frozen while |s| < adaptation_deadzone      (leakages, dead zone: 0 = off = paper)

States advance by explicit Euler over the update's step (the controller's period unless the update
is told the time since the last sample, base.ControllerBase.update); the surface of step k uses the
integral up to step k-1, and the estimates used at step k are those after step k-1; the leakage is
integrated exactly over the step (a factor exp(-leak dt), stable for any rate). While a channel's
output saturates, its integral holds (anti-windup); the estimates keep adapting, bounded by the
projection.
"""
from __future__ import annotations

import math

from anfitsmc_ros.core.controllers import laws, layout
from anfitsmc_ros.core.controllers.base import ControllerBase, StateVector


class Anfitsmc(ControllerBase):
    """The paper's controller with the corrections of docs/CONTROL_LAW.md."""

    name = 'anfitsmc'
    law_code = laws.ANFITSMC

    def _configure(self, gains: dict) -> None:
        table = self._axis_gains
        dt = self.dt_s
        # Per axis, derived once: the exponents, M = 1/(mu n), N = eta p/(mu n), 1/b and 1/J.
        for i, (eta, mu, p, n, b, h, j) in enumerate(zip(
                gains['eta'], gains['mu'], gains['p'], gains['n'], gains['b'], gains['h'],
                self._scale)):
            table[i, laws.A_ETA:laws.A_INV_J + 1] = (
                eta, mu, p, n, 2.0 - n, 1.0 - n, p - 1.0, 1.0 / (mu * n), eta * p / (mu * n),
                1.0 / b, h, 1.0 / j)
        table[:, laws.A_GAMMA_OVER_J] = [g / j for g, j in zip(gains['gamma'], self._scale)]
        table[:, laws.A_LAMBDA] = gains['lambda']
        table[:, laws.A_K_MAX] = gains['k_max']
        table[:, laws.A_SIGMA_MAX] = gains['sigma_max']
        # Robust adaptation (docs/CONTROL_LAW.md#robust-adaptation): the leakage's exact
        # decay over one period, the values it decays toward, the dead zone on |s|.
        table[:, laws.A_K_DECAY] = [math.exp(-rate * dt) for rate in gains['k_leakage']]
        table[:, laws.A_SIGMA_DECAY] = [math.exp(-rate * dt) for rate in gains['sigma_leakage']]
        table[:, laws.A_K_REST] = gains['k_hat_initial']
        table[:, laws.A_SIGMA_REST] = gains['sigma_hat_initial']
        table[:, laws.A_DEADZONE] = gains['adaptation_deadzone']
        table[:, laws.A_K_LEAK] = gains['k_leakage']
        table[:, laws.A_SIGMA_LEAK] = gains['sigma_leakage']
        # All off (Table 2): the advance takes the paper's loop, untouched, bit for bit.
        self._constants[layout.C_ROBUST] = float(any(
            v > 0.0 for v in (*gains['k_leakage'], *gains['sigma_leakage'],
                              *gains['adaptation_deadzone'])))
        #: The estimates per axis, over the kernel's arrays.
        self.k_hat = StateVector(self._k_hat)
        self.sigma_hat = StateVector(self._sigma_hat)

    def _reset_estimates(self) -> None:
        self._k_hat[:] = self.gains['k_hat_initial']
        self._sigma_hat[:] = self.gains['sigma_hat_initial']

    def _estimates(self) -> tuple:
        return self.k_hat, self.sigma_hat
