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

from anfitsmc_ros.core.controllers import laws
from anfitsmc_ros.core.controllers.base import ControllerBase


class Pid(ControllerBase):
    """Cascaded PID position loop and PD attitude loop."""

    name = 'pid'
    law_code = laws.PID

    def _configure(self, gains: dict) -> None:
        table = self._axis_gains
        table[:, laws.P_KP] = gains['kp']
        table[:, laws.P_KI] = gains['ki']
        table[:, laws.P_KD] = gains['kd']
