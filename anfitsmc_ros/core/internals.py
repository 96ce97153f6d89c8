# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The controller internals vector: one flat float64 array per control step, self-describing.

Published on ``controller/internals`` as std_msgs/Float64MultiArray whose ``layout.dim`` lists
one dimension per field (``label`` = field name, ``size`` = its length), so a bag stays readable
without this package. The same layout feeds the batch simulator's log, so flights through ROS and
without it are measured by one code path (core.metrics).
"""
from __future__ import annotations

from collections import namedtuple
from typing import Sequence

import numpy as np

from anfitsmc_ros.core.types import Command, ReferenceSample

#: (field name, length). Order is the wire order.
INTERNALS_LAYOUT: tuple[tuple[str, int], ...] = (
    ('stamp_s', 1),                  # time of the odometry answered (s)
    ('position_desired_m', 3),       # reference position sampled at stamp_s
    ('velocity_desired_mps', 3),
    ('position_m', 3),               # measured position at stamp_s
    ('euler_desired_rad', 3),        # roll_d, pitch_d (after the command filter), yaw_d
    ('euler_rad', 3),                # measured roll, pitch, yaw
    ('virtual_accel_mps2', 3),       # u_x, u_y, u_z (without gravity)
    ('surface', 6),                  # s_i, axes in types.AXES order (zeros for PID)
    ('k_hat', 6),                    # drag estimates (zeros for non-adaptive laws)
    ('sigma_hat', 6),                # disturbance-bound estimates
    ('saturated', 5),                # 1.0 where saturated, flags in types.SATURATION_FLAGS order
    ('inputs', 4),                   # U1..U4 as commanded (N, N*m)
    ('rotor_effectiveness', 4),      # the fault observer's estimate (1 where none is isolated)
    ('fault_decision', 1),           # 0 nominal, 1 degraded, 2 lost, 3 stuck (core fault.py)
    ('fault_motor', 1),              # the motor decided on, 1..4 (0: none)
)

INTERNALS_SIZE = sum(size for _, size in INTERNALS_LAYOUT)


def field_slices(layout: Sequence[tuple[str, int]]) -> dict[str, slice]:
    """Return where each field of ``layout`` (name, size) sits in its vector."""
    out, offset = {}, 0
    for name, size in layout:
        out[name] = slice(offset, offset + size)
        offset += size
    return out


#: Where each field sits in the vector: the one computation of the layout's offsets.
INTERNALS_SLICES: dict[str, slice] = field_slices(INTERNALS_LAYOUT)
#: The fields' first indices as a named tuple, which compiled code reads as constants
#: (``row[AT.surface + i]``).
InternalsOffsets = namedtuple('InternalsOffsets', [name for name, _ in INTERNALS_LAYOUT])
AT = InternalsOffsets(*(part.start for part in INTERNALS_SLICES.values()))


def pack(stamp_s: float, reference: ReferenceSample, command: Command) -> np.ndarray:
    """Flatten one update into the wire vector; missing internals are zeros."""
    values = dict(command.internals)
    values['stamp_s'] = stamp_s
    values['position_desired_m'] = reference.position_m
    values['velocity_desired_mps'] = reference.velocity_mps
    values['inputs'] = command.inputs()
    out = np.zeros(INTERNALS_SIZE)
    for name, size in INTERNALS_LAYOUT:
        if name in values:
            out[INTERNALS_SLICES[name]] = np.asarray(values[name], dtype=float).reshape(size)
    return out


def unpack(vector: np.ndarray,
           labels: list[tuple[str, int]] | None = None) -> dict[str, np.ndarray]:
    """Split a wire vector (or an (N, size) stack of them) back into named fields."""
    slices = INTERNALS_SLICES if labels is None else field_slices(labels)
    vector = np.asarray(vector, dtype=float)
    size = max((part.stop for part in slices.values()), default=0)
    if vector.shape[-1] != size:
        raise ValueError(f'internals vector has {vector.shape[-1]} values, layout needs {size}')
    return {name: vector[..., part] for name, part in slices.items()}
