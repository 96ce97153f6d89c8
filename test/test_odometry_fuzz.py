# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Property-based fuzzing of the odometry the controller node takes.

Any Odometry message (finite, huge, NaN or infinite fields, an unnormalised quaternion, stamps
from the past, the future or another clock) handed to the real ``ControllerNode`` gives either a
command whose every number is finite, or no command; never an exception out of the callback.
After any such burst, valid odometry is answered again (nothing hostile poisons the node).

The node is built in this process on a private ROS_DOMAIN_ID; its publishers are read by
wrapping their ``publish`` (the encoded bytes are decoded back with rclpy's own deserialiser).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.nodes import messages, run_node
from anfitsmc_ros.nodes.controller import ControllerNode
from node_harness import CONFIG, PERIOD_NS
from test_nodes_controller import _knots, _states

_ANY = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                 st.sampled_from([0.0, 1e-300, 1e210, -1e300, 1e308, math.nan, math.inf]))
_VECTOR = st.tuples(_ANY, _ANY, _ANY)
_STAMP_NS = st.one_of(st.integers(min_value=0, max_value=2 ** 62),
                      st.sampled_from([0, PERIOD_NS, 10 ** 15, 2 ** 62]))


@pytest.fixture(autouse=True)
def _private_domain(monkeypatch, ros_domain_id):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(ros_domain_id))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


class _Captured:
    """Stands in for a publisher: keeps what the node publishes."""

    def __init__(self) -> None:
        self.sent: list = []

    def publish(self, data) -> None:
        self.sent.append(data)


def _odometry_bytes(position, velocity, quaternion, rates, stamp_ns: int) -> bytes:
    msg = messages.state_to_odometry(
        VehicleState(np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)), 0)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10 ** 9)
    pose, twist = msg.pose.pose, msg.twist.twist
    pose.position.x, pose.position.y, pose.position.z = position
    pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = quaternion
    twist.linear.x, twist.linear.y, twist.linear.z = velocity
    twist.angular.x, twist.angular.y, twist.angular.z = rates
    return serialize_message(msg)


def _wrench_values(data) -> np.ndarray:
    msg = data if isinstance(data, WrenchStamped) else deserialize_message(data, WrenchStamped)
    return messages.wrench_to_inputs(msg)


def _run_controller(body) -> None:
    argv = ['controller', '--ros-args']
    for name in ('vehicle.yaml', 'controller.yaml', 'fly.yaml'):
        argv += ['--params-file', str(CONFIG / name)]
    argv += ['-p', 'odom_timeout_s:=3600.0']
    failures: list = []

    def run(node) -> int:
        try:
            body(node)
        except BaseException as err:        # reported after the node is down
            failures.append(err)
        return 0
    assert run_node('controller', lambda: ControllerNode(argv), run, argv) == 0
    if failures:
        raise failures[0]


@given(burst=st.lists(st.tuples(_VECTOR, _VECTOR, st.tuples(_ANY, _ANY, _ANY, _ANY), _VECTOR,
                                _STAMP_NS), min_size=1, max_size=6))
@settings(max_examples=60, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
def test_any_odometry_gives_a_finite_command_or_none_and_never_poisons_the_node(burst):
    times_ns, samples = _knots()
    good = _states(2)

    def body(node) -> None:
        wrenches = _Captured()
        node._wrench_pub = wrenches
        node._attitude_pub = _Captured()
        node._internals_pub = _Captured()
        node._on_reference(messages.knots_to_trajectory_msg(times_ns, samples))
        node._on_odometry(_odometry_bytes(good[0].position_m, good[0].velocity_mps,
                                          good[0].quaternion_wxyz, good[0].body_rates_radps, 0))
        assert len(wrenches.sent) == 1
        for position, velocity, quaternion, rates, stamp_ns in burst:
            node._on_odometry(_odometry_bytes(position, velocity, quaternion, rates, stamp_ns))
        for data in wrenches.sent:
            assert np.all(np.isfinite(_wrench_values(data)))
        # Valid odometry after the burst is answered (a fresh stamp, a little later than any
        # stamp the burst could have made the node keep within its future tolerance).
        before = len(wrenches.sent)
        node._on_odometry(_odometry_bytes(good[1].position_m, good[1].velocity_mps,
                                          good[1].quaternion_wxyz, good[1].body_rates_radps,
                                          PERIOD_NS))
        answered = len(wrenches.sent) > before
        kept_ns = node._last_stamp_ns or 0
        assert answered or kept_ns >= PERIOD_NS, (kept_ns, burst)
        assert np.all(np.isfinite(_wrench_values(wrenches.sent[-1])))
    _run_controller(body)
