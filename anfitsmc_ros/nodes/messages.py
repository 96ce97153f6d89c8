# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Conversions between ROS messages and the core's types. No node logic here.

Frames (REP-103/105): ``nav_msgs/Odometry`` carries the pose in ``odom`` (ENU) and the twist in
``base_link`` (FLU), so the body velocity is ``R(q)^T v_world``; the core's ``VehicleState`` keeps
the world velocity. Stamps are integer nanoseconds (``core.timebase``) so a ROS flight and the
batch simulator use the very same times.
"""
from __future__ import annotations

import math
import struct
from typing import Iterable, Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import (AccelStamped, QuaternionStamped, Transform, Twist,
                               WrenchStamped)
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from anfitsmc_ros.core import envelope
from anfitsmc_ros.core.frames import body_to_world, world_to_body, yaw_to_quat
from anfitsmc_ros.core.internals import INTERNALS_LAYOUT, INTERNALS_SIZE
from anfitsmc_ros.core.timebase import NS_PER_S, ns_to_stamp, stamp_to_ns
from anfitsmc_ros.core.types import Command, ReferenceSample, VehicleState
from anfitsmc_ros.nodes import cdr

WORLD_FRAME = envelope.WORLD_FRAME
BODY_FRAME = envelope.BODY_FRAME


# --- stamps -------------------------------------------------------------------------------

def time_msg(t_ns: int) -> Time:
    """``builtin_interfaces/Time`` of integer nanoseconds."""
    sec, nanosec = ns_to_stamp(t_ns)
    return Time(sec=sec, nanosec=nanosec)


def time_ns(stamp: Time) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time`` (or Duration)."""
    return stamp_to_ns(stamp.sec, stamp.nanosec)


def duration_msg(t_ns: int) -> Duration:
    """``builtin_interfaces/Duration`` of integer nanoseconds (>= 0)."""
    sec, nanosec = ns_to_stamp(t_ns)
    return Duration(sec=sec, nanosec=nanosec)


# --- odometry -------------------------------------------------------------------------------

def state_to_odometry(state: VehicleState, t_ns: int, frame_id: str = WORLD_FRAME,
                      child_frame_id: str = BODY_FRAME) -> Odometry:
    """``nav_msgs/Odometry`` of a state: pose in ``frame_id`` (ENU), twist in ``child_frame_id``.

    Covariances stay zero: the simulated state is exact (a real source would fill them).
    """
    msg = Odometry()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    p = state.position_m
    q = state.quaternion_wxyz
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = float(p[0]), float(p[1]), float(p[2])
    pose.orientation.w, pose.orientation.x = float(q[0]), float(q[1])
    pose.orientation.y, pose.orientation.z = float(q[2]), float(q[3])
    velocity_body = world_to_body(q, state.velocity_mps)
    twist = msg.twist.twist
    twist.linear.x, twist.linear.y, twist.linear.z = (float(v) for v in velocity_body)
    w = state.body_rates_radps
    twist.angular.x, twist.angular.y, twist.angular.z = float(w[0]), float(w[1]), float(w[2])
    return msg


def odometry_to_state(msg: Odometry) -> VehicleState:
    """Return the core state of an odometry message (world velocity = ``R(q) v_body``).

    The quaternion is used as sent (not renormalised) so a round trip changes nothing; callers
    check :meth:`VehicleState.is_finite` and the quaternion norm (:func:`quaternion_norm_error`).
    """
    pose = msg.pose.pose
    twist = msg.twist.twist
    q = np.array([pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z])
    velocity_world = body_to_world(q, (twist.linear.x, twist.linear.y, twist.linear.z))
    return VehicleState(
        position_m=np.array([pose.position.x, pose.position.y, pose.position.z]),
        velocity_mps=velocity_world,
        quaternion_wxyz=q,
        body_rates_radps=np.array([twist.angular.x, twist.angular.y, twist.angular.z]),
    )


def quaternion_norm_error(state: VehicleState) -> float:
    """``| |q| - 1 |`` of the state's quaternion (NaN for a non-finite one)."""
    return abs(float(np.linalg.norm(state.quaternion_wxyz)) - 1.0)


# --- reference trajectory -------------------------------------------------------------------

