# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Geometric tracking on SE(3) (Lee, Leok, McClamroch, CDC 2010; docs/CONTROL_LAW.md#baselines).

Position per axis per unit mass, attitude on SO(3) per body axis, both with ``k_error`` and
``k_rate``; no states, no surface. The equations and what is dropped: docs/CONTROL_LAW.md.
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.controllers.laws import integrate_nothing
from anfitsmc_ros.core.controllers.layout import ControllerMemory
from anfitsmc_ros.core.controllers.registry import Law, register
from anfitsmc_ros.core.controllers.rules import POSITIVE, SearchRange, per_axis
from anfitsmc_ros.core.frames import quat_to_euler_kernel
from anfitsmc_ros.core.jit import kernel

POSITION = (0, 1, 2)


@kernel
def se3_position(gains, states, e: float, de: float, dd_ref: float,
                 rate: float) -> tuple[float, float, float, int]:
    """Return one position axis of F/m - g e3 (m/s^2); no surface."""
    return dd_ref + gains.k_error * e + gains.k_rate * de + gains.drag * rate, 0.0, 0.0, 0


@kernel
def rotation_of_quat(qw: float, qx: float, qy: float, qz: float, rotation: np.ndarray) -> None:
    """Write the body-to-world rotation of the quaternion (normalised) into ``rotation``."""
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    w, x, y, z = qw / norm, qx / norm, qy / norm, qz / norm
    rotation[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    rotation[0, 1] = 2.0 * (x * y - w * z)
    rotation[0, 2] = 2.0 * (x * z + w * y)
    rotation[1, 0] = 2.0 * (x * y + w * z)
    rotation[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    rotation[1, 2] = 2.0 * (y * z - w * x)
    rotation[2, 0] = 2.0 * (x * z - w * y)
    rotation[2, 1] = 2.0 * (y * z + w * x)
    rotation[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@kernel
def desired_rotation(fx: float, fy: float, fz: float, yaw_rad: float,
                     rotation: np.ndarray) -> None:
    """Write R_d = [b1d, b2d, b3d] of the force direction and the heading into ``rotation``."""
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    b3x, b3y, b3z = fx / norm, fy / norm, fz / norm
    c1x, c1y = math.cos(yaw_rad), math.sin(yaw_rad)
    # b3d x b1c, b1c = (c1x, c1y, 0)
    b2x, b2y, b2z = -b3z * c1y, b3z * c1x, b3x * c1y - b3y * c1x
    norm = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
    b2x, b2y, b2z = b2x / norm, b2y / norm, b2z / norm
    # b2d x b3d
    b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
    rotation[0, 0], rotation[1, 0], rotation[2, 0] = b1x, b1y, b1z
    rotation[0, 1], rotation[1, 1], rotation[2, 1] = b2x, b2y, b2z
    rotation[0, 2], rotation[1, 2], rotation[2, 2] = b3x, b3y, b3z


@kernel
def attitude_error(desired: np.ndarray, rotation: np.ndarray) -> tuple[float, float, float]:
    """Return e_R = 1/2 vee(R_d^T R - R^T R_d) (rad; body axes)."""
    # A = R_d^T R; A - A^T is skew, its vee is (A32 - A23, A13 - A31, A21 - A12).
    return (0.5 * (_relative(desired, rotation, 2, 1) - _relative(desired, rotation, 1, 2)),
            0.5 * (_relative(desired, rotation, 0, 2) - _relative(desired, rotation, 2, 0)),
            0.5 * (_relative(desired, rotation, 1, 0) - _relative(desired, rotation, 0, 1)))


@kernel
def _relative(desired: np.ndarray, rotation: np.ndarray, i: int, j: int) -> float:
    """Element (i, j) of R_d^T R."""
    return (desired[0, i] * rotation[0, j] + desired[1, i] * rotation[1, j]
            + desired[2, i] * rotation[2, j])


@kernel
def se3_attitude(memory: ControllerMemory, filter_row: int, filters: np.ndarray,
                 state: np.void, reference: np.void, stage: np.void) -> int:
    """Thrust and torques of the geometric law (``registry.Law.attitude``); no filter."""
    gains, c = memory.gains, memory.constants[0]
    fx, fy, fz = stage.ux, stage.uy, stage.uz + c.gravity_mps2
    thrust_saturated = False
    if fz < c.vertical_floor_mps2:
        fz = c.vertical_floor_mps2
        thrust_saturated = True
    horizontal = math.sqrt(fx * fx + fy * fy)
    horizontal_max = fz * math.tan(c.tilt_max_rad)
    tilt_saturated = horizontal > horizontal_max
    if tilt_saturated:
        # Vertical priority, as the shared allocation: keep the vertical demand, shorten the
        # horizontal one to the tilt limit without turning it.
        fx, fy = fx * horizontal_max / horizontal, fy * horizontal_max / horizontal
    desired = np.empty((3, 3))
    desired_rotation(fx, fy, fz, reference.yaw_rad, desired)
    rotation = np.empty((3, 3))
    q = state.quaternion_wxyz
    rotation_of_quat(q[0], q[1], q[2], q[3], rotation)
    thrust_n = c.mass_kg * (fx * rotation[0, 2] + fy * rotation[1, 2] + fz * rotation[2, 2])
    if thrust_n > c.thrust_max_n:
        thrust_n, thrust_saturated = c.thrust_max_n, True
    elif thrust_n < c.thrust_min_n:
        thrust_n, thrust_saturated = c.thrust_min_n, True
    er0, er1, er2 = attitude_error(desired, rotation)
    # R^T R_d Omega_d = dyaw_ref R^T e3 (the third row of R), likewise its derivative.
    body_rates = state.body_rates_radps
    wx, wy, wz = body_rates[0], body_rates[1], body_rates[2]
    yaw_rate, yaw_accel = reference.yaw_rate_radps, reference.yaw_acceleration_radps2
    dx, dy, dz = yaw_rate * rotation[2, 0], yaw_rate * rotation[2, 1], yaw_rate * rotation[2, 2]
    jx, jy, jz = c.scale_roll, c.scale_pitch, c.scale_yaw
    g3, g4, g5 = gains[3], gains[4], gains[5]
    stage.roll_nm = jx * (-g3.k_error * er0 - g3.k_rate * (wx - dx) - (wy * dz - wz * dy)
                          + yaw_accel * rotation[2, 0] + g3.drag * wx) + (jz - jy) * wy * wz
    stage.pitch_nm = jy * (-g4.k_error * er1 - g4.k_rate * (wy - dy) - (wz * dx - wx * dz)
                           + yaw_accel * rotation[2, 1] + g4.drag * wy) + (jx - jz) * wz * wx
    stage.yaw_nm = jz * (-g5.k_error * er2 - g5.k_rate * (wz - dz) - (wx * dy - wy * dx)
                         + yaw_accel * rotation[2, 2] + g5.drag * wz) + (jy - jx) * wx * wy
    stage.thrust_n = thrust_n
    stage.thrust_saturated, stage.tilt_saturated = thrust_saturated, tilt_saturated
    # The desired attitude as Euler angles (the logs' and the attitude command's form); the
    # tilt part of Omega_d is 0.
    qd = _quat_of_rotation(desired)
    stage.roll_d, stage.pitch_d, stage.yaw_d = quat_to_euler_kernel(qd[0], qd[1], qd[2], qd[3])
    stage.roll_rate_d, stage.pitch_rate_d = 0.0, 0.0
    channels = memory.channels
    for i, error, rate in ((3, er0, wx), (4, er1, wy), (5, er2, wz)):
        channels[i].error, channels[i].rate = error, rate
        channels[i].surface, channels[i].aux = 0.0, 0.0
    return 0


@kernel
def _quat_of_rotation(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """Return the unit quaternion (w, x, y, z) of a rotation matrix (largest-pivot branch)."""
    trace = rotation[0, 0] + rotation[1, 1] + rotation[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        return (0.25 * s, (rotation[2, 1] - rotation[1, 2]) / s,
                (rotation[0, 2] - rotation[2, 0]) / s, (rotation[1, 0] - rotation[0, 1]) / s)
    if rotation[0, 0] > rotation[1, 1] and rotation[0, 0] > rotation[2, 2]:
        s = 2.0 * math.sqrt(1.0 + rotation[0, 0] - rotation[1, 1] - rotation[2, 2])
        return ((rotation[2, 1] - rotation[1, 2]) / s, 0.25 * s,
                (rotation[0, 1] + rotation[1, 0]) / s, (rotation[0, 2] + rotation[2, 0]) / s)
    if rotation[1, 1] > rotation[2, 2]:
        s = 2.0 * math.sqrt(1.0 + rotation[1, 1] - rotation[0, 0] - rotation[2, 2])
        return ((rotation[0, 2] - rotation[2, 0]) / s, (rotation[0, 1] + rotation[1, 0]) / s,
                0.25 * s, (rotation[1, 2] + rotation[2, 1]) / s)
    s = 2.0 * math.sqrt(1.0 + rotation[2, 2] - rotation[0, 0] - rotation[1, 1])
    return ((rotation[1, 0] - rotation[0, 1]) / s, (rotation[0, 2] + rotation[2, 0]) / s,
            (rotation[1, 2] + rotation[2, 1]) / s, 0.25 * s)


LAW = register(Law(
    name='se3',
    title='geometric tracking on SE(3) (Lee, Leok, McClamroch 2010)',
    gains={
        'k_error': per_axis('k_error', 'kx/m on x, y, z; kR/J on the body axes roll, pitch, '
                            'yaw (1/s^2)', **POSITIVE),
        'k_rate': per_axis('k_rate', 'kv/m on x, y, z; kOmega/J on the body axes (1/s)',
                           **POSITIVE),
    },
    record=(('k_error', np.float64), ('k_rate', np.float64)),
    axis=se3_position,
    advance=integrate_nothing,
    attitude=se3_attitude,
    search=(SearchRange('k_error_position', 'k_error', POSITION, 1.0, 200.0),
            SearchRange('k_rate_position', 'k_rate', POSITION, 0.5, 50.0),
            SearchRange('k_error_roll_pitch', 'k_error', (3, 4), 50.0, 20000.0),
            SearchRange('k_rate_roll_pitch', 'k_rate', (3, 4), 1.0, 500.0),
            SearchRange('k_error_yaw', 'k_error', (5,), 10.0, 10000.0),
            SearchRange('k_rate_yaw', 'k_rate', (5,), 0.5, 500.0)),
    rank=4))
