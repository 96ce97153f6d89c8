# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Serialized (CDR) forms of the per-step messages, written and read without message objects.

A lockstep step moves one odometry and three command messages. Building them as rclpy message
objects and (de)serializing them costs more Python time than the control law (nested
``__init__`` s, field checks); packing the bytes with ``struct`` takes a few microseconds. The
publishers send these bytes as they are (``Publisher.publish(bytes)``) and the hot subscriptions
are raw. The layouts follow the message definitions in XCDR1 little endian (what rmw_fastrtps
writes); test_messages.py checks every function against rclpy's own serializer byte for byte,
and anything that is not little-endian CDR is decoded by rclpy instead.
"""
from __future__ import annotations

import struct
from typing import Sequence

import numpy as np

from anfitsmc_ros.core.frames import body_to_world
from anfitsmc_ros.core.timebase import NS_PER_S
from anfitsmc_ros.core.types import VehicleState

_LITTLE_ENDIAN_CDR = b'\x00\x01\x00\x00'
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_POSE = struct.Struct('<7d')
_TWIST = struct.Struct('<6d')
_ZEROS_36 = bytes(36 * 8)


def _string(text: str) -> bytes:
    """Encode a CDR string (at a 4-aligned offset): length counting the NUL, the bytes, the NUL."""
    data = text.encode('utf-8') + b'\0'
    return _U32.pack(len(data)) + data


def _pad(length: int, alignment: int) -> bytes:
    return bytes(-length % alignment)


def _read_string_end(buf: bytes, offset: int) -> int:
    """Payload offset just after the string starting at ``offset`` (4-aligned)."""
    (length,) = _U32.unpack_from(buf, 4 + offset)
    end = offset + 4 + length
    if length == 0 or 4 + end > len(buf):
        raise ValueError('malformed CDR string')
    return end


def _check(buf: bytes) -> None:
    if buf[:4] != _LITTLE_ENDIAN_CDR:
        raise ValueError(f'not little-endian CDR (encapsulation {bytes(buf[:4])!r})')


def stamp_ns(buf: bytes) -> int:
    """Read the ``header.stamp`` (ns) of any serialized message that starts with a Header."""
    _check(buf)
    sec, nanosec = _STAMP.unpack_from(buf, 4)
    return sec * NS_PER_S + nanosec


# --- nav_msgs/Odometry ----------------------------------------------------------------------

class OdometryEncoder:
    """nav_msgs/Odometry bytes of states, for fixed frame names (zero covariances)."""

    def __init__(self, frame_id: str = 'odom', child_frame_id: str = 'base_link'):
        self._frame = _string(frame_id)
        child_offset = 8 + len(self._frame)
        self._child = _pad(child_offset, 4) + _string(child_frame_id)
        pose_offset = child_offset + len(self._child)
        self._pose_pad = _pad(pose_offset, 8)

    def encode(self, position, quaternion_wxyz, velocity_body, body_rates, t_ns: int) -> bytes:
        """Pose in the world frame, twist in the body frame (as the message defines them)."""
        sec, nanosec = divmod(int(t_ns), NS_PER_S)
        w, x, y, z = quaternion_wxyz
        return b''.join((
            _LITTLE_ENDIAN_CDR, _STAMP.pack(sec, nanosec), self._frame, self._child,
            self._pose_pad,
            _POSE.pack(position[0], position[1], position[2], x, y, z, w), _ZEROS_36,
            _TWIST.pack(velocity_body[0], velocity_body[1], velocity_body[2],
                        body_rates[0], body_rates[1], body_rates[2]), _ZEROS_36))


def odometry_from_cdr(buf: bytes) -> tuple[int, VehicleState]:
    """(stamp ns, state) of serialized nav_msgs/Odometry; world velocity = R(q) v_body.

    Raises ValueError for bytes that are not little-endian CDR of the expected size.
    """
    t_ns, _, _, state = odometry_with_frames_from_cdr(buf)
    return t_ns, state


def odometry_with_frames_from_cdr(buf: bytes) -> tuple[int, str, str, VehicleState]:
    """(stamp ns, frame_id, child_frame_id, state) of serialized nav_msgs/Odometry.

    As :func:`odometry_from_cdr`, with the frames the envelope checks.
    """
    _check(buf)
    sec, nanosec = _STAMP.unpack_from(buf, 4)
    frame_end = _read_string_end(buf, 8)
    child_start = frame_end + (-frame_end % 4)
    offset = _read_string_end(buf, child_start)
    child_end = offset
    offset += -offset % 8
    if 4 + offset + 8 * (7 + 36 + 6 + 36) != len(buf):
        raise ValueError(f'odometry of {len(buf)} bytes: not the Odometry layout')
    px, py, pz, qx, qy, qz, qw = _POSE.unpack_from(buf, 4 + offset)
    vx, vy, vz, wx, wy, wz = _TWIST.unpack_from(buf, 4 + offset + 8 * 43)
    q = (qw, qx, qy, qz)
    frame_id = bytes(buf[4 + 12:4 + frame_end - 1]).decode('utf-8', 'replace')
    child_frame_id = bytes(buf[4 + child_start + 4:4 + child_end - 1]).decode('utf-8',
                                                                              'replace')
    return sec * NS_PER_S + nanosec, frame_id, child_frame_id, VehicleState(
        position_m=np.array([px, py, pz]), velocity_mps=body_to_world(q, (vx, vy, vz)),
        quaternion_wxyz=np.array(q), body_rates_radps=np.array([wx, wy, wz]))


# --- geometry_msgs WrenchStamped / QuaternionStamped / AccelStamped ---------------------------

class VectorPairEncoder:
    """Encoder of a Header followed by six doubles.

    That is WrenchStamped (force, torque) and AccelStamped (linear, angular).
    """

    def __init__(self, frame_id: str):
        self._frame = _string(frame_id)
        self._pad = _pad(8 + len(self._frame), 8)

    def encode(self, values: Sequence[float], t_ns: int) -> bytes:
        """Encode the six ``values`` (linear x, y, z, angular x, y, z) stamped ``t_ns``."""
        sec, nanosec = divmod(int(t_ns), NS_PER_S)
        return b''.join((_LITTLE_ENDIAN_CDR, _STAMP.pack(sec, nanosec), self._frame, self._pad,
                         _TWIST.pack(*(float(v) for v in values))))


def wrench_inputs_from_cdr(buf: bytes) -> tuple[int, np.ndarray]:
    """(stamp ns, [U1, U2, U3, U4]) of serialized WrenchStamped: force.z and the torque."""
    _check(buf)
    sec, nanosec = _STAMP.unpack_from(buf, 4)
    offset = _read_string_end(buf, 8)
    offset += -offset % 8
    if 4 + offset + 48 != len(buf):
        raise ValueError(f'wrench of {len(buf)} bytes: not the WrenchStamped layout')
    _, _, fz, tx, ty, tz = _TWIST.unpack_from(buf, 4 + offset)
    return sec * NS_PER_S + nanosec, np.array([fz, tx, ty, tz])


class QuaternionEncoder:
    """geometry_msgs/QuaternionStamped bytes (the message's x, y, z, w order)."""

    def __init__(self, frame_id: str):
        self._frame = _string(frame_id)
        self._pad = _pad(8 + len(self._frame), 8)
        self._values = struct.Struct('<4d')

    def encode(self, quaternion_wxyz: Sequence[float], t_ns: int) -> bytes:
        """``quaternion_wxyz`` (w first, as the core has it) stamped ``t_ns``."""
        sec, nanosec = divmod(int(t_ns), NS_PER_S)
        w, x, y, z = (float(v) for v in quaternion_wxyz)
        return b''.join((_LITTLE_ENDIAN_CDR, _STAMP.pack(sec, nanosec), self._frame, self._pad,
                         self._values.pack(x, y, z, w)))


# --- std_msgs/Float64MultiArray, rosgraph_msgs/Clock -------------------------------------------

class Float64ArrayEncoder:
    """std_msgs/Float64MultiArray bytes for one fixed layout (labels, sizes) and data length."""

    def __init__(self, layout, data_offset: int = 0):
        parts = [_U32.pack(len(layout))]
        length = 4
        for label, size, stride in layout:
            for field in (_pad(length, 4) + _string(label),
                          _pad(length + len(_string(label)) + len(_pad(length, 4)), 4)
                          + struct.pack('<II', size, stride)):
                parts.append(field)
                length += len(field)
        parts.append(_U32.pack(data_offset))     # 4-aligned: it follows two uint32
        length += 4
        self._prefix = _LITTLE_ENDIAN_CDR + b''.join(parts)
        self._length = length

    def encode(self, data: np.ndarray) -> bytes:
        """Encode the message holding ``data`` under this encoder's layout."""
        data = np.ascontiguousarray(data, dtype='<f8')
        # data: uint32 count (offset already 4-aligned), then the doubles 8-aligned.
        return b''.join((self._prefix, _U32.pack(data.size), _pad(self._length + 4, 8),
                         data.tobytes()))


def clock_to_cdr(t_ns: int) -> bytes:
    """rosgraph_msgs/Clock bytes."""
    sec, nanosec = divmod(int(t_ns), NS_PER_S)
    return _LITTLE_ENDIAN_CDR + _STAMP.pack(sec, nanosec)


# --- trajectory_msgs/MultiDOFJointTrajectory ---------------------------------------------------

def _point_layout(start: int) -> tuple[dict[str, int], int]:
    """Field offsets (from ``start``) and size of a point with one transform, velocity, accel."""
    offsets, at = {}, start
    for name, size in (('transforms', 56), ('velocities', 48), ('accelerations', 48)):
        offsets[f'{name}_count'] = at - start
        at += 4
        at += -at % 8
        offsets[name] = at - start
        at += size
    offsets['time_from_start'] = at - start
    return offsets, at + 8 - start


def trajectory_header_from_cdr(buf: bytes) -> tuple[int, str, list[str], int, int]:
    """(stamp ns, frame_id, joint_names, points, payload offset of the first point)."""
    _check(buf)
    sec, nanosec = _STAMP.unpack_from(buf, 4)
    end = _read_string_end(buf, 8)
    frame_id = bytes(buf[4 + 12:4 + end - 1]).decode('utf-8', 'replace')
    at = end + (-end % 4)
    (names,) = _U32.unpack_from(buf, 4 + at)
    at += 4
    joints = []
    for _ in range(min(names, 64)):
        end = _read_string_end(buf, at)
        joints.append(bytes(buf[4 + at + 4:4 + end - 1]).decode('utf-8', 'replace'))
        at = end + (-end % 4)
    if names > 64:
        raise ValueError(f'{names} joint names')
    (points,) = _U32.unpack_from(buf, 4 + at)
    return sec * NS_PER_S + nanosec, frame_id, joints, points, at + 4


_POINT_FIELDS = [('transforms_count', '<u4'), ('translation', '<f8', 3),
                 ('rotation', '<f8', 4), ('velocities_count', '<u4'), ('velocity', '<f8', 6),
                 ('accelerations_count', '<u4'), ('acceleration', '<f8', 6), ('sec', '<i4'),
                 ('nanosec', '<u4')]


def _point_dtype(start: int, itemsize: int) -> tuple[np.dtype, int]:
    """Build the dtype of a point starting at payload offset ``start``, and the point's size."""
    offsets, size = _point_layout(start)
    at = [offsets['transforms_count'], offsets['transforms'], offsets['transforms'] + 24,
          offsets['velocities_count'], offsets['velocities'], offsets['accelerations_count'],
          offsets['accelerations'], offsets['time_from_start'],
          offsets['time_from_start'] + 4]
    return np.dtype({'names': [f[0] for f in _POINT_FIELDS],
                     'formats': [f[1] if len(f) == 2 else (f[1], f[2]) for f in _POINT_FIELDS],
                     'offsets': at, 'itemsize': itemsize or size}), size


def trajectory_points_from_cdr(buf: bytes, points: int, start: int) -> np.ndarray:
    """Read the points of a serialized trajectory as one structured array (no per-point objects).

    Only for the layout the package sends (one transform, velocity and acceleration each);
    raises ValueError otherwise, and the caller decodes the message with rclpy. Fields:
    ``translation`` (3), ``rotation`` (x, y, z, w), ``velocity``/``acceleration`` (linear x, y,
    z, angular x, y, z), ``sec``, ``nanosec``. A point's size depends on its alignment: the
    first may be shorter, every later one starts 8-aligned and has one size.
    """
    _, first = _point_dtype(start, 0)
    _, rest = _point_dtype(start + first, 0)
    # The serializer may pad the end to a multiple of 8.
    if rest % 8 or points == 0 or \
            not 0 <= len(buf) - (4 + start + first + (points - 1) * rest) < 8:
        raise ValueError('not the one-transform trajectory layout')
    table = np.empty(points, dtype=np.dtype(_POINT_FIELDS))
    for offset, count, stride in ((start, 1, first), (start + first, points - 1, rest)):
        if count:
            dtype, _ = _point_dtype(offset, 0)
            part = np.ndarray((count,), dtype=dtype, buffer=buf, offset=4 + offset,
                              strides=(stride,))
            chosen = slice(0, 1) if offset == start else slice(1, None)
            for name in table.dtype.names:
                table[name][chosen] = part[name]
    for name in ('transforms_count', 'velocities_count', 'accelerations_count'):
        if np.any(table[name] != 1):
            raise ValueError('not the one-transform trajectory layout')
    return table
