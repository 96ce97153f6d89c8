# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Message <-> core conversions: frames, stamps, trajectories, internals, against numpy."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from rclpy.serialization import deserialize_message, serialize_message

from anfitsmc_ros.core.frames import euler_to_quat, quat_to_rotation_matrix
from anfitsmc_ros.core.internals import INTERNALS_LAYOUT, INTERNALS_SIZE, pack
from anfitsmc_ros.core.timebase import NS_PER_S
from anfitsmc_ros.core.types import Command, ReferenceSample, VehicleState
from anfitsmc_ros.nodes import messages
from anfitsmc_ros.nodes.qos import TOPIC_QOS, TOPIC_TYPES, qos_for
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from trajectory_msgs.msg import MultiDOFJointTrajectory


def _state(rng: np.random.Generator) -> VehicleState:
    roll, pitch, yaw = rng.uniform(-1.0, 1.0, 3) * np.array([0.6, 0.6, 3.0])
    return VehicleState(position_m=rng.normal(size=3), velocity_mps=rng.normal(size=3),
                        quaternion_wxyz=euler_to_quat(roll, pitch, yaw),
                        body_rates_radps=rng.normal(size=3))


def test_odometry_twist_is_body_frame_and_round_trips():
    rng = np.random.default_rng(3)
    for _ in range(20):
        state = _state(rng)
        t_ns = int(rng.integers(0, 100 * NS_PER_S))
        msg = deserialize_message(serialize_message(messages.state_to_odometry(state, t_ns)),
                                  Odometry)
        assert msg.header.frame_id == 'odom' and msg.child_frame_id == 'base_link'
        assert messages.time_ns(msg.header.stamp) == t_ns
        # Independent check of the body velocity: rotate the world velocity by the inverse
        # rotation built from the conjugate quaternion.
        w, x, y, z = state.quaternion_wxyz
        r_inverse = quat_to_rotation_matrix(np.array([w, -x, -y, -z]))
        v_body = np.array([msg.twist.twist.linear.x, msg.twist.twist.linear.y,
                           msg.twist.twist.linear.z])
        assert_allclose(v_body, r_inverse @ state.velocity_mps, atol=1e-12)
        back = messages.odometry_to_state(msg)
        assert_array_equal(back.position_m, state.position_m)
        assert_array_equal(back.quaternion_wxyz, state.quaternion_wxyz)
        assert_array_equal(back.body_rates_radps, state.body_rates_radps)
        assert_allclose(back.velocity_mps, state.velocity_mps, atol=1e-14)


def test_nan_odometry_stays_non_finite():
    msg = messages.state_to_odometry(_state(np.random.default_rng(1)), 0)
    msg.twist.twist.linear.y = math.nan
    assert not messages.odometry_to_state(msg).is_finite()
    msg = messages.state_to_odometry(_state(np.random.default_rng(1)), 0)
    msg.pose.pose.orientation.w = math.inf
    assert not messages.odometry_to_state(msg).is_finite()


def _knots(n: int, period_ns: int) -> tuple[list[int], list[ReferenceSample]]:
    times_ns = [k * period_ns for k in range(n)]
    samples = []
    for k in range(n):
        t = k * period_ns / NS_PER_S
        samples.append(ReferenceSample(
            position_m=np.array([math.cos(t), math.sin(t), 0.5 * t]),
            velocity_mps=np.array([-math.sin(t), math.cos(t), 0.5]),
            acceleration_mps2=np.array([-math.cos(t), -math.sin(t), 0.0]),
            yaw_rad=1.5 * t, yaw_rate_radps=1.5, yaw_acceleration_radps2=0.0))
    return times_ns, samples


def test_trajectory_round_trip_unwraps_yaw():
    period_ns = 4_000_000
    times_ns, samples = _knots(1500, period_ns)     # 6 s: yaw goes to 9 rad, past +-pi
    msg = messages.knots_to_trajectory_msg(times_ns, samples, stamp_ns=0)
    msg = deserialize_message(serialize_message(msg), MultiDOFJointTrajectory)
    assert msg.joint_names == ['base_link']
    back_times, back = messages.trajectory_msg_to_knots(msg)
    assert_array_equal(back_times, times_ns)
    assert_allclose([s.yaw_rad for s in back], [s.yaw_rad for s in samples], atol=1e-12)
    assert_array_equal(np.array([s.position_m for s in back]),
                       np.array([s.position_m for s in samples]))
    assert_array_equal(np.array([s.acceleration_mps2 for s in back]),
                       np.array([s.acceleration_mps2 for s in samples]))
    assert [s.yaw_rate_radps for s in back] == [1.5] * len(samples)


def test_trajectory_stamp_offsets_knot_times():
    times_ns, samples = _knots(3, 10_000_000)
    msg = messages.knots_to_trajectory_msg([t + 2 * NS_PER_S for t in times_ns], samples,
                                           stamp_ns=2 * NS_PER_S)
    assert messages.time_ns(msg.points[1].time_from_start) == 10_000_000
    back_times, _ = messages.trajectory_msg_to_knots(msg)
    assert_array_equal(back_times, [2 * NS_PER_S + t for t in times_ns])


