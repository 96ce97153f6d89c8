# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""ENU/FLU (ROS, REP-103) <-> NED/FRD (MAVLink, PX4/ArduPilot) conversions, as MAVROS does them.

Vectors: world ENU -> NED is ``(x, y, z) -> (y, x, -z)``; body FLU -> FRD is
``(x, y, z) -> (x, -y, -z)``. Both maps are their own inverse.

Attitude: ``q_NED<-FRD = NED_ENU_Q* (x) q_ENU<-FLU (x) AIRCRAFT_BASELINK_Q*``, the composition of
the world change of frame on the left and the body change of frame on the right. Both constant
quaternions are 180-degree rotations, so each equals minus its conjugate and the conjugates only
flip the overall sign. The result is returned with ``w >= 0`` (same rotation) so the wire value is
unique. Check: the identity NED attitude (nose north, FRD aligned with NED) is ENU yaw +90 deg.
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.frames import quat_conjugate, quat_multiply, quat_normalize

_H = math.sqrt(0.5)
#: Rotation between the ENU and NED world frames (w, x, y, z): roll 180 deg, yaw 90 deg.
NED_ENU_Q = np.array([0.0, _H, _H, 0.0])
#: Rotation between the FLU (base_link) and FRD (aircraft) body frames: roll 180 deg.
AIRCRAFT_BASELINK_Q = np.array([0.0, 1.0, 0.0, 0.0])


def enu_to_ned(vector: np.ndarray) -> np.ndarray:
    """Map a world vector from ENU to NED (also NED to ENU: the map is an involution)."""
    x, y, z = np.asarray(vector, dtype=float)
    return np.array([y, x, -z])


ned_to_enu = enu_to_ned


def flu_to_frd(vector: np.ndarray) -> np.ndarray:
    """Map a body vector from FLU to FRD (also FRD to FLU)."""
    x, y, z = np.asarray(vector, dtype=float)
    return np.array([x, -y, -z])


frd_to_flu = flu_to_frd


def _positive_w(q: np.ndarray) -> np.ndarray:
    return -q if q[0] < 0.0 else q


def quat_enu_flu_to_ned_frd(q_enu_flu: np.ndarray) -> np.ndarray:
    """Attitude ENU<-FLU (ROS) to NED<-FRD (MAVLink), unit norm, ``w >= 0``."""
    q = quat_normalize(np.asarray(q_enu_flu, dtype=float))
    out = quat_multiply(quat_multiply(quat_conjugate(NED_ENU_Q), q),
                        quat_conjugate(AIRCRAFT_BASELINK_Q))
    return _positive_w(out)


def quat_ned_frd_to_enu_flu(q_ned_frd: np.ndarray) -> np.ndarray:
    """Attitude NED<-FRD (MAVLink) to ENU<-FLU (ROS), unit norm, ``w >= 0``."""
    q = quat_normalize(np.asarray(q_ned_frd, dtype=float))
    out = quat_multiply(quat_multiply(NED_ENU_Q, q), AIRCRAFT_BASELINK_Q)
    return _positive_w(out)
