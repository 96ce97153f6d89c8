# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The physical envelope: how large a value entering the package may be, and why.

One bound per quantity, checked where the input enters (odometry and reference messages, the
vehicle and gains files). A value outside is refused with one line naming the field, the value
and the bound. The table with the reasons is docs/SYSTEM_RULES.md, "The physical envelope".
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from anfitsmc_ros.core.types import VehicleState

#: |x|, |y|, |z| in the world frame (m): a local ENU frame 10 km across is beyond any flight of
#: a small multirotor from its origin; the law's errors stay far from overflow.
POSITION_MAX_M = 1.0e4
#: Speed, the norm of the velocity (m/s): twice the fastest racing multirotors.
SPEED_MAX_MPS = 100.0
#: |p|, |q|, |r| and the reference's |yaw rate| (rad/s): above the widest gyro range of
#: flight-controller IMUs (4000 deg/s = 70 rad/s); nothing faster can have been measured.
BODY_RATE_MAX_RADPS = 100.0
#: Norm of the reference acceleration (m/s^2): about 10 g, twice what a multirotor can pull.
ACCELERATION_MAX_MPS2 = 100.0
#: |yaw acceleration| of the reference (rad/s^2): the largest yaw rate within 10 ms.
YAW_ACCELERATION_MAX_RADPS2 = 1.0e4
#: A reference attitude's quaternion: |norm - 1| and |x|, |y| (roll and pitch: the reference
#: carries yaw only) at most this.
REFERENCE_QUATERNION_TOLERANCE = 1.0e-3
#: Points of one reference message: 200 s of knots at 250 Hz. Decoding and checking one costs
#: about a microsecond per point (docs/NODES.md); a longer trajectory is sent at a lower
#: ``knot_rate_hz``.
REFERENCE_MAX_POINTS = 50_000
#: Control (and odometry) rate (Hz): the node parameter's range and a gains file's.
CONTROL_RATE_MIN_HZ = 1.0
CONTROL_RATE_MAX_HZ = 10_000.0
#: Angles written in a file (rad): initial roll and yaw, a reference's yaw (unwrapped, so a
#: waypoint list may turn several times), a schedule term's phase: 100 turns either way.
ANGLE_MAX_RAD = 200.0 * math.pi
#: Times written in a scenario (s): its duration, schedule starts and ends, waypoint times.
#: An hour is longer than any battery of a small multirotor.
SCENARIO_TIME_MAX_S = 3600.0
#: A disturbance's amplitude, a lumped acceleration: on x, y, z the reference's bound
#: (ACCELERATION_MAX_MPS2, m/s^2); on roll, pitch, yaw the yaw acceleration's (rad/s^2).
#: An actuator fault's amplitude: thrust (N) up to the heaviest vehicle of the envelope
#: (1000 kg) pulling 10 g; torques (N*m) that thrust on the longest arm (10 m).
FORCE_MAX_N = 1.0e5
TORQUE_MAX_NM = 1.0e6
#: Drag coefficients of a scenario's plant (rotor drag N*s/m, quadratic body drag N*s^2/m^2):
#: the vehicle file's drag bound.
PLANT_DRAG_MAX = 1.0e4
#: The frames every odometry and reference message is in (REP-105, docs/SYSTEM_RULES.md).
WORLD_FRAME = 'odom'
BODY_FRAME = 'base_link'

#: Vehicle file fields (the upper bound; each is also > 0 or >= 0, see core.vehicle).
#: A multirotor heavier than a ton, a rotor of 1 N at 1 rad/s, an arm of 10 m or a motor above
#: 10 000 rad/s (95 000 rpm) is a typo, and the products of these (4 c w^2, the torque limits)
#: must stay finite.
VEHICLE_MAXIMA = {
    'mass_kg': 1000.0,
    'gravity_mps2': 30.0,               # Jupiter's is 24.8
    'thrust_coeff_n_s2': 1.0,
    'arm_length_m': 10.0,
    'torque_coeff_nm_s2': 1.0,
    'motor_speed_min_radps': 1.0e4,
    'motor_speed_max_radps': 1.0e4,
    'inertia_kgm2': 1.0e4,
    'drag_linear_n_s_per_m': 1.0e4,
    'drag_angular_nm_s_per_rad': 1.0e4,
}

_AXES = ('x', 'y', 'z')


def _outside(field: str, value: float, limit: float, unit: str) -> str:
    if not math.isfinite(value):
        return f'{field} = {value} is not finite'
    return f'{field} = {value:.6g} {unit} is outside the envelope (|{field}| <= {limit:g} {unit})'


def magnitude_problem(value: float, limit: float, unit: str, name: str) -> str:
    """Why ``|value| <= limit`` fails ('' when it holds): the value, ``|name| <= limit unit``.

    For a file's number; the caller names the file and the key.
    """
    value = float(value)
    if abs(value) <= limit:
        return ''
    if not math.isfinite(value):
        return f'{value} is not finite'
    return f'{value:.6g} {unit} is outside the envelope (|{name}| <= {limit:g} {unit})'


def _each(field: str, values: Sequence[float], limit: float, unit: str) -> str:
    for axis, value in zip(_AXES, values):
        value = float(value)
        if not abs(value) <= limit:
            return _outside(f'{field}.{axis}', value, limit, unit)
    return ''


