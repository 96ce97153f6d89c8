# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The small data types every part of the package exchanges.

Conventions (REP-103): world frame ENU, body frame FLU, quaternions ``(w, x, y, z)`` rotating
body vectors into the world (ENU <- FLU), Euler angles ZYX (roll phi, pitch theta, yaw psi).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

#: Axis order of the six sliding-mode channels, used for every per-axis array.
AXES = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
#: Order of the four control inputs: collective thrust U1 (N), torques U2..U4 (N*m, FLU).
INPUTS = ('thrust', 'roll_torque', 'pitch_torque', 'yaw_torque')
#: Saturation flags a controller reports, in this order.
SATURATION_FLAGS = ('thrust', 'tilt', 'roll_torque', 'pitch_torque', 'yaw_torque')


@dataclass
class VehicleState:
    """Measured (or simulated) vehicle state, the input of every controller."""

    position_m: np.ndarray          # (3,) world ENU
    velocity_mps: np.ndarray        # (3,) world ENU
    quaternion_wxyz: np.ndarray     # (4,) ENU <- FLU, unit norm
    body_rates_radps: np.ndarray    # (3,) p, q, r about FLU body axes

    def is_finite(self) -> bool:
        """Tell whether every component is a finite number."""
        return bool(np.all(np.isfinite(np.concatenate(
            (self.position_m, self.velocity_mps, self.quaternion_wxyz, self.body_rates_radps)))))


@dataclass
class ReferenceSample:
    """The reference at one instant: position and yaw with two derivatives each."""

    position_m: np.ndarray          # (3,) world ENU
    velocity_mps: np.ndarray        # (3,)
    acceleration_mps2: np.ndarray   # (3,)
    yaw_rad: float
    yaw_rate_radps: float = 0.0
    yaw_acceleration_radps2: float = 0.0


#: The vehicle state as the compiled kernels read it: one record, the fields of
#: :class:`VehicleState` (world ENU position and velocity, quaternion ENU <- FLU, FLU rates).
STATE_RECORD = np.dtype([('position_m', np.float64, (3,)), ('velocity_mps', np.float64, (3,)),
                         ('quaternion_wxyz', np.float64, (4,)),
                         ('body_rates_radps', np.float64, (3,))])
#: The reference as the compiled kernels read it: the fields of :class:`ReferenceSample`.
REFERENCE_RECORD = np.dtype([
    ('position_m', np.float64, (3,)), ('velocity_mps', np.float64, (3,)),
    ('acceleration_mps2', np.float64, (3,)), ('yaw_rad', np.float64),
    ('yaw_rate_radps', np.float64), ('yaw_acceleration_radps2', np.float64)])


def as_floats(records: np.ndarray) -> np.ndarray:
    """Return an array of STATE_RECORD or REFERENCE_RECORD as floats, one row per record.

    A view (no copy) whose columns are the record's fields in their order: the form bags,
    tables and numpy's maths take.
    """
    return records.view(np.float64).reshape(records.shape + (-1,))


def fill_record(record: np.void, sample: VehicleState | ReferenceSample) -> None:
    """Write ``sample``'s fields into ``record`` (a STATE_RECORD or REFERENCE_RECORD)."""
    for name in record.dtype.names:
        record[name] = getattr(sample, name)


def field_views(records: np.ndarray) -> dict[str, np.ndarray]:
    """Return a float view of each field of ``records[0]``, by name (a scalar field: length 1).

    For a path called once per control period: writing into these views costs what writing
    slices of a float array does, a third of :func:`fill_record` (numpy's scalar path).
    """
    return {name: records[name][0:1].reshape(-1) for name in records.dtype.names}


def state_of_record(record: np.void) -> VehicleState:
    """Return the VehicleState of a STATE_RECORD (copies)."""
    return VehicleState(*(np.array(record[name]) for name in STATE_RECORD.names))


@dataclass
class Command:
    """What a controller asks of the vehicle after one update."""

    thrust_n: float                 # U1, collective thrust along body z (N)
    torque_nm: np.ndarray           # (3,) U2, U3, U4 about FLU body axes (N*m)
    attitude_wxyz: np.ndarray       # (4,) desired attitude ENU <- FLU
    # Controller internals for bags and plots; keys and sizes in core.internals.INTERNALS_LAYOUT.
    internals: dict = field(default_factory=dict)

    def inputs(self) -> np.ndarray:
        """Return the four control inputs ``[U1, U2, U3, U4]`` as one array."""
        return np.array([self.thrust_n, *self.torque_nm], dtype=float)


class Controller(Protocol):
    """The duck-typed controller interface (RotorPy style).

    A controller is built with its own control period ``dt_s``; it integrates its integral and
    adaptive states over that period per ``update`` call, or over the call's ``dt_s`` (the
    time since the last sample) when given.
    """

    name: str
    dt_s: float

    def reset(self) -> None:
        """Return every internal state (integrals, estimates, filters) to its initial value."""

    def update(self, t_s: float, state: VehicleState, reference: ReferenceSample,
               dt_s: float | None = None) -> Command:
        """Compute the command answering ``state`` at ``t_s`` for ``reference``, ``dt_s`` on."""
