# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""References: the paper's helix, waypoints, knot interpolation, and scenario specs."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.reference import (Helix, Hover, PiecewiseTrajectory, Waypoints,
                                         make_trajectory, trajectory_knots)
from anfitsmc_ros.core.timebase import ns_to_s
from anfitsmc_ros.core.types import ReferenceSample

PAPER_HELIX = {'type': 'helix', 'radius_m': 3.0, 'angular_rate_radps': 1.0,
               'start_altitude_m': 2.0, 'climb_rate_mps': 0.5, 'yaw_rad': 0.5}


def _vector(sample: ReferenceSample, which: str) -> np.ndarray:
    """Position+yaw, velocity+yaw rate or acceleration+yaw acceleration as one (4,) vector."""
    if which == 'p':
        return np.append(sample.position_m, sample.yaw_rad)
    if which == 'v':
        return np.append(sample.velocity_mps, sample.yaw_rate_radps)
    return np.append(sample.acceleration_mps2, sample.yaw_acceleration_radps2)


def _check_derivatives(trajectory, times, h=1e-5, atol=1e-6):
    for t in times:
        before, mid, after = (trajectory.sample(t - h), trajectory.sample(t),
                              trajectory.sample(t + h))
        assert_allclose((_vector(after, 'p') - _vector(before, 'p')) / (2 * h),
                        _vector(mid, 'v'), atol=atol)
        assert_allclose((_vector(after, 'v') - _vector(before, 'v')) / (2 * h),
                        _vector(mid, 'a'), atol=atol)


def test_paper_helix_values():
    helix = make_trajectory(PAPER_HELIX, 'paper.yaml', duration_s=20.0)
    assert isinstance(helix, Helix) and helix.duration_s == 20.0
    for t in (0.0, 1.3, 7.7, 20.0):
        sample = helix.sample(t)
        assert_allclose(sample.position_m, [3 * math.cos(t), 3 * math.sin(t), 2 + 0.5 * t],
                        atol=1e-15)
        assert sample.yaw_rad == 0.5 and sample.yaw_rate_radps == 0.0


def test_helix_derivatives_match_finite_differences():
    helix = Helix(2.0, 0.7, 1.0, -0.3, 0.2, center_m=(1.0, -1.0), yaw_rate_radps=0.1)
    _check_derivatives(helix, [0.3, 2.0, 11.1])


def test_hover_is_constant():
    hover = make_trajectory({'type': 'hover', 'position_m': [1.0, 2.0, 3.0], 'yaw_rad': 0.4},
                            'h.yaml')
    assert isinstance(hover, Hover)
    sample = hover.sample(12.0)
    assert_allclose(sample.position_m, [1, 2, 3])
    assert_allclose(sample.velocity_mps, 0.0)
    assert sample.yaw_rad == 0.4


def test_waypoints_rest_at_each_point_and_are_smooth_between():
    waypoints = Waypoints([1.0, 3.0, 4.5], [[0, 0, 1], [2, -1, 2], [2, 3, 2]], [0.0, 1.0, -0.5])
    assert waypoints.duration_s == 4.5
    for t, p, yaw in ((1.0, [0, 0, 1], 0.0), (3.0, [2, -1, 2], 1.0), (4.5, [2, 3, 2], -0.5)):
        sample = waypoints.sample(t)
        assert_allclose(sample.position_m, p, atol=1e-12)
        assert_allclose(sample.yaw_rad, yaw, atol=1e-12)
        assert_allclose(_vector(sample, 'v'), 0.0, atol=1e-12)
        assert_allclose(_vector(sample, 'a'), 0.0, atol=1e-12)
    # Held before the first and after the last waypoint.
    assert_allclose(waypoints.sample(0.0).position_m, [0, 0, 1])
    assert_allclose(waypoints.sample(9.0).position_m, [2, 3, 2])
    # Halfway through a minimum-jerk segment: halfway in space, peak speed 15/8 * distance/T.
    half = waypoints.sample(2.0)
    assert_allclose(half.position_m, [1.0, -0.5, 1.5], atol=1e-12)
    assert_allclose(half.velocity_mps, 15 / 8 * np.array([2, -1, 1]) / 2.0, atol=1e-12)
    _check_derivatives(waypoints, [1.4, 2.9, 3.2, 4.0])
    with pytest.raises(ValueError, match='strictly increasing'):
        Waypoints([1.0, 1.0], [[0, 0, 0], [1, 0, 0]], [0, 0])


def test_piecewise_is_exact_at_knots_and_holds_the_last_one():
    helix = make_trajectory(PAPER_HELIX, 'paper.yaml')
    times, samples = trajectory_knots(helix, 1.0, 4_000_000)
    piecewise = PiecewiseTrajectory(times, samples)
    for t, sample in zip(times, samples):
        got = piecewise.sample(t)
        assert np.array_equal(got.position_m, sample.position_m)
        assert np.array_equal(got.velocity_mps, sample.velocity_mps)
        assert np.array_equal(got.acceleration_mps2, sample.acceleration_mps2)
        assert got.yaw_rad == sample.yaw_rad
    assert piecewise.duration_s == 1.0
    after = piecewise.sample(3.0)
    assert_allclose(after.position_m, samples[-1].position_m)
    assert_allclose(after.velocity_mps, 0.0)
    assert_allclose(after.acceleration_mps2, 0.0)
    before = piecewise.sample(-1.0)
    assert_allclose(before.position_m, samples[0].position_m)


