# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Flight logs and the per-phase metrics of docs/CONTROL_LAW.md#metrics-and-phases.

A :class:`FlightLog` is the stack of controller-internals rows (``core.internals``), from the
batch simulator or from a bag alike: one code path measures both.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from anfitsmc_ros.core.internals import INTERNALS_LAYOUT, INTERNALS_SIZE, unpack
from anfitsmc_ros.core.jit import kernel
from anfitsmc_ros.core.types import STATE_RECORD, ReferenceSample, VehicleState, fill_record

#: A flight has diverged once the position error exceeds this (m) ...
DIVERGED_POSITION_ERROR_M = 50.0
#: ... or the vehicle tilts beyond this (rad): body z pointing below the horizon.
DIVERGED_TILT_RAD = math.pi / 2
# cos(tilt) below this is beyond DIVERGED_TILT_RAD; the margin keeps exactly 90 deg inside.
_COS_TILT_LIMIT = math.cos(DIVERGED_TILT_RAD) - 1e-12


#: The fault observer's fields and their values in a layout older than them.
_FAULT_DEFAULTS = {'rotor_effectiveness': 1.0, 'fault_decision': 0.0, 'fault_motor': 0.0}


@dataclass
class FlightLog:
    """Per-control-step arrays, one field per entry of ``core.internals.INTERNALS_LAYOUT``.

    ``stamp_s`` is (N,); every other field is (N, size), e.g. ``position_m`` (N, 3).
    """

    stamp_s: np.ndarray
    position_desired_m: np.ndarray
    velocity_desired_mps: np.ndarray
    position_m: np.ndarray
    euler_desired_rad: np.ndarray
    euler_rad: np.ndarray
    virtual_accel_mps2: np.ndarray
    surface: np.ndarray
    k_hat: np.ndarray
    sigma_hat: np.ndarray
    saturated: np.ndarray
    inputs: np.ndarray
    rotor_effectiveness: np.ndarray
    fault_decision: np.ndarray
    fault_motor: np.ndarray

    @classmethod
    def from_internals(cls, stack, labels: list[tuple[str, int]] | None = None) -> 'FlightLog':
        """Build a log from an (N, INTERNALS_SIZE) stack of internals vectors.

        ``labels`` is the layout the vectors were written with (e.g. read from a bag's
        ``layout.dim``); it must contain every field of :data:`INTERNALS_LAYOUT` with its size.
        """
        array = np.asarray(stack, dtype=float)
        if array.size == 0:
            array = np.zeros((0, INTERNALS_SIZE if labels is None
                              else sum(size for _, size in labels)))
        if array.ndim != 2:
            raise ValueError(f'internals stack must be 2-D (N, size), got shape {array.shape}')
        fields = unpack(array, labels)
        values = {}
        for name, size in INTERNALS_LAYOUT:
            if name in _FAULT_DEFAULTS and name not in fields:
                # Written before the fault observer: no rotor was ever found faulty.
                fields[name] = np.full((array.shape[0], size), _FAULT_DEFAULTS[name])
            if name not in fields or fields[name].shape[-1] != size:
                raise ValueError(f'internals stack has no field {name!r} of size {size}')
            values[name] = fields[name][:, 0] if name == 'stamp_s' else fields[name]
        return cls(**values)

    def __len__(self) -> int:
        return int(self.stamp_s.shape[0])

    def position_error_m(self) -> np.ndarray:
        """|p_d - p| per sample (N,)."""
        return np.linalg.norm(self.position_desired_m - self.position_m, axis=1)

    def attitude_error_rad(self) -> np.ndarray:
        """Return the wrapped desired-minus-measured Euler angles (N, 3)."""
        delta = self.euler_desired_rad - self.euler_rad
        return (delta + np.pi) % (2.0 * np.pi) - np.pi

    def control_period_s(self) -> float:
        """Return the median spacing of the samples (0 for fewer than two)."""
        return float(np.median(np.diff(self.stamp_s))) if len(self) >= 2 else 0.0


def compute_metrics(log: FlightLog, phases) -> list[dict]:
    """Compute the metrics of each phase (see the module docstring).

    Parameters
    ----------
    log : FlightLog
    phases : sequence of (start_s, end_s)

    Returns
    -------
    list of dict
        One dict per phase with ``start_s, end_s, samples, rmse_position_m,
        max_position_error_m, rmse_attitude_rad, rmse_yaw_rad, effort, chattering_per_s,
        saturation_share, k_hat_final, sigma_hat_final`` (vectors as lists of floats).
    """
    phases = [(float(a), float(b)) for a, b in phases]
    t = log.stamp_s
    dt_s = log.control_period_s()
    position_error = log.position_error_m()
    attitude_error = log.attitude_error_rad()
    results = []
    for index, (start, end) in enumerate(phases):
        last = index == len(phases) - 1
        mask = (t >= start) & ((t <= end) if last else (t < end))
        n = int(np.count_nonzero(mask))
        row: dict = {'start_s': start, 'end_s': end, 'samples': n}
        if n == 0:
            nan4, nan6 = [math.nan] * 4, [math.nan] * 6
            row.update(rmse_position_m=math.nan, max_position_error_m=math.nan,
                       rmse_attitude_rad=math.nan, rmse_yaw_rad=math.nan, effort=nan4,
                       chattering_per_s=nan4, saturation_share=math.nan, k_hat_final=nan6,
                       sigma_hat_final=nan6)
            results.append(row)
            continue
        e_pos = position_error[mask]
        e_att = attitude_error[mask]
        inputs = log.inputs[mask]
        times = t[mask]
        span_s = float(times[-1] - times[0])
        variation = np.abs(np.diff(inputs, axis=0)).sum(axis=0)
        row.update(
            rmse_position_m=float(np.sqrt(np.mean(e_pos ** 2))),
            max_position_error_m=float(np.max(e_pos)),
            rmse_attitude_rad=float(np.sqrt(np.mean(np.sum(e_att ** 2, axis=1)))),
            rmse_yaw_rad=float(np.sqrt(np.mean(e_att[:, 2] ** 2))),
            effort=(np.abs(inputs).sum(axis=0) * dt_s).tolist(),
            chattering_per_s=((variation / span_s).tolist() if span_s > 0
                              else [math.nan] * 4),
            saturation_share=float(np.mean(np.any(log.saturated[mask] > 0.5, axis=1))),
            k_hat_final=log.k_hat[mask][-1].tolist(),
            sigma_hat_final=log.sigma_hat[mask][-1].tolist(),
        )
        results.append(row)
    return results