def knots_to_trajectory_msg(times_ns: Sequence[int], samples: Sequence[ReferenceSample],
                            stamp_ns: int = 0, frame_id: str = WORLD_FRAME,
                            joint_name: str = BODY_FRAME) -> MultiDOFJointTrajectory:
    """Build a ``trajectory_msgs/MultiDOFJointTrajectory`` with one joint (``base_link``).

    Per point: transform = position + yaw quaternion, velocities[0] = linear velocity with
    ``angular.z`` = yaw rate, accelerations[0] = linear acceleration with ``angular.z`` = yaw
    acceleration; ``time_from_start`` = knot time - ``stamp_ns``.
    """
    if len(times_ns) != len(samples):
        raise ValueError(f'{len(times_ns)} knot times but {len(samples)} samples')
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = frame_id
    msg.joint_names = [joint_name]
    points = []
    for t_ns, sample in zip(times_ns, samples):
        point = MultiDOFJointTrajectoryPoint()
        transform = Transform()
        p = sample.position_m
        transform.translation.x, transform.translation.y = float(p[0]), float(p[1])
        transform.translation.z = float(p[2])
        q = yaw_to_quat(float(sample.yaw_rad))
        transform.rotation.w, transform.rotation.x = float(q[0]), float(q[1])
        transform.rotation.y, transform.rotation.z = float(q[2]), float(q[3])
        velocity = Twist()
        v = sample.velocity_mps
        velocity.linear.x, velocity.linear.y = float(v[0]), float(v[1])
        velocity.linear.z = float(v[2])
        velocity.angular.z = float(sample.yaw_rate_radps)
        acceleration = Twist()
        a = sample.acceleration_mps2
        acceleration.linear.x, acceleration.linear.y = float(a[0]), float(a[1])
        acceleration.linear.z = float(a[2])
        acceleration.angular.z = float(sample.yaw_acceleration_radps2)
        point.transforms = [transform]
        point.velocities = [velocity]
        point.accelerations = [acceleration]
        point.time_from_start = duration_msg(int(t_ns) - int(stamp_ns))
        points.append(point)
    msg.points = points
    return msg


def trajectory_msg_to_knots(
        msg: MultiDOFJointTrajectory) -> tuple[np.ndarray, list[ReferenceSample]]:
    """Knot times (integer ns, absolute) and samples of a reference message.

    Raises ValueError naming the problem for an empty trajectory, a frame or joint other than
    ``odom`` / ``base_link``, more points than the envelope takes, times that do not strictly
    increase, a non-finite value or one outside the envelope (``core.envelope``), or a point
    without exactly one transform. Yaw is recovered from the quaternion and unwrapped along
    the knots, so a yaw turning past +-pi stays smooth.
    """
    points = msg.points
    _check_reference_header(msg.header.frame_id, msg.joint_names, len(points))
    offsets_ns = np.empty(len(points), dtype=np.int64)
    rows = np.empty((len(points), 19))
    for i, point in enumerate(points):
        if len(point.transforms) != 1:
            raise ValueError(f'reference point {i} has {len(point.transforms)} transforms, '
                             'expected exactly 1 (joint base_link)')
        offsets_ns[i] = time_ns(point.time_from_start)
        tr = point.transforms[0]
        vel = point.velocities[0] if point.velocities else Twist()
        acc = point.accelerations[0] if point.accelerations else Twist()
        q = tr.rotation
        rows[i] = (tr.translation.x, tr.translation.y, tr.translation.z,
                   q.x, q.y, q.z, q.w,
                   vel.linear.x, vel.linear.y, vel.linear.z,
                   vel.angular.x, vel.angular.y, vel.angular.z,
                   acc.linear.x, acc.linear.y, acc.linear.z,
                   acc.angular.x, acc.angular.y, acc.angular.z)
    return _knots(time_ns(msg.header.stamp), offsets_ns, rows)