def test_bad_trajectories_are_rejected_with_the_reason():
    with pytest.raises(ValueError, match='empty'):
        messages.trajectory_msg_to_knots(MultiDOFJointTrajectory())
    times_ns, samples = _knots(4, 4_000_000)
    msg = messages.knots_to_trajectory_msg([0, 8_000_000, 4_000_000, 12_000_000], samples)
    with pytest.raises(ValueError, match='strictly increase'):
        messages.trajectory_msg_to_knots(msg)
    msg = messages.knots_to_trajectory_msg(times_ns, samples)
    msg.points[2].transforms[0].translation.y = math.nan
    with pytest.raises(ValueError, match='point 2 has a non-finite'):
        messages.trajectory_msg_to_knots(msg)


def _far(msg) -> None:
    msg.points[2].transforms[0].translation.y = 1e300


def _zero_quaternion(msg) -> None:
    rotation = msg.points[1].transforms[0].rotation
    rotation.w = rotation.x = rotation.y = rotation.z = 0.0


@pytest.mark.parametrize('decode', ['message', 'cdr'])
@pytest.mark.parametrize('spoil, named', [
    (_far, 'reference point 2: transforms[0].translation.y = 1e+300 m is outside the envelope '
           '(|transforms[0].translation.y| <= 10000 m)'),
    (_zero_quaternion, 'reference point 1: transforms[0].rotation: norm 0 differs from 1 by '
                       'more than 0.001'),
], ids=['position_1e300', 'zero_quaternion'])
def test_a_reference_outside_the_envelope_is_refused_naming_point_field_value_bound(
        decode, spoil, named):
    # The sweep: 1e300 m was taken (finiteness only) and the flight diverged; a zero
    # quaternion passed without comment. Both decoders (the node reads the CDR one) refuse.
    times_ns, samples = _knots(4, 4_000_000)
    msg = messages.knots_to_trajectory_msg(times_ns, samples)
    spoil(msg)
    with pytest.raises(ValueError) as err:
        if decode == 'cdr':
            messages.trajectory_cdr_to_knots(serialize_message(msg))
        else:
            messages.trajectory_msg_to_knots(msg)
    assert str(err.value) == named


def test_a_reference_longer_than_the_envelope_is_refused_before_its_points_are_read():
    # 100 000 valid points stalled the controller about 7 s. The CDR decoder reads the header
    # and the length first: the points behind them are never looked at, so even bytes that are
    # no points at all give the length's refusal, not a decoding error.
    times_ns, samples = _knots(2, 4_000_000)
    msg = messages.knots_to_trajectory_msg(times_ns, samples)
    from anfitsmc_ros.nodes import cdr
    data = bytearray(serialize_message(msg))
    *_, points, start = cdr.trajectory_header_from_cdr(bytes(data))
    assert points == 2 and data[start:start + 4] == (2).to_bytes(4, 'little')
    data[start:start + 4] = (100_000).to_bytes(4, 'little')      # the point count
    with pytest.raises(ValueError, match='100000 points is more than the envelope.s 50000'):
        messages.trajectory_cdr_to_knots(bytes(data))


def test_command_messages_and_internals_layout():
    command = Command(thrust_n=7.5, torque_nm=np.array([0.01, -0.02, 0.003]),
                      attitude_wxyz=euler_to_quat(0.1, 0.0, 0.2),
                      internals={'k_hat': np.arange(6.0)})
    wrench = messages.command_to_wrench(command, 12_000_000)
    assert wrench.header.frame_id == 'base_link'
    assert messages.time_ns(wrench.header.stamp) == 12_000_000
    assert_array_equal(messages.wrench_to_inputs(wrench), command.inputs())
    attitude = messages.command_to_attitude(command, 12_000_000)
    assert attitude.header.frame_id == 'odom'
    assert_array_equal([attitude.quaternion.w, attitude.quaternion.x, attitude.quaternion.y,
                        attitude.quaternion.z], command.attitude_wxyz)
    reference = _knots(1, 4_000_000)[1][0]
    vector = pack(0.012, reference, command)
    msg = messages.internals_to_msg(vector)
    back, layout = messages.msg_to_internals(msg)
    assert layout == list(INTERNALS_LAYOUT)
    assert sum(size for _, size in layout) == INTERNALS_SIZE
    assert_array_equal(back, vector)
    with pytest.raises(ValueError, match='shape'):
        messages.internals_to_msg(vector[:-1])


def test_diagnostic_status_levels_and_values():
    status = messages.diagnostic_status('controller', messages.LEVEL_ERROR, 'odometry stale',
                                        {'odom_age_s': 0.123456789, 'rejected': 3})
    assert status.level == b'\x02'
    assert messages.diagnostic_values(status) == {'odom_age_s': '0.123457', 'rejected': '3'}