def _tilt_exceeded(cos_tilt) -> bool:
    return bool(np.any(np.asarray(cos_tilt) < _COS_TILT_LIMIT))


def is_diverged(log: FlightLog) -> bool:
    """Tell if any sample is non-finite, off by more than 50 m, or tilted beyond 90 degrees."""
    if len(log) == 0:
        return False
    fields = (log.position_m, log.position_desired_m, log.euler_rad, log.inputs)
    if not all(np.all(np.isfinite(f)) for f in fields):
        return True
    if np.any(log.position_error_m() > DIVERGED_POSITION_ERROR_M):
        return True
    roll, pitch = log.euler_rad[:, 0], log.euler_rad[:, 1]
    return _tilt_exceeded(np.cos(roll) * np.cos(pitch))


def state_diverged(state: VehicleState, reference: ReferenceSample) -> bool:
    """Apply the same test to one state: non-finite, > 50 m from the reference, or tilt > 90 deg.

    Total on any input: a huge finite state (1e300 m) is diverged, never an exception; a
    reference with NaN or Inf counts as diverged too.
    """
    record = np.zeros(1, STATE_RECORD)[0]
    fill_record(record, state)
    return bool(state_diverged_kernel(record, np.asarray(reference.position_m, dtype=float)))


@kernel
def state_sum(state: np.void, total: float) -> float:
    """Return ``total`` plus every value of a ``types.STATE_RECORD``, in field order.

    Finite unless a value is NaN or Inf or the sum overflows: the kernels' one-branch test
    that a state is finite.
    """
    for i in range(3):
        total += state.position_m[i]
    for i in range(3):
        total += state.velocity_mps[i]
    for i in range(4):
        total += state.quaternion_wxyz[i]
    for i in range(3):
        total += state.body_rates_radps[i]
    return total


@kernel
def state_diverged_kernel(state: np.void, position_ref_m: np.ndarray) -> bool:
    """:func:`state_diverged` on a ``types.STATE_RECORD`` and the reference position (3,)."""
    rx, ry, rz = position_ref_m[0], position_ref_m[1], position_ref_m[2]
    position, velocity = state.position_m, state.velocity_mps
    quat, rates = state.quaternion_wxyz, state.body_rates_radps
    if not math.isfinite(state_sum(state, rx + ry + rz)):
        # A sum of finite floats is finite unless it overflows: then look one by one.
        for value in (rx, ry, rz, quat[0], quat[1], quat[2], quat[3]):
            if not math.isfinite(value):
                return True
        for i in range(3):
            if not (math.isfinite(position[i]) and math.isfinite(velocity[i])
                    and math.isfinite(rates[i])):
                return True
    dx, dy, dz = rx - position[0], ry - position[1], rz - position[2]
    # One component beyond the limit is enough, and below it the squares cannot overflow.
    limit = DIVERGED_POSITION_ERROR_M
    if not (-limit <= dx <= limit and -limit <= dy <= limit and -limit <= dz <= limit):
        return True
    if math.sqrt(dx * dx + dy * dy + dz * dz) > limit:
        return True
    qx, qy = quat[1], quat[2]
    # World-z component of the body z axis: cos(tilt).
    return 1.0 - 2.0 * (qx * qx + qy * qy) < _COS_TILT_LIMIT


def json_safe(value):
    """Metrics as plain JSON values: numpy to Python, NaN/Inf to ``None`` (JSON has no NaN).

    Every writer of metrics JSON (``sim --json``, fly's ``metrics.json``, the report) uses this,
    so the files have one shape.
    """
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, 'tolist'):            # numpy arrays and scalars
        return json_safe(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def worst_position_error(log: FlightLog, from_s: float = 0.0) -> tuple[float, float]:
    """Find the largest |p_d - p| at or after ``from_s`` and when it was, ``(error_m, t_s)``.

    NaN for both when the log has no sample from ``from_s`` on; a non-finite error counts as
    the worst (a NaN position is never "within" a bound).
    """
    mask = log.stamp_s >= from_s
    if not np.any(mask):
        return math.nan, math.nan
    errors = log.position_error_m()[mask]
    errors = np.where(np.isfinite(errors), errors, np.inf)
    index = int(np.argmax(errors))
    return float(errors[index]), float(log.stamp_s[mask][index])