def trajectory_cdr_to_knots(data: bytes) -> tuple[np.ndarray, list[ReferenceSample]]:
    """As :func:`trajectory_msg_to_knots`, of the serialized message.

    The header and the length are read first, so a reference longer than the envelope is
    refused before anything else is decoded; the package's own layout (one transform,
    velocity and acceleration per point) is then read without a Python object per point.
    """
    try:
        stamp_ns, frame_id, joints, count, start = cdr.trajectory_header_from_cdr(data)
    except (ValueError, struct.error):
        return trajectory_msg_to_knots(deserialize_message(data, MultiDOFJointTrajectory))
    _check_reference_header(frame_id, joints, count)
    try:
        table = cdr.trajectory_points_from_cdr(data, count, start)
    except ValueError:
        return trajectory_msg_to_knots(deserialize_message(data, MultiDOFJointTrajectory))
    offsets_ns = table['sec'].astype(np.int64) * NS_PER_S + table['nanosec']
    rows = np.concatenate((table['translation'], table['rotation'], table['velocity'],
                           table['acceleration']), axis=1)
    return _knots(stamp_ns, offsets_ns, rows)


def _check_reference_header(frame_id: str, joint_names, points: int) -> None:
    if points == 0:
        raise ValueError('reference trajectory is empty (no points)')
    problem = envelope.reference_problem(frame_id, joint_names, points)
    if problem:
        raise ValueError(f'reference {problem}')


def _knots(stamp_ns: int, offsets_ns: np.ndarray,
           rows: np.ndarray) -> tuple[np.ndarray, list[ReferenceSample]]:
    """Check per-point rows against the envelope and make them knots.

    Rows: translation (3), rotation (x, y, z, w), velocity and acceleration (linear, angular).
    """
    bad = ~np.all(np.isfinite(rows), axis=1)
    if np.any(bad):
        raise ValueError(f'reference point {int(np.argmax(bad))} has a non-finite value')
    times_ns = stamp_ns + offsets_ns
    if len(times_ns) > 1 and np.any(np.diff(times_ns) <= 0):
        i = int(np.argmax(np.diff(times_ns) <= 0))
        raise ValueError(f'reference times do not strictly increase (point {i + 1} at '
                         f'{times_ns[i + 1]} ns after point {i} at {times_ns[i]} ns)')
    position, (qx, qy, qz, qw) = rows[:, 0:3], rows[:, 3:7].T
    velocity, acceleration = rows[:, 7:13], rows[:, 13:19]
    problem = envelope.reference_rows_problem(
        position, velocity[:, :3], acceleration[:, :3], np.stack((qw, qx, qy, qz), axis=1),
        velocity[:, 5], acceleration[:, 5])
    if problem:
        raise ValueError(f'reference {problem}')
    # math.atan2, not numpy's: the yaw the batch simulator has, to the bit (test_lockstep.py).
    yaw = np.unwrap([math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
                     for w, x, y, z in zip(qw.tolist(), qx.tolist(), qy.tolist(), qz.tolist())])
    samples = [ReferenceSample(position_m=position[i].copy(), velocity_mps=velocity[i, :3].copy(),
                               acceleration_mps2=acceleration[i, :3].copy(),
                               yaw_rad=float(yaw[i]), yaw_rate_radps=float(velocity[i, 5]),
                               yaw_acceleration_radps2=float(acceleration[i, 5]))
               for i in range(len(rows))]
    return times_ns, samples


# --- commands -------------------------------------------------------------------------------

def command_to_wrench(command: Command, t_ns: int, frame_id: str = BODY_FRAME) -> WrenchStamped:
    """``cmd_wrench``: force.z = U1 (N), torque = U2..U4 (N*m, FLU)."""
    msg = WrenchStamped()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = frame_id
    msg.wrench.force.z = float(command.thrust_n)
    tau = command.torque_nm
    msg.wrench.torque.x, msg.wrench.torque.y = float(tau[0]), float(tau[1])
    msg.wrench.torque.z = float(tau[2])
    return msg


def wrench_to_inputs(msg: WrenchStamped) -> np.ndarray:
    """Read ``[U1, U2, U3, U4]`` from a ``cmd_wrench`` message.

    force.x/y are not used by a quadcopter.
    """
    w = msg.wrench
    return np.array([w.force.z, w.torque.x, w.torque.y, w.torque.z], dtype=float)


def command_to_attitude(command: Command, t_ns: int,
                        frame_id: str = WORLD_FRAME) -> QuaternionStamped:
    """``cmd_attitude``: the desired attitude ENU <- FLU."""
    msg = QuaternionStamped()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = frame_id
    q = command.attitude_wxyz
    msg.quaternion.w, msg.quaternion.x = float(q[0]), float(q[1])
    msg.quaternion.y, msg.quaternion.z = float(q[2]), float(q[3])
    return msg


