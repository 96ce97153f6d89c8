# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Rotations: quaternions (w, x, y, z), ZYX Euler angles and their rates. No ROS.

The quaternion ``q`` rotates body (FLU) vectors into the world (ENU): ``v_world = R(q) v_body``.
Euler angles are ZYX: ``R = Rz(yaw) Ry(pitch) Rx(roll)``, the convention of the paper's model.
Each conversion ``a_to_b`` takes and returns numpy arrays; ``a_to_b_kernel`` is the compiled
kernel on floats it calls (docs/CORE.md, section 3).
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.jit import fma, kernel


@kernel
def quat_multiply_kernel(aw: float, ax: float, ay: float, az: float, bw: float, bx: float,
                         by: float, bz: float) -> tuple[float, float, float, float]:
    """Hamilton product ``a ⊗ b`` of two (w, x, y, z) quaternions, as floats (compiled kernel)."""
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of two (w, x, y, z) quaternions."""
    return np.array(quat_multiply_kernel(*(float(v) for v in a), *(float(v) for v in b)))


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Return the conjugate (the inverse of a unit quaternion)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """``q`` scaled to unit norm; raises ValueError for a zero or non-finite quaternion."""
    norm = float(np.linalg.norm(q))
    if not math.isfinite(norm) or norm < 1e-12:
        raise ValueError(f'quaternion {q!r} cannot be normalised')
    return np.asarray(q, dtype=float) / norm


def quat_to_rotation_matrix(q: np.ndarray) -> np.ndarray:
    """3x3 rotation matrix of a unit quaternion (body -> world)."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def euler_to_quat(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Quaternion of ZYX Euler angles."""
    return np.array(euler_to_quat_kernel(float(roll_rad), float(pitch_rad), float(yaw_rad)))


@kernel
def euler_to_quat_kernel(roll_rad: float, pitch_rad: float,
                         yaw_rad: float) -> tuple[float, float, float, float]:
    """Quaternion ``(w, x, y, z)`` of ZYX Euler angles, as floats (compiled kernel)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``[roll, pitch, yaw]`` (rad) of a unit quaternion."""
    w, x, y, z = q
    return np.array(quat_to_euler_kernel(float(w), float(x), float(y), float(z)))


@kernel
def quat_to_euler_kernel(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX Euler angles ``(roll, pitch, yaw)`` (rad) of a unit quaternion (compiled kernel)."""
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    # Clamped into [-1, 1], a NaN to 1.0: the comparisons written out fix that order.
    sin_pitch = 2 * (w * y - z * x)
    sin_pitch = sin_pitch if sin_pitch < 1.0 else 1.0
    sin_pitch = sin_pitch if sin_pitch > -1.0 else -1.0
    pitch = math.asin(sin_pitch)
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def yaw_to_quat(yaw_rad: float) -> np.ndarray:
    """Quaternion of a pure rotation about world z."""
    return np.array([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])


def euler_rates_from_body_rates(euler_rad: np.ndarray, body_rates_radps: np.ndarray) -> np.ndarray:
    """ZYX Euler-angle rates from body rates (p, q, r); singular at pitch = ±90°."""
    roll, pitch, _ = euler_rad
    p, q, r = body_rates_radps
    return np.array(euler_rates_from_body_rates_kernel(float(roll), float(pitch), float(p),
                                                       float(q), float(r)))


@kernel
def euler_rates_from_body_rates_kernel(roll_rad: float, pitch_rad: float, p_radps: float,
                                       q_radps: float,
                                       r_radps: float) -> tuple[float, float, float]:
    """ZYX Euler-angle rates from body rates, as floats (compiled kernel)."""
    sr, cr = math.sin(roll_rad), math.cos(roll_rad)
    cp, tp = math.cos(pitch_rad), math.tan(pitch_rad)
    return (p_radps + (q_radps * sr + r_radps * cr) * tp,
            q_radps * cr - r_radps * sr,
            (q_radps * sr + r_radps * cr) / cp)


def body_rates_from_euler_rates(euler_rad: np.ndarray,
                                euler_rates_radps: np.ndarray) -> np.ndarray:
    """Body rates (p, q, r) from ZYX Euler-angle rates."""
    roll, pitch, _ = (float(v) for v in euler_rad)
    droll, dpitch, dyaw = (float(v) for v in euler_rates_radps)
    return np.array(body_rates_from_euler_rates_kernel(roll, pitch, droll, dpitch, dyaw))


@kernel
def body_rates_from_euler_rates_kernel(roll_rad: float, pitch_rad: float, droll_radps: float,
                                       dpitch_radps: float,
                                       dyaw_radps: float) -> tuple[float, float, float]:
    """Body rates (p, q, r) from ZYX Euler-angle rates, as floats (compiled kernel)."""
    sr, cr = math.sin(roll_rad), math.cos(roll_rad)
    sp, cp = math.sin(pitch_rad), math.cos(pitch_rad)
    return (droll_radps - dyaw_radps * sp,
            dpitch_radps * cr + dyaw_radps * cp * sr,
            -dpitch_radps * sr + dyaw_radps * cp * cr)


@kernel
def wrap_angle(angle_rad: float) -> float:
    """Angle wrapped into [-pi, pi)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


@kernel
def world_to_body_kernel(qw: float, qx: float, qy: float, qz: float, vx: float, vy: float,
                         vz: float) -> tuple[float, float, float]:
    """``R(q)^T v`` (compiled kernel): a world vector in the body frame.

    Each component is the fused multiply-add chain numpy's ``R.T @ v`` (OpenBLAS) computes
    (:func:`~anfitsmc_ros.core.jit.fma`).
    """
    r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)
    r10, r11, r12 = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)
    r20, r21, r22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
    return (fma(r20, vz, fma(r10, vy, r00 * vx)),
            fma(r21, vz, fma(r11, vy, r01 * vx)),
            fma(r22, vz, fma(r12, vy, r02 * vx)))


