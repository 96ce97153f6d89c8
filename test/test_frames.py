# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Rotations: compared against matrices built independently from elementary rotations."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.core import frames


def _rx(a):
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def _ry(a):
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def _rz(a):
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


ANGLES = [(0.0, 0.0, 0.0), (0.3, -0.2, 1.1), (-1.2, 0.7, -2.9), (0.05, 1.3, 3.0)]


@pytest.mark.parametrize('roll, pitch, yaw', ANGLES)
def test_euler_quaternion_matches_zyx_matrix_and_round_trips(roll, pitch, yaw):
    q = frames.euler_to_quat(roll, pitch, yaw)
    assert_allclose(np.linalg.norm(q), 1.0, atol=1e-15)
    assert_allclose(frames.quat_to_rotation_matrix(q), _rz(yaw) @ _ry(pitch) @ _rx(roll),
                    atol=1e-14)
    assert_allclose(frames.quat_to_euler(q), [roll, pitch, yaw], atol=1e-12)


def test_quaternion_product_composes_rotations():
    a = frames.euler_to_quat(0.1, 0.2, 0.3)
    b = frames.euler_to_quat(-0.5, 0.4, 1.0)
    assert_allclose(frames.quat_to_rotation_matrix(frames.quat_multiply(a, b)),
                    frames.quat_to_rotation_matrix(a) @ frames.quat_to_rotation_matrix(b),
                    atol=1e-14)
    assert_allclose(frames.quat_multiply(a, frames.quat_conjugate(a)), [1, 0, 0, 0], atol=1e-15)


@pytest.mark.parametrize('roll, pitch, yaw', ANGLES[:3])
def test_euler_rates_match_finite_difference_of_rotation(roll, pitch, yaw):
    """Body rates from Euler rates equal the rates of R(t) = R(e + t*de): skew(w) = R^T dR/dt."""
    euler = np.array([roll, pitch, yaw])
    euler_rates = np.array([0.4, -0.3, 0.9])
    h = 1e-6
    r_plus = frames.quat_to_rotation_matrix(frames.euler_to_quat(*(euler + h * euler_rates)))
    r_minus = frames.quat_to_rotation_matrix(frames.euler_to_quat(*(euler - h * euler_rates)))
    rot = frames.quat_to_rotation_matrix(frames.euler_to_quat(*euler))
    skew = rot.T @ (r_plus - r_minus) / (2 * h)
    body_rates_fd = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
    body_rates = frames.body_rates_from_euler_rates(euler, euler_rates)
    assert_allclose(body_rates, body_rates_fd, atol=1e-7)
    assert_allclose(frames.euler_rates_from_body_rates(euler, body_rates), euler_rates, atol=1e-12)


def test_yaw_quaternion_and_wrap():
    assert_allclose(frames.yaw_to_quat(0.7), frames.euler_to_quat(0, 0, 0.7), atol=1e-15)
    assert frames.wrap_angle(math.pi + 0.1) == pytest.approx(-math.pi + 0.1)
    assert frames.wrap_angle(-0.2) == pytest.approx(-0.2)


def test_normalize_refuses_zero_and_nan():
    with pytest.raises(ValueError, match='cannot be normalised'):
        frames.quat_normalize(np.zeros(4))
    with pytest.raises(ValueError, match='cannot be normalised'):
        frames.quat_normalize(np.array([np.nan, 0, 0, 1.0]))


def test_rotations_of_the_odometry_twist_against_the_rotation_matrix():
    from anfitsmc_ros.core.frames import body_to_world, quat_to_rotation_matrix, world_to_body
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        v = rng.normal(size=3) * 10.0
        rotation = quat_to_rotation_matrix(q)
        np.testing.assert_allclose(world_to_body(q, v), rotation.T @ v, rtol=0, atol=1e-13)
        np.testing.assert_allclose(body_to_world(q, v), rotation @ v, rtol=0, atol=1e-13)
        np.testing.assert_allclose(body_to_world(q, world_to_body(q, v)), v, rtol=0, atol=1e-13)
