# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Reference trajectories: the paper's helix, hover, smooth waypoints, and knot interpolation.

Every trajectory has ``sample(t_s) -> ReferenceSample`` (position, velocity, acceleration, yaw
and its two derivatives) and ``duration_s``. :class:`PiecewiseTrajectory` is what travels over
ROS: the reference node samples the scenario's trajectory at the control period
(:func:`trajectory_knots`) and sends the knots; the controller node and the batch simulator both
interpolate them with this class, so both see the same values.
"""
from __future__ import annotations

import bisect
import math
from pathlib import Path
from typing import Protocol, Sequence

import numpy as np

from anfitsmc_ros.core.config import ConfigError, brief, get_number, get_vector
from anfitsmc_ros.core.timebase import NS_PER_S, ns_to_s
from anfitsmc_ros.core.types import ReferenceSample


class Trajectory(Protocol):
    """What every reference offers."""

    duration_s: float

    def sample(self, t_s: float) -> ReferenceSample:
        """Return the reference at time ``t_s``."""


def _sample(p, v, a, yaw, yaw_rate, yaw_acc) -> ReferenceSample:
    return ReferenceSample(np.array(p, dtype=float), np.array(v, dtype=float),
                           np.array(a, dtype=float), float(yaw), float(yaw_rate), float(yaw_acc))


def _at_rest(p, yaw) -> ReferenceSample:
    """Build a held setpoint: position and yaw with every derivative zero."""
    return _sample(p, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), yaw, 0.0, 0.0)


class Helix:
    """A helix: ``x = cx + r cos(w t)``, ``y = cy + r sin(w t)``, ``z = z0 + vz t``.

    Yaw is ``yaw0 + yaw_rate t``.
    The paper's reference (docs/CONTROL_LAW.md#paper-scenario) is r = 3 m, w = 1 rad/s, z0 = 2 m,
    vz = 0.5 m/s, yaw 0.5 rad.
    """

    def __init__(self, radius_m: float, angular_rate_radps: float, start_altitude_m: float,
                 climb_rate_mps: float, yaw_rad: float, center_m: Sequence[float] = (0.0, 0.0),
                 yaw_rate_radps: float = 0.0, duration_s: float = math.inf):
        self.radius_m = float(radius_m)
        self.angular_rate_radps = float(angular_rate_radps)
        self.start_altitude_m = float(start_altitude_m)
        self.climb_rate_mps = float(climb_rate_mps)
        self.yaw_rad = float(yaw_rad)
        self.yaw_rate_radps = float(yaw_rate_radps)
        self.center_m = (float(center_m[0]), float(center_m[1]))
        self.duration_s = float(duration_s)

    def sample(self, t_s: float) -> ReferenceSample:
        """Return the point of the helix at ``t_s`` with its derivatives."""
        r, w = self.radius_m, self.angular_rate_radps
        c, s = math.cos(w * t_s), math.sin(w * t_s)
        return _sample(
            (self.center_m[0] + r * c, self.center_m[1] + r * s,
             self.start_altitude_m + self.climb_rate_mps * t_s),
            (-r * w * s, r * w * c, self.climb_rate_mps),
            (-r * w * w * c, -r * w * w * s, 0.0),
            self.yaw_rad + self.yaw_rate_radps * t_s, self.yaw_rate_radps, 0.0)


class Hover:
    """A fixed position and yaw."""

    def __init__(self, position_m: Sequence[float], yaw_rad: float = 0.0,
                 duration_s: float = math.inf):
        self.position_m = np.array(position_m, dtype=float)
        self.yaw_rad = float(yaw_rad)
        self.duration_s = float(duration_s)

    def sample(self, t_s: float) -> ReferenceSample:
        """Return the held setpoint (the same at every ``t_s``)."""
        return _at_rest(self.position_m, self.yaw_rad)


def _minimum_jerk(tau: float) -> tuple[float, float, float]:
    """``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` and its first two derivatives in tau."""
    t2 = tau * tau
    return (t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau)),
            30.0 * t2 * (1.0 - tau) ** 2,
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau))


class Waypoints:
    """Rest-to-rest minimum-jerk (quintic) segments between waypoints reached at given times.

    Velocity and acceleration are zero at every waypoint; yaw is interpolated the same way
    (the yaw values are used as given, so a turn through +-pi is written unwrapped). Before the
    first time the first waypoint is held, after the last one the last.
    """

    def __init__(self, times_s: Sequence[float], positions_m: Sequence[Sequence[float]],
                 yaws_rad: Sequence[float]):
        self.times_s = [float(t) for t in times_s]
        if not self.times_s:
            raise ValueError('waypoints: at least one waypoint is needed')
        if any(b <= a for a, b in zip(self.times_s, self.times_s[1:])):
            raise ValueError(f'waypoints: times must be strictly increasing, got {self.times_s}')
        self.positions_m = [np.array(p, dtype=float) for p in positions_m]
        self.yaws_rad = [float(y) for y in yaws_rad]
        self.duration_s = self.times_s[-1]

    def sample(self, t_s: float) -> ReferenceSample:
        """Return the reference at ``t_s``: on a minimum-jerk segment, or an end waypoint held."""
        times = self.times_s
        if t_s <= times[0] or len(times) == 1:
            return _at_rest(self.positions_m[0], self.yaws_rad[0])
        if t_s >= times[-1]:
            return _at_rest(self.positions_m[-1], self.yaws_rad[-1])
        i = bisect.bisect_right(times, t_s) - 1
        span = times[i + 1] - times[i]
        s, ds, dds = _minimum_jerk((t_s - times[i]) / span)
        dp = self.positions_m[i + 1] - self.positions_m[i]
        dyaw = self.yaws_rad[i + 1] - self.yaws_rad[i]
        return _sample(self.positions_m[i] + s * dp, ds / span * dp, dds / span ** 2 * dp,
                       self.yaws_rad[i] + s * dyaw, ds / span * dyaw, dds / span ** 2 * dyaw)


def _quintic_hermite(y0, v0, a0, y1, v1, a1, T, tau):
    """Value, first and second derivative (in time) of the quintic matching both ends."""
    # Coefficients of y(s) = sum c_k s^k, s = t - t0, for s in [0, T].
    c3 = (20 * (y1 - y0) - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T * T) / (2 * T ** 3)
    c4 = (30 * (y0 - y1) + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T * T) / (2 * T ** 4)
    c5 = (12 * (y1 - y0) - 6 * (v1 + v0) * T - (a0 - a1) * T * T) / (2 * T ** 5)
    s = tau
    value = y0 + s * (v0 + s * (0.5 * a0 + s * (c3 + s * (c4 + s * c5))))
    rate = v0 + s * (a0 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))
    accel = a0 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))
    return value, rate, accel


class PiecewiseTrajectory:
    """Quintic Hermite interpolation of knots (time, position, velocity, acceleration, yaw...).

    Exactly the knot's values at a knot time (returned as stored, not recomputed). Between
    knots each position axis and yaw follow the quintic that matches value, first and second
    derivative at both ends. Before the first knot its position and yaw are held, after the last
    knot the last (velocities and accelerations zero: a held setpoint). One knot is a hover.

    Raises
    ------
    ValueError
        For no knots, a times/samples length mismatch, or times not strictly increasing.
    """

    def __init__(self, times_s: Sequence[float], samples: Sequence[ReferenceSample]):
        self.times_s = [float(t) for t in times_s]
        self.samples = list(samples)
        if not self.times_s:
            raise ValueError('PiecewiseTrajectory: no knots (times_s is empty)')
        if len(self.times_s) != len(self.samples):
            raise ValueError(f'PiecewiseTrajectory: {len(self.times_s)} times but '
                             f'{len(self.samples)} samples')
        if not all(math.isfinite(t) for t in self.times_s):
            raise ValueError('PiecewiseTrajectory: knot times must be finite')
        for i, (a, b) in enumerate(zip(self.times_s, self.times_s[1:])):
            if not b > a:
                raise ValueError(f'PiecewiseTrajectory: knot times must be strictly increasing; '
                                 f'times_s[{i + 1}] = {b} follows times_s[{i}] = {a}')
        self.duration_s = self.times_s[-1]
        first, last = self.samples[0], self.samples[-1]
        self._before = _at_rest(first.position_m, first.yaw_rad)
        self._after = _at_rest(last.position_m, last.yaw_rad)

    def sample(self, t_s: float) -> ReferenceSample:
        """Return the reference at ``t_s``: a knot, the quintic between two, or an end held."""
        times = self.times_s
        i = bisect.bisect_right(times, t_s) - 1
        if i < 0:
            return self._before
        if times[i] == t_s:
            return self.samples[i]
        if i == len(times) - 1:
            return self._after
        k0, k1 = self.samples[i], self.samples[i + 1]
        span = times[i + 1] - times[i]
        tau = t_s - times[i]
        pos, vel, acc = [], [], []
        for j in range(3):
            y, v, a = _quintic_hermite(k0.position_m[j], k0.velocity_mps[j],
                                       k0.acceleration_mps2[j], k1.position_m[j],
                                       k1.velocity_mps[j], k1.acceleration_mps2[j], span, tau)
            pos.append(y)
            vel.append(v)
            acc.append(a)
        yaw, yaw_rate, yaw_acc = _quintic_hermite(
            k0.yaw_rad, k0.yaw_rate_radps, k0.yaw_acceleration_radps2, k1.yaw_rad,
            k1.yaw_rate_radps, k1.yaw_acceleration_radps2, span, tau)
        return _sample(pos, vel, acc, yaw, yaw_rate, yaw_acc)


def trajectory_knots(trajectory: Trajectory, duration_s: float,
                     period_ns: int) -> tuple[list[float], list[ReferenceSample]]:
    """Sample ``trajectory`` at ``k * period_ns`` for every k with ``k * period_ns <= duration``.

    Times are computed from integer nanoseconds (:func:`timebase.ns_to_s`), the same way the
    control loop computes its step times, so a controller fed these knots meets them exactly.
    """
    if period_ns <= 0:
        raise ValueError(f'trajectory_knots: period_ns must be > 0, got {period_ns}')
    duration_ns = int(round(duration_s * NS_PER_S))
    count = duration_ns // period_ns + 1
    times = [ns_to_s(k * period_ns) for k in range(count)]
    return times, [trajectory.sample(t) for t in times]


_REFERENCE_KEYS = {
    'helix': {'type', 'radius_m', 'angular_rate_radps', 'start_altitude_m', 'climb_rate_mps',
              'yaw_rad', 'center_m', 'yaw_rate_radps'},
    'hover': {'type', 'position_m', 'yaw_rad'},
    'waypoints': {'type', 'waypoints'},
}
_WAYPOINT_KEYS = {'time_s', 'position_m', 'yaw_rad'}
#: Most waypoints a reference may list (a file is a few kB; this bounds a hostile one).
MAX_WAYPOINTS = 1000


def make_trajectory(spec: dict, source: str | Path = '<reference>',
                    duration_s: float = math.inf) -> Trajectory:
    """Build a trajectory from a scenario's ``reference:`` mapping.

    ``type: helix`` needs ``radius_m, angular_rate_radps, start_altitude_m, climb_rate_mps,
    yaw_rad`` (optional ``center_m: [x, y]``, ``yaw_rate_radps``); ``type: hover`` needs
    ``position_m`` (optional ``yaw_rad``); ``type: waypoints`` needs ``waypoints: [{time_s,
    position_m, yaw_rad}, ...]`` with strictly increasing times. ``duration_s`` is what
    unbounded references report as their duration. Errors are ConfigError naming
    ``source`` and the key (``reference.radius_m``).
    """
    if not isinstance(spec, dict):
        raise ConfigError(source, 'reference', 'must be a mapping with a type')
    kind = spec.get('type')
    if not isinstance(kind, str) or kind not in _REFERENCE_KEYS:
        raise ConfigError(source, 'reference.type',
                          f'must be one of {", ".join(_REFERENCE_KEYS)}, got {brief(kind)}')
    # Keys as text: YAML keys may be numbers or null, which do not sort with strings.
    unknown = sorted(str(k) for k in set(spec) - _REFERENCE_KEYS[kind])
    if unknown:
        raise ConfigError(source, f'reference.{unknown[0]}',
                          f'unknown key for a {kind} reference (expected '
                          f'{", ".join(sorted(_REFERENCE_KEYS[kind]))})')
    keyed = {f'reference.{k}': v for k, v in spec.items()}
    if kind == 'helix':
        center = (get_vector(keyed, 'reference.center_m', source, 2)
                  if 'center_m' in spec else (0.0, 0.0))
        yaw_rate = (get_number(keyed, 'reference.yaw_rate_radps', source)
                    if 'yaw_rate_radps' in spec else 0.0)
        return Helix(get_number(keyed, 'reference.radius_m', source, minimum=0.0),
                     get_number(keyed, 'reference.angular_rate_radps', source),
                     get_number(keyed, 'reference.start_altitude_m', source),
                     get_number(keyed, 'reference.climb_rate_mps', source),
                     get_number(keyed, 'reference.yaw_rad', source),
                     center_m=center, yaw_rate_radps=yaw_rate, duration_s=duration_s)
    if kind == 'hover':
        yaw = get_number(keyed, 'reference.yaw_rad', source) if 'yaw_rad' in spec else 0.0
        return Hover(get_vector(keyed, 'reference.position_m', source, 3), yaw,
                     duration_s=duration_s)
    points = spec.get('waypoints')
    if not isinstance(points, list) or not points:
        raise ConfigError(source, 'reference.waypoints',
                          'must be a non-empty list of {time_s, position_m, yaw_rad}')
    if len(points) > MAX_WAYPOINTS:
        raise ConfigError(source, 'reference.waypoints',
                          f'has {len(points)} points, more than the limit {MAX_WAYPOINTS}')
    times, positions, yaws = [], [], []
    for i, point in enumerate(points):
        key = f'reference.waypoints[{i}]'
        if not isinstance(point, dict):
            raise ConfigError(source, key, 'must be a mapping {time_s, position_m, yaw_rad}')
        unknown = sorted(str(k) for k in set(point) - _WAYPOINT_KEYS)
        if unknown:
            raise ConfigError(source, f'{key}.{unknown[0]}',
                              'unknown key (expected time_s, position_m, yaw_rad)')
        keyed_point = {f'{key}.{k}': v for k, v in point.items()}
        times.append(get_number(keyed_point, f'{key}.time_s', source, minimum=0.0))
        positions.append(get_vector(keyed_point, f'{key}.position_m', source, 3))
        yaws.append(get_number(keyed_point, f'{key}.yaw_rad', source)
                    if 'yaw_rad' in point else 0.0)
        if i > 0 and times[i] <= times[i - 1]:
            raise ConfigError(source, f'{key}.time_s',
                              f'times must be strictly increasing ({times[i]} after '
                              f'{times[i - 1]})')
    return Waypoints(times, positions, yaws)