@kernel
def body_to_world_kernel(qw: float, qx: float, qy: float, qz: float, vx: float, vy: float,
                         vz: float) -> tuple[float, float, float]:
    """``R(q) v`` in plain floats (compiled kernel): a body vector in the world frame."""
    return ((1 - 2 * (qy * qy + qz * qz)) * vx + 2 * (qx * qy - qw * qz) * vy
            + 2 * (qx * qz + qw * qy) * vz,
            2 * (qx * qy + qw * qz) * vx + (1 - 2 * (qx * qx + qz * qz)) * vy
            + 2 * (qy * qz - qw * qx) * vz,
            2 * (qx * qz - qw * qy) * vx + 2 * (qy * qz + qw * qx) * vy
            + (1 - 2 * (qx * qx + qy * qy)) * vz)


@kernel
def odometry_velocity_kernel(state: np.void) -> None:
    """Apply :func:`odometry_velocity` in place to a ``types.STATE_RECORD``."""
    q, v = state.quaternion_wxyz, state.velocity_mps
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    bx, by, bz = world_to_body_kernel(qw, qx, qy, qz, v[0], v[1], v[2])
    v[0], v[1], v[2] = body_to_world_kernel(qw, qx, qy, qz, bx, by, bz)


def world_to_body(q: np.ndarray, v_world: np.ndarray) -> np.ndarray:
    """Express a world (ENU) vector in the body frame (FLU): ``R(q)^T v``.

    The body frame is the one odometry's twist is carried in (the kernel
    :func:`world_to_body_kernel`, as the compiled loop computes it).
    """
    w, x, y, z = (float(c) for c in q)
    vx, vy, vz = (float(c) for c in v_world)
    return np.array(world_to_body_kernel(w, x, y, z, vx, vy, vz))


def body_to_world(q, v_body) -> np.ndarray:
    """Express a body (FLU) vector in the world (ENU): ``R(q) v``.

    R is that of :func:`quat_to_rotation_matrix`, written out in plain floats.
    """
    w, x, y, z = (float(c) for c in q)
    vx, vy, vz = (float(c) for c in v_body)
    return np.array(body_to_world_kernel(w, x, y, z, vx, vy, vz))


def odometry_velocity(q: np.ndarray, v_world: np.ndarray) -> np.ndarray:
    """Return the world velocity as a controller fed by nav_msgs/Odometry sees it.

    Odometry carries the twist in the body frame: ``body_to_world(q, world_to_body(q, v))``,
    which differs from ``v`` by round-off only. The batch simulator applies it too, so a flight
    through ROS and one without compute bit for bit the same.
    """
    return body_to_world(q, world_to_body(q, v_world))
