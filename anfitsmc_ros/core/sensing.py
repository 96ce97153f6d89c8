# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Odometry as a flight stack delivers it: delayed, noisy samples of the plant's state.

The batch simulator and the ``plant_sim`` node call the same :class:`OdometryModel` on the same
steps, so a lockstep flight equals the batch one bit for bit; the delay, the noise and the rate:
docs/CORE.md, "Sensing".
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from anfitsmc_ros.core.config import ConfigError, brief, get_number, reject_unknown_keys
from anfitsmc_ros.core.frames import quat_multiply_kernel
from anfitsmc_ros.core.jit import fma, kernel
from anfitsmc_ros.core.timebase import NS_PER_S
from anfitsmc_ros.core.types import STATE_RECORD, VehicleState, fill_record, state_of_record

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


@kernel
def _squared_norm(v: np.ndarray) -> float:
    """``v @ v`` as numpy computes it here: OpenBLAS's ddot, a chain of fused multiply-adds."""
    total = v[0] * v[0]
    for i in range(1, v.shape[0]):
        total = fma(v[i], v[i], total)
    return total


@kernel
def measure_odometry(ring: np.ndarray, count: np.ndarray, sigmas: np.ndarray,
                     truth: np.void, normals: np.ndarray, out: np.void) -> None:
    """Write one odometry sample into ``out`` from this step's true state ``truth``.

    Both are ``types.STATE_RECORD`` records; ``ring`` ``(delay_steps + 1,)`` of them holds the
    last samples and ``count`` (1,) int64 how many were taken (both updated); ``normals``
    (12,) are this sample's standard normals, scaled by ``sigmas`` (12,): position, velocity,
    attitude, body rates. Before ``delay_steps`` samples exist the oldest one is the initial
    state.
    """
    slots = ring.shape[0]
    n = count[0]
    ring[n % slots] = truth
    count[0] = n + 1
    delayed = ring[max(n - (slots - 1), 0) % slots]
    noise = normals * sigmas
    for i in range(3):
        out.position_m[i] = delayed.position_m[i] + noise[i]
        out.velocity_mps[i] = delayed.velocity_mps[i] + noise[3 + i]
        out.body_rates_radps[i] = delayed.body_rates_radps[i] + noise[9 + i]
    # q (x) exp(dtheta / 2): q turned by a small body-frame rotation vector.
    rotation = noise[6:9]
    angle = math.sqrt(_squared_norm(rotation))
    q, turned = delayed.quaternion_wxyz, out.quaternion_wxyz
    if angle == 0.0:
        turned[:] = q
        return
    half = 0.5 * angle
    scale = math.sin(half) / angle
    turned[0], turned[1], turned[2], turned[3] = quat_multiply_kernel(
        q[0], q[1], q[2], q[3],
        math.cos(half), rotation[0] * scale, rotation[1] * scale, rotation[2] * scale)
    norm = math.sqrt(_squared_norm(turned))
    for i in range(4):
        turned[i] = turned[i] / norm


class OdometryData(NamedTuple):
    """An odometry model as a compiled loop reads it (:func:`measure_odometry`'s arrays)."""

    ring: np.ndarray        # (delay_steps + 1,) types.STATE_RECORD: the last true states
    count: np.ndarray       # (1,) int64: samples taken
    sigmas: np.ndarray      # (12,): position, velocity, attitude, body-rate noise
    normals: np.ndarray     # (steps, 12): each step's standard normals, pre-drawn

    @classmethod
    def none(cls) -> OdometryData:
        """Return placeholder arrays for a flight without sensing (the loop never reads them)."""
        return cls(np.zeros(1, STATE_RECORD), np.zeros(1, dtype=np.int64), np.zeros(12),
                   np.zeros((1, 12)))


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
        self._ring = np.zeros(spec.delay_steps + 1, STATE_RECORD)
        self._count = np.zeros(1, dtype=np.int64)
        self._rng = np.random.default_rng(spec.seed)
        self._sigmas = np.array([spec.position_sigma_m] * 3 + [spec.velocity_sigma_mps] * 3
                                + [spec.attitude_sigma_rad] * 3
                                + [spec.body_rates_sigma_radps] * 3)

    def kernel_data(self, steps: int) -> OdometryData:
        """Return the model's arrays for :func:`measure_odometry`, ``steps`` normals drawn.

        ``normals`` ``(steps, 12)`` are the next ``steps`` samples' draws from the model's
        stream (so taken from :meth:`measure`'s): sample ``k`` is
        ``measure_odometry(d.ring, d.count, d.sigmas, truth, d.normals[k], out)``. The ring
        and count are the model's own, shared with :meth:`measure`.

        Raises
        ------
        ValueError
            Without sensing (``spec`` None): the odometry is then the true state itself, with
            no kernel to call.
        """
        if self.spec is None:
            raise ValueError('no sensing: the odometry is the true state (no kernel)')
        return OdometryData(self._ring, self._count, self._sigmas,
                            self._rng.standard_normal((steps, 12)))

    def measure(self, truth: VehicleState) -> VehicleState:
        """Return the odometry sample of this step from the true state of this step."""
        if self.spec is None:
            return truth
        records = np.zeros(2, STATE_RECORD)
        fill_record(records[0], truth)
        measure_odometry(self._ring, self._count, self._sigmas, records[0],
                         self._rng.standard_normal(12), records[1])
        return state_of_record(records[1])