def _norm(field: str, values: Sequence[float], limit: float, unit: str) -> str:
    values = [float(v) for v in values]
    if not all(math.isfinite(v) for v in values):
        return f'{field} = {values} is not finite'
    norm = math.sqrt(sum(v * v for v in values))
    if norm > limit:
        return (f'{field}: norm {norm:.6g} {unit} is outside the envelope '
                f'(<= {limit:g} {unit})')
    return ''


def odometry_problem(state: VehicleState, frame_id: str, child_frame_id: str,
                     norm_tolerance: float) -> str:
    """Why this odometry is outside the envelope ('' when it is inside).

    ``state`` as decoded (world velocity); ``norm_tolerance`` the node's
    ``quaternion_norm_tolerance``. Field names are the nav_msgs/Odometry ones.
    """
    if frame_id != WORLD_FRAME:
        return f'header.frame_id = {frame_id!r} is not {WORLD_FRAME!r}'
    if child_frame_id != BODY_FRAME:
        return f'child_frame_id = {child_frame_id!r} is not {BODY_FRAME!r}'
    q = [float(v) for v in state.quaternion_wxyz]
    if not all(math.isfinite(v) for v in q):
        return f'pose.pose.orientation (w, x, y, z) = {q} is not finite'
    norm = math.sqrt(sum(v * v for v in q))
    if not abs(norm - 1.0) <= norm_tolerance:
        return (f'pose.pose.orientation: norm {norm:.6g} differs from 1 by more than '
                f'{norm_tolerance:g} (quaternion_norm_tolerance)')
    return (_each('pose.pose.position', state.position_m, POSITION_MAX_M, 'm')
            or _norm('twist.twist.linear', state.velocity_mps, SPEED_MAX_MPS, 'm/s')
            or _each('twist.twist.angular', state.body_rates_radps, BODY_RATE_MAX_RADPS,
                     'rad/s'))


def reference_problem(frame_id: str, joint_names: Sequence[str], points: int) -> str:
    """Why a reference's frame, joint or length is outside the envelope ('' if inside)."""
    if frame_id != WORLD_FRAME:
        return f'header.frame_id = {frame_id!r} is not {WORLD_FRAME!r}'
    if list(joint_names) != [BODY_FRAME]:
        return f'joint_names = {list(joint_names)!r} is not [{BODY_FRAME!r}]'
    if points > REFERENCE_MAX_POINTS:
        return (f"{points} points is more than the envelope's {REFERENCE_MAX_POINTS} "
                '(send the knots at a lower rate: reference knot_rate_hz)')
    return ''


def reference_rows_problem(positions_m: np.ndarray, velocities_mps: np.ndarray,
                           accelerations_mps2: np.ndarray, quaternions_wxyz: np.ndarray,
                           yaw_rates_radps: np.ndarray,
                           yaw_accelerations_radps2: np.ndarray) -> str:
    """Why a reference's points are outside the envelope ('' if inside): arrays, one row each.

    Vectorised, so that a long reference is checked in a few milliseconds.
    """
    def first(bad: np.ndarray) -> int:
        return int(np.argmax(bad))

    for name, values, limit, unit in (
            ('transforms[0].translation', positions_m, POSITION_MAX_M, 'm'),):
        bad = ~(np.abs(values) <= limit)
        if bad.any():
            i, j = np.unravel_index(np.argmax(bad), bad.shape)
            return f'point {i}: ' + _outside(f'{name}.{_AXES[j]}', float(values[i, j]), limit,
                                             unit)
    for name, values, limit, unit in (
            ('velocities[0].linear', velocities_mps, SPEED_MAX_MPS, 'm/s'),
            ('accelerations[0].linear', accelerations_mps2, ACCELERATION_MAX_MPS2, 'm/s^2')):
        norms = np.sqrt(np.sum(values * values, axis=1))
        bad = ~(norms <= limit)
        if bad.any():
            i = first(bad)
            return f'point {i}: ' + _norm(name, values[i], limit, unit)
    norms = np.sqrt(np.sum(quaternions_wxyz * quaternions_wxyz, axis=1))
    bad = ~(np.abs(norms - 1.0) <= REFERENCE_QUATERNION_TOLERANCE)
    if bad.any():
        i = first(bad)
        return (f'point {i}: transforms[0].rotation: norm {norms[i]:.6g} differs from 1 by '
                f'more than {REFERENCE_QUATERNION_TOLERANCE:g}')
    tilt = np.maximum(np.abs(quaternions_wxyz[:, 1]), np.abs(quaternions_wxyz[:, 2]))
    bad = tilt > REFERENCE_QUATERNION_TOLERANCE
    if bad.any():
        i = first(bad)
        return (f'point {i}: transforms[0].rotation has roll or pitch (|x|, |y| = '
                f'{tilt[i]:.6g} > {REFERENCE_QUATERNION_TOLERANCE:g}): the reference carries '
                'yaw only')
    for name, values, limit, unit in (
            ('velocities[0].angular.z', yaw_rates_radps, BODY_RATE_MAX_RADPS, 'rad/s'),
            ('accelerations[0].angular.z', yaw_accelerations_radps2,
             YAW_ACCELERATION_MAX_RADPS2, 'rad/s^2')):
        bad = ~(np.abs(values) <= limit)
        if bad.any():
            i = first(bad)
            return f'point {i}: ' + _outside(name, float(values[i]), limit, unit)
    return ''
