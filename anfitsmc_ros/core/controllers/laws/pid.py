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

import numpy as np

from anfitsmc_ros.core.controllers.laws import integrate_errors
from anfitsmc_ros.core.controllers.registry import Law, register
from anfitsmc_ros.core.controllers.rules import NON_NEGATIVE, POSITIVE, SearchRange, per_axis
from anfitsmc_ros.core.jit import kernel

POSITION = (0, 1, 2)


@kernel
def pid_axis(gains, states, e: float, de: float, dd_ref: float,
             rate: float) -> tuple[float, float, float, int]:
    """Return the cascaded PID's commanded second derivative on one channel."""
    return (dd_ref + gains.kp * e + gains.ki * states.integral + gains.kd * de
            + gains.drag * rate), 0.0, 0.0, 0


LAW = register(Law(
    name='pid',
    title='cascaded PID (position PID, attitude PD)',
    gains={
        'kp': per_axis('kp', 'proportional gain (1/s^2)', **POSITIVE),
        # The integral was summed for the old ki (with ki = 0 it only grew): ki * integral
        # of a new ki would be a step of arbitrary size, a fresh integral is not.
        'ki': per_axis('ki', 'integral gain (1/s^3; 0 = none, the attitude loop is PD)',
                       restarts=('integral',), **NON_NEGATIVE),
        'kd': per_axis('kd', 'derivative gain (1/s)', **POSITIVE),
    },
    record=(('kp', np.float64), ('ki', np.float64), ('kd', np.float64)),
    axis=pid_axis,
    advance=integrate_errors,
    states=('integral',),
    search=(SearchRange('kp_position', 'kp', POSITION, 1.0, 200.0),
            SearchRange('ki_position', 'ki', POSITION, 0.01, 20.0),
            SearchRange('kd_position', 'kd', POSITION, 0.5, 50.0),
            SearchRange('kp_roll_pitch', 'kp', (3, 4), 50.0, 20000.0),
            SearchRange('kd_roll_pitch', 'kd', (3, 4), 1.0, 500.0),
            SearchRange('kp_yaw', 'kp', (5,), 10.0, 10000.0),
            SearchRange('kd_yaw', 'kd', (5,), 0.5, 500.0)),
    rank=3))