def test_diagnostic_status_leaves_out_non_finite_values():
    status = messages.diagnostic_status('plant_sim', messages.LEVEL_OK, 'running',
                                        {'latency_p50_ms': float('nan'),
                                         'odom_age_s': float('inf'), 'steps': 5, 'wall_s': 1.5})
    assert messages.diagnostic_values(status) == {'steps': '5', 'wall_s': '1.5'}


def test_qos_table_covers_every_topic():
    assert set(TOPIC_QOS) == set(TOPIC_TYPES)
    assert TOPIC_QOS['reference'].durability == DurabilityPolicy.TRANSIENT_LOCAL
    for profile in TOPIC_QOS.values():
        assert profile.reliability == ReliabilityPolicy.RELIABLE
    assert qos_for('/uav1/reference') is TOPIC_QOS['reference']
    assert qos_for('odom') is TOPIC_QOS['odom']


# --- the serialized fast path (nodes/cdr.py) against rclpy's own serializer -----------------

def test_cdr_encoders_decode_with_rclpy_to_the_message_objects():
    from geometry_msgs.msg import AccelStamped, QuaternionStamped, WrenchStamped
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray

    from anfitsmc_ros.core.frames import world_to_body
    from anfitsmc_ros.nodes import cdr
    rng = np.random.default_rng(11)
    for t_ns in (0, 4_000_000, 123 * NS_PER_S + 456_789):
        state = _state(rng)
        body = world_to_body(state.quaternion_wxyz, state.velocity_mps)
        data = cdr.OdometryEncoder('odom', 'base_link').encode(
            state.position_m, state.quaternion_wxyz, body, state.body_rates_radps, t_ns)
        assert deserialize_message(data, Odometry) == messages.state_to_odometry(state, t_ns)
        command = Command(thrust_n=float(rng.uniform(5, 30)), torque_nm=rng.normal(size=3),
                          attitude_wxyz=state.quaternion_wxyz)
        u = command.inputs()
        data = cdr.VectorPairEncoder('base_link').encode([0.0, 0.0, *u], t_ns)
        assert (deserialize_message(data, WrenchStamped)
                == messages.command_to_wrench(command, t_ns))
        data = cdr.QuaternionEncoder('odom').encode(command.attitude_wxyz, t_ns)
        assert deserialize_message(data, QuaternionStamped) == \
            messages.command_to_attitude(command, t_ns)
        disturbance = rng.normal(size=6)
        data = cdr.VectorPairEncoder('odom').encode(disturbance, t_ns)
        assert deserialize_message(data, AccelStamped) == \
            messages.disturbance_to_accel(disturbance, t_ns)
        vector = rng.normal(size=INTERNALS_SIZE)
        encoder = cdr.Float64ArrayEncoder([(name, size, size) for name, size in INTERNALS_LAYOUT])
        assert deserialize_message(encoder.encode(vector), Float64MultiArray) == \
            messages.internals_to_msg(vector)
        speeds = rng.uniform(0, 700, 4)
        data = cdr.Float64ArrayEncoder([('motor_speeds_radps', 4, 4)]).encode(speeds)
        assert deserialize_message(data, Float64MultiArray) == \
            messages.array_msg(speeds, 'motor_speeds_radps')
        assert deserialize_message(cdr.clock_to_cdr(t_ns), Clock).clock == messages.time_msg(t_ns)


def test_cdr_decoders_read_what_rclpy_serializes():
    from anfitsmc_ros.nodes import cdr
    rng = np.random.default_rng(5)
    for frame in ('odom', 'o', 'a_longer_world_frame'):     # string padding varies with length
        state = _state(rng)
        msg = messages.state_to_odometry(state, 77_000_001, frame_id=frame,
                                         child_frame_id=frame + '_b')
        t_ns, back = cdr.odometry_from_cdr(serialize_message(msg))
        assert t_ns == 77_000_001
        reference = messages.odometry_to_state(msg)
        for name in ('position_m', 'velocity_mps', 'quaternion_wxyz', 'body_rates_radps'):
            assert_array_equal(getattr(back, name), getattr(reference, name))
        command = Command(thrust_n=12.5, torque_nm=rng.normal(size=3),
                          attitude_wxyz=np.array([1.0, 0, 0, 0]))
        wrench = messages.command_to_wrench(command, 8_000_000, frame_id=frame)
        t_ns, inputs = cdr.wrench_inputs_from_cdr(serialize_message(wrench))
        assert t_ns == 8_000_000
        assert_array_equal(inputs, command.inputs())
    data = serialize_message(messages.state_to_odometry(_state(rng), 0))
    with pytest.raises(ValueError, match='little-endian'):
        cdr.odometry_from_cdr(b'\x00\x00\x00\x00' + data[4:])
    with pytest.raises(ValueError, match='layout'):
        cdr.odometry_from_cdr(data[:-8])