def _labelled_dims(layout: Iterable[tuple[str, int]]) -> list[MultiArrayDimension]:
    return [MultiArrayDimension(label=name, size=size, stride=size) for name, size in layout]


_INTERNALS_DIMS = _labelled_dims(INTERNALS_LAYOUT)


def internals_to_msg(vector: np.ndarray) -> Float64MultiArray:
    """``controller/internals``: the packed vector, one ``layout.dim`` per field (label, size)."""
    vector = np.asarray(vector, dtype=float)
    if vector.shape != (INTERNALS_SIZE,):
        raise ValueError(f'internals vector has shape {vector.shape}, '
                         f'expected ({INTERNALS_SIZE},)')
    msg = Float64MultiArray()
    msg.layout.dim = list(_INTERNALS_DIMS)
    msg.data = vector.tolist()
    return msg


def msg_to_internals(msg: Float64MultiArray) -> tuple[np.ndarray, list[tuple[str, int]]]:
    """Return the vector and its (label, size) layout as the message states it."""
    layout = [(dim.label, int(dim.size)) for dim in msg.layout.dim]
    return np.asarray(msg.data, dtype=float), layout


def array_msg(values: Sequence[float], label: str) -> Float64MultiArray:
    """Build a one-dimension ``Float64MultiArray`` (``plant/motor_speeds``)."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=len(values), stride=len(values))]
    msg.data = [float(v) for v in values]
    return msg


def disturbance_to_accel(disturbance: np.ndarray, t_ns: int,
                         frame_id: str = WORLD_FRAME) -> AccelStamped:
    """``plant/disturbance``: the lumped disturbance (6,), linear m/s^2 then angular rad/s^2.

    Framed ``odom``: the linear part acts in the world frame. The angular part is on the
    model's attitude channels (docs/NODES.md#topics), which one frame id cannot name.
    """
    msg = AccelStamped()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = frame_id
    d = [float(v) for v in disturbance]
    msg.accel.linear.x, msg.accel.linear.y, msg.accel.linear.z = d[0:3]
    msg.accel.angular.x, msg.accel.angular.y, msg.accel.angular.z = d[3:6]
    return msg


# --- diagnostics ----------------------------------------------------------------------------

LEVEL_OK = DiagnosticStatus.OK
LEVEL_WARN = DiagnosticStatus.WARN
LEVEL_ERROR = DiagnosticStatus.ERROR


def diagnostic_status(name: str, level: int | bytes, message: str, values: dict,
                      hardware_id: str = '') -> DiagnosticStatus:
    """Build a ``DiagnosticStatus`` with ``values`` as key/value strings (floats to 6 digits).

    A non-finite float (an odometry age before any odometry, a latency with nothing measured)
    is left out: no NaN leaves a node, not even as text, and the message says what is missing.
    """
    status = DiagnosticStatus()
    status.name = name
    status.hardware_id = hardware_id
    status.level = level if isinstance(level, bytes) else bytes([int(level)])
    status.message = message
    status.values = [KeyValue(key=str(k), value=(f'{v:.6g}' if isinstance(v, float) else str(v)))
                     for k, v in values.items()
                     if not (isinstance(v, float) and not math.isfinite(v))]
    return status


def diagnostic_values(status: DiagnosticStatus) -> dict[str, str]:
    """Return the key/value pairs of a status as a dict."""
    return {kv.key: kv.value for kv in status.values}


__all__ = [
    'WORLD_FRAME', 'BODY_FRAME', 'time_msg', 'time_ns', 'duration_msg',
    'state_to_odometry', 'odometry_to_state', 'quaternion_norm_error',
    'knots_to_trajectory_msg', 'trajectory_msg_to_knots', 'trajectory_cdr_to_knots',
    'command_to_wrench', 'wrench_to_inputs', 'command_to_attitude',
    'internals_to_msg', 'msg_to_internals', 'array_msg', 'disturbance_to_accel',
    'diagnostic_status', 'diagnostic_values', 'LEVEL_OK', 'LEVEL_WARN', 'LEVEL_ERROR',
]
