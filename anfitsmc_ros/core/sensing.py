# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Odometry as a flight stack delivers it: delayed, noisy samples of the plant's state.

One implementation for both loops: the batch simulator (``core.batch``) and the ``plant_sim``
node each build an :class:`OdometryModel` from the scenario's ``sensing:`` section and call
:meth:`OdometryModel.measure` once per control step, on the same steps and in the same order, so
a lockstep flight through ROS still equals the batch simulator bit for bit.

The scenario section (every key optional; ``sensing: {}`` is the defaults)::

    sensing:
      delay_s: 0.01           # whole control periods, 0 .. MAX_DELAY_S
      seed: 7                 # of the noise; the same seed, the same flight
      noise:                  # white Gaussian sigmas, an EKF's size by default (DEFAULT_NOISE)
        {position_m: 0.02, velocity_mps: 0.03, attitude_rad: 0.005, body_rates_radps: 0.01}

**Rate.** The odometry comes once per control period: in lockstep the controller answers
each odometry message and the plant waits for that answer, so the odometry rate *is* the
control rate (``control_rate_hz``, e.g. 100 Hz for a flight stack's 100 Hz odometry); a
slower odometry means a slower control loop, the command held for a whole odometry period.

**Delay.** The sample of ``t_k`` is the true state of ``t_k - delay_s`` (the initial state
until then), an exact shift by ``delay_s / period`` samples; ``delay_s`` must therefore be a
whole number of control periods.

**Noise.** Independent white Gaussian noise, per sample, on position (m) and world velocity
(m/s) per axis, on the attitude as a small body-frame rotation ``q (x) exp(dtheta / 2)``
(rad per axis) and on the body rates (rad/s per axis), drawn from numpy's PCG64 seeded with
``seed``: 12 normals per sample, in that order.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from anfitsmc_ros.core.config import ConfigError, brief, get_number, reject_unknown_keys
from anfitsmc_ros.core.frames import quat_multiply
from anfitsmc_ros.core.timebase import NS_PER_S
from anfitsmc_ros.core.types import VehicleState

#: Longest odometry delay (s).
MAX_DELAY_S = 0.1
#: Default sigmas: what an EKF (PX4 EKF2 with GNSS or motion capture) reports for a small
#: multirotor in calm flight: 2 cm, 3 cm/s, 0.3 degree, 0.6 degree/s.
DEFAULT_NOISE = {'position_m': 0.02, 'velocity_mps': 0.03, 'attitude_rad': 0.005,
                 'body_rates_radps': 0.01}
_KEYS = ('delay_s', 'seed', 'noise')


@dataclass(frozen=True)
class SensingSpec:
    """A validated ``sensing:`` section: the delay in control periods, sigmas and seed."""

    delay_s: float
    delay_steps: int
    position_sigma_m: float
    velocity_sigma_mps: float
    attitude_sigma_rad: float
    body_rates_sigma_radps: float
    seed: int


def sensing_from_dict(spec, period_ns: int, source: str) -> SensingSpec:
    """Validate a scenario's ``sensing:`` mapping for the control period ``period_ns``.

    Raises
    ------
    ConfigError
        Naming ``sensing.<key>`` of an unknown key, a bad value or a delay that is not a
        whole number of control periods.
    """
    if not isinstance(spec, dict):
        raise ConfigError(source, 'sensing', 'must be a mapping')
    reject_unknown_keys(spec, 'sensing', _KEYS, source)
    keyed = {f'sensing.{k}': v for k, v in spec.items()}
    delay_s = (get_number(keyed, 'sensing.delay_s', source, minimum=0.0, maximum=MAX_DELAY_S)
               if 'delay_s' in spec else 0.0)
    delay_ns = delay_s * NS_PER_S
    steps = int(round(delay_ns / period_ns))
    if abs(delay_ns - steps * period_ns) > 1e-3:
        raise ConfigError(source, 'sensing.delay_s',
                          f'must be a whole number of control periods ({period_ns} ns), '
                          f'got {delay_s}')
    seed = spec.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(source, 'sensing.seed',
                          f'must be an integer >= 0, got {brief(seed)}')
    noise = spec.get('noise', {})
    if not isinstance(noise, dict):
        raise ConfigError(source, 'sensing.noise', 'must be a mapping of sigmas')
    reject_unknown_keys(noise, 'sensing.noise', tuple(DEFAULT_NOISE), source)
    keyed = {f'sensing.noise.{k}': v for k, v in noise.items()}
    sigmas = {name: (get_number(keyed, f'sensing.noise.{name}', source, minimum=0.0,
                                maximum=10.0) if name in noise else default)
              for name, default in DEFAULT_NOISE.items()}
    return SensingSpec(delay_s, steps, sigmas['position_m'], sigmas['velocity_mps'],
                       sigmas['attitude_rad'], sigmas['body_rates_radps'], seed)


class OdometryModel:
    """The odometry of one flight: call :meth:`measure` once per control step, in order.

    Parameters
    ----------
    spec : SensingSpec or None
        The scenario's sensing; None gives the true state unchanged (the nominal path).
    """

    def __init__(self, spec: SensingSpec | None):
        self.spec = spec
        if spec is None:
            return
        self._history: deque[VehicleState] = deque(maxlen=spec.delay_steps + 1)
        self._rng = np.random.default_rng(spec.seed)
        self._sigmas = np.array([spec.position_sigma_m] * 3 + [spec.velocity_sigma_mps] * 3
                                + [spec.attitude_sigma_rad] * 3
                                + [spec.body_rates_sigma_radps] * 3)

    def measure(self, truth: VehicleState) -> VehicleState:
        """Return the odometry sample of this step from the true state of this step."""
        spec = self.spec
        if spec is None:
            return truth
        history = self._history
        history.append(truth)
        # Before delay_steps samples exist the oldest one is the initial state.
        delayed = history[0]
        noise = self._rng.standard_normal(12) * self._sigmas
        return VehicleState(delayed.position_m + noise[0:3], delayed.velocity_mps + noise[3:6],
                            _rotated(delayed.quaternion_wxyz, noise[6:9]),
                            delayed.body_rates_radps + noise[9:12])


def _rotated(q: np.ndarray, rotation_rad: np.ndarray) -> np.ndarray:
    """``q (x) exp(rotation / 2)``: ``q`` turned by a small body-frame rotation vector."""
    angle = math.sqrt(float(rotation_rad @ rotation_rad))
    if angle == 0.0:
        return np.array(q, dtype=float)
    half = 0.5 * angle
    dq = np.concatenate(([math.cos(half)], rotation_rad * (math.sin(half) / angle)))
    out = quat_multiply(q, dq)
    return out / math.sqrt(float(out @ out))
