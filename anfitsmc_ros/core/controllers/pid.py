# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Cascaded PID baseline (docs/CONTROL_LAW.md#baselines), the structure PX4 flies.

Outer loop: position PID with acceleration feed-forward gives the virtual acceleration; the
shared allocation turns it into thrust and desired roll/pitch; inner loop: attitude PD (PID if
``ki`` is set) on the filtered attitude command gives the torque through the shared assembly.

    a = dd_ref + kp e + ki ∫e + kd de + (k_drag/J) rate

The error integrals use the shared anti-windup. There is no sliding surface (reported as 0).
"""
from __future__ import annotations

from anfitsmc_ros.core.controllers.base import ControllerBase


class Pid(ControllerBase):
    """Cascaded PID position loop and PD attitude loop."""

    name = 'pid'

    def _configure(self, gains: dict) -> None:
        self._kp = list(gains['kp'])
        self._ki = list(gains['ki'])
        self._kd = list(gains['kd'])

    def _axis_law(self, i: int, e: float, de: float, dd_ref: float, rate: float
                  ) -> tuple[float, float]:
        a = (dd_ref + self._kp[i] * e + self._ki[i] * self.integral[i] + self._kd[i] * de
             + self._nominal_drag[i] * rate)
        return a, 0.0

    def _advance(self, errors: list, rates: list, surfaces: list, frozen: list) -> None:
        self._integrate_errors(errors, frozen)