def test_piecewise_between_knots_tracks_the_sampled_trajectory():
    helix = make_trajectory(PAPER_HELIX, 'paper.yaml')
    times, samples = trajectory_knots(helix, 2.0, 4_000_000)
    piecewise = PiecewiseTrajectory(times, samples)
    for t in np.linspace(0.001, 1.999, 37):
        a, b = piecewise.sample(float(t)), helix.sample(float(t))
        assert_allclose(a.position_m, b.position_m, atol=1e-12)
        assert_allclose(a.velocity_mps, b.velocity_mps, atol=1e-9)
        assert_allclose(a.acceleration_mps2, b.acceleration_mps2, atol=1e-6)
    _check_derivatives(piecewise, [0.0071, 0.9, 1.5031], h=1e-6, atol=1e-5)


def test_piecewise_reproduces_a_quintic_exactly():
    """Knots from a degree-5 polynomial: the quintic Hermite interpolant is that polynomial."""
    coeffs = [0.3, -1.0, 0.5, 2.0, -0.7, 0.2]
    poly = np.polynomial.Polynomial(coeffs)
    d1, d2 = poly.deriv(1), poly.deriv(2)

    def sample(t):
        value = poly(t)
        return ReferenceSample(np.array([value, -value, 2 * value]),
                               np.array([d1(t), -d1(t), 2 * d1(t)]),
                               np.array([d2(t), -d2(t), 2 * d2(t)]), value, d1(t), d2(t))

    times = [0.0, 0.4, 1.3, 2.0]
    piecewise = PiecewiseTrajectory(times, [sample(t) for t in times])
    for t in (0.1, 0.77, 1.9):
        got = piecewise.sample(t)
        assert_allclose(got.position_m, [poly(t), -poly(t), 2 * poly(t)], atol=1e-12)
        assert_allclose(got.velocity_mps[0], d1(t), atol=1e-11)
        assert_allclose(got.acceleration_mps2[0], d2(t), atol=1e-10)
        assert_allclose([got.yaw_rad, got.yaw_rate_radps, got.yaw_acceleration_radps2],
                        [poly(t), d1(t), d2(t)], atol=1e-10)


def test_piecewise_rejects_bad_knot_times():
    knot = Hover([0.0, 0.0, 1.0]).sample(0.0)
    with pytest.raises(ValueError, match='empty'):
        PiecewiseTrajectory([], [])
    with pytest.raises(ValueError, match=r'strictly increasing.*times_s\[2\]'):
        PiecewiseTrajectory([0.0, 1.0, 1.0], [knot] * 3)
    with pytest.raises(ValueError, match='strictly increasing'):
        PiecewiseTrajectory([0.0, 2.0, 1.0], [knot] * 3)
    with pytest.raises(ValueError, match='2 times but 1 samples'):
        PiecewiseTrajectory([0.0, 1.0], [knot])
    with pytest.raises(ValueError, match='finite'):
        PiecewiseTrajectory([0.0, float('nan')], [knot] * 2)
    single = PiecewiseTrajectory([0.5], [knot])
    assert_allclose(single.sample(7.0).position_m, [0.0, 0.0, 1.0])


def test_knot_times_come_from_integer_nanoseconds():
    times, samples = trajectory_knots(Hover([0, 0, 1]), 0.1, 3_000_000)
    assert len(times) == 34                                # 0, 3, ..., 99 ms
    assert times == [ns_to_s(k * 3_000_000) for k in range(34)]
    times, _ = trajectory_knots(Hover([0, 0, 1]), 20.0, 4_000_000)
    assert len(times) == 5001 and times[-1] == 20.0 and times[1] == 0.004


@pytest.mark.parametrize('spec, key', [
    ({'type': 'spiral'}, 'reference.type'),
    (dict(PAPER_HELIX, radius=3.0), 'reference.radius'),
    ({k: v for k, v in PAPER_HELIX.items() if k != 'climb_rate_mps'}, 'reference.climb_rate_mps'),
    (dict(PAPER_HELIX, radius_m='three'), 'reference.radius_m'),
    ({'type': 'hover', 'position_m': [0, 0]}, 'reference.position_m'),
    ({'type': 'waypoints', 'waypoints': []}, 'reference.waypoints'),
    ({'type': 'waypoints', 'waypoints': [{'time_s': 1.0, 'position_m': [0, 0, 1]},
                                         {'time_s': 1.0, 'position_m': [1, 0, 1]}]},
     'reference.waypoints[1].time_s'),
    ({'type': 'waypoints', 'waypoints': [{'time_s': 1.0, 'pos': [0, 0, 1]}]},
     'reference.waypoints[0].pos'),
])
def test_bad_reference_specs_name_the_key(spec, key):
    with pytest.raises(ConfigError) as err:
        make_trajectory(spec, 'scenario.yaml')
    assert err.value.key == key
    assert 'scenario.yaml' in str(err.value)
