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

from anfitsmc_ros.core.controllers.base import ControllerBase


class Anfitsmc(ControllerBase):
    """The paper's controller with the corrections of docs/CONTROL_LAW.md."""

    name = 'anfitsmc'

    def _configure(self, gains: dict) -> None:
        self._eps = float(gains['epsilon'])
        self._gamma_over_j = [g / j for g, j in zip(gains['gamma'], self._scale)]
        self._lambda = list(gains['lambda'])
        self._k_max = list(gains['k_max'])
        self._sigma_max = list(gains['sigma_max'])
        # Robust adaptation (docs/CONTROL_LAW.md#robust-adaptation): the leakage's exact
        # decay over one period, the values it decays toward, the dead zone on |s|.
        dt = self.dt_s
        self._k_decay = [math.exp(-rate * dt) for rate in gains['k_leakage']]
        self._sigma_decay = [math.exp(-rate * dt) for rate in gains['sigma_leakage']]
        self._k_rest = list(gains['k_hat_initial'])
        self._sigma_rest = list(gains['sigma_hat_initial'])
        self._deadzone = list(gains['adaptation_deadzone'])
        # All off (Table 2): _advance takes the paper's loop, untouched, bit for bit.
        self._robust = any(v > 0.0 for v in (*gains['k_leakage'], *gains['sigma_leakage'],
                                             *gains['adaptation_deadzone']))
        # Per axis, derived once: the exponents, M = 1/(mu n), N = eta p/(mu n), 1/b and 1/J.
        self._axis_constants = [
            (eta, mu, p, n, 2.0 - n, 1.0 - n, p - 1.0, 1.0 / (mu * n), eta * p / (mu * n),
             1.0 / b, h, 1.0 / j)
            for eta, mu, p, n, b, h, j in zip(gains['eta'], gains['mu'], gains['p'], gains['n'],
                                              gains['b'], gains['h'], self._scale)]

    def _reset_estimates(self) -> None:
        self.k_hat = [float(v) for v in self.gains['k_hat_initial']]
        self.sigma_hat = [float(v) for v in self.gains['sigma_hat_initial']]
        self._tanh = [0.0] * 6

    def _axis_law(self, i: int, e: float, de: float, dd_ref: float, rate: float
                  ) -> tuple[float, float]:
        # Inlined sig()/floored_power() (sliding.py) with per-axis constants in one tuple:
        # function calls and attribute look-ups would be most of the 20 us budget.
        eta, mu, p, n, two_minus_n, one_minus_n, p_minus_one, m_coef, n_coef, inv_b, h, \
            inv_j = self._axis_constants[i]
        abs_e = e if e >= 0.0 else -e
        abs_de = de if de >= 0.0 else -de
        sig_e_p = abs_e ** p
        if e < 0.0:
            sig_e_p = -sig_e_p
        pow_de_n = abs_de ** n
        pow_de_2n = abs_de ** two_minus_n
        if de < 0.0:
            pow_de_n, pow_de_2n = -pow_de_n, -pow_de_2n
        s = self.integral[i] + e + eta * sig_e_p + mu * pow_de_n
        floored = abs_de if abs_de > self._eps else self._eps
        tanh_s = math.tanh(s * inv_b)
        self._tanh[i] = tanh_s
        a = (dd_ref
             + m_coef * (e + de) * floored ** one_minus_n
             + n_coef * abs_e ** p_minus_one * pow_de_2n
             + self.k_hat[i] * inv_j * rate
             + self.sigma_hat[i] * tanh_s
             + h * s)
        return a, s

    def _estimates(self) -> tuple:
        # _tanh is scratch of one update (set by _axis_law, used by _advance): not a state.
        return self.k_hat, self.sigma_hat

    def _advance(self, errors: list, rates: list, surfaces: list, frozen: list) -> None:
        if self._robust:
            self._advance_robust(errors, rates, surfaces, frozen)
            return
        dt = self._step_s
        integral, k_hat, sigma_hat, tanh_s = self.integral, self.k_hat, self.sigma_hat, self._tanh
        gamma_over_j, lam = self._gamma_over_j, self._lambda
        k_max, sigma_max = self._k_max, self._sigma_max
        for i in range(6):
            s = surfaces[i]
            if not frozen[i]:               # anti-windup: a saturated channel's integral holds
                integral[i] += dt * errors[i]
            k = k_hat[i] + dt * gamma_over_j[i] * rates[i] * s
            k_hat[i] = 0.0 if k < 0.0 else (k_max[i] if k > k_max[i] else k)
            sig = sigma_hat[i] + dt * lam[i] * s * tanh_s[i]
            sigma_hat[i] = 0.0 if sig < 0.0 else (sigma_max[i] if sig > sigma_max[i] else sig)

    def _advance_robust(self, errors: list, rates: list, surfaces: list, frozen: list) -> None:
        """:meth:`_advance` with the leakages and the dead zone (any of them on)."""
        dt = self._step_s
        integral, k_hat, sigma_hat, tanh_s = self.integral, self.k_hat, self.sigma_hat, self._tanh
        gamma_over_j, lam = self._gamma_over_j, self._lambda
        k_max, sigma_max = self._k_max, self._sigma_max
        k_decay, sigma_decay = self._k_decay, self._sigma_decay
        if dt != self.dt_s:     # the exact decay over this step, not over the period
            k_decay = [math.exp(-rate * dt) for rate in self.gains['k_leakage']]
            sigma_decay = [math.exp(-rate * dt) for rate in self.gains['sigma_leakage']]
        k_rest, sigma_rest, deadzone = self._k_rest, self._sigma_rest, self._deadzone
        for i in range(6):
            s = surfaces[i]
            if not frozen[i]:               # anti-windup: a saturated channel's integral holds
                integral[i] += dt * errors[i]
            if (s if s >= 0.0 else -s) < deadzone[i]:
                continue                    # inside the dead zone nothing adapts, nor leaks
            k = k_hat[i]
            if k_decay[i] != 1.0:
                k = k_rest[i] + (k - k_rest[i]) * k_decay[i]
            k += dt * gamma_over_j[i] * rates[i] * s
            k_hat[i] = 0.0 if k < 0.0 else (k_max[i] if k > k_max[i] else k)
            sig = sigma_hat[i]
            if sigma_decay[i] != 1.0:
                sig = sigma_rest[i] + (sig - sigma_rest[i]) * sigma_decay[i]
            sig += dt * lam[i] * s * tanh_s[i]
            sigma_hat[i] = 0.0 if sig < 0.0 else (sigma_max[i] if sig > sigma_max[i] else sig)

    def _internals_estimates(self) -> tuple[tuple, tuple]:
        return tuple(self.k_hat), tuple(self.sigma_hat)
