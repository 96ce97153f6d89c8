# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Small numerics the simulated autopilots share: low-pass filters and rotation vectors.

The structure and parameters are described in :mod:`anfitsmc_ros.mavlink.sim.control`.
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.frames import (
    quat_to_rotation_matrix,
)


def lowpass_alpha(dt_s: float, cutoff_hz: float) -> float:
    """First-order low-pass weight ``dt / (dt + 1 / (2 pi f))``; 1 (no filter) when off.

    A cutoff of 0, or at or above the Nyquist rate ``1 / (2 dt)``, leaves the signal as it is:
    the loop cannot represent it.
    """
    if cutoff_hz <= 0.0 or cutoff_hz >= 0.5 / dt_s:
        return 1.0
    return dt_s / (dt_s + 1.0 / (2.0 * math.pi * cutoff_hz))


class LowPass2p:
    """Second-order Butterworth low pass (bilinear transform), per element of a vector.

    Parameters
    ----------
    dt_s : float
        Sample period.
    cutoff_hz : float
        Cutoff; 0 or at/above the Nyquist rate: no filtering.
    """

    def __init__(self, dt_s: float, cutoff_hz: float):
        self.cutoff_hz = cutoff_hz
        self.active = 0.0 < cutoff_hz < 0.5 / dt_s
        if self.active:
            omega = math.tan(math.pi * cutoff_hz * dt_s)
            root2 = math.sqrt(2.0)
            norm = 1.0 + root2 * omega + omega * omega
            self.b0 = omega * omega / norm
            self.a1 = 2.0 * (omega * omega - 1.0) / norm
            self.a2 = (1.0 - root2 * omega + omega * omega) / norm
        self.reset(None)

    def reset(self, value) -> None:
        """Start from ``value`` held forever (None: from the first sample)."""
        if value is None or not self.active:
            self._w = None
            return
        # Direct form II state for a constant input: w = x / (1 + a1 + a2).
        w = np.asarray(value, dtype=float) / (1.0 + self.a1 + self.a2)
        self._w = [w, w.copy()]

    def update(self, value) -> np.ndarray:
        """Filter one sample."""
        x = np.asarray(value, dtype=float)
        if not self.active:
            return x
        if self._w is None:
            self.reset(x)
        w1, w2 = self._w
        w0 = x - self.a1 * w1 - self.a2 * w2
        self._w = [w0, w1]
        return self.b0 * (w0 + 2.0 * w1 + w2)


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    return quat_to_rotation_matrix(q) @ np.asarray(v, dtype=float)


def _canonical(q: np.ndarray) -> np.ndarray:
    return -q if q[0] < 0.0 else q


def quat_from_rotation_vector(v: np.ndarray) -> np.ndarray:
    """Return the unit quaternion of a rotation vector (axis times angle, rad)."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate(([math.cos(angle / 2.0)],
                           np.asarray(v, dtype=float) / angle * math.sin(angle / 2.0)))


def rotation_vector(q: np.ndarray) -> np.ndarray:
    """Return the rotation vector of a unit quaternion, its angle wrapped to [-pi, pi]."""
    sin_half = float(np.linalg.norm(q[1:]))
    if sin_half < 1e-12:
        return np.zeros(3)
    angle = math.remainder(2.0 * math.atan2(sin_half, q[0]), 2.0 * math.pi)
    return np.asarray(q[1:]) / sin_half * angle


def quat_of_rotation_matrix(rotation: np.ndarray) -> np.ndarray:
    """Return the unit quaternion (w first, w >= 0) of a rotation matrix.

    Shepperd's choice of the largest of the four squared components keeps the division away
    from zero for every attitude, upside down included.
    """
    r = np.asarray(rotation, dtype=float)
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    squares = (1.0 + trace, 1.0 + 2.0 * r[0, 0] - trace, 1.0 + 2.0 * r[1, 1] - trace,
               1.0 + 2.0 * r[2, 2] - trace)
    largest = int(np.argmax(squares))
    s = 2.0 * math.sqrt(squares[largest])       # 4 times the largest component
    if largest == 0:
        q = (s / 4.0, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
    elif largest == 1:
        q = ((r[2, 1] - r[1, 2]) / s, s / 4.0, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s)
    elif largest == 2:
        q = ((r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, s / 4.0, (r[1, 2] + r[2, 1]) / s)
    else:
        q = ((r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4.0)
    return _canonical(np.array(q))
