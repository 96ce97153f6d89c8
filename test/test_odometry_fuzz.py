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
import time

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
#: The controller's tolerance for a stamp ahead of its clock (s), as in fly.yaml.
FUTURE_TOLERANCE_S = 0.5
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

    def get_subscription_count(self) -> int:
        return 1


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


def _run_controller(body, *params: str) -> None:
    argv = ['controller', '--ros-args']
    for name in ('vehicle.yaml', 'controller.yaml', 'fly.yaml'):
        argv += ['--params-file', str(CONFIG / name)]
    argv += ['-p', 'odom_timeout_s:=60.0', '-p', f'odom_future_tolerance_s:={FUTURE_TOLERANCE_S}']
    for param in params:
        argv += ['-p', param]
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


#: A sample: each field either the valid one (None) or hostile, so that hostile stamps also
#: come on otherwise valid samples and each field is tried alone as well as together.
_SAMPLE = st.tuples(st.none() | _VECTOR, st.none() | _VECTOR,
                    st.none() | st.tuples(_ANY, _ANY, _ANY, _ANY), st.none() | _VECTOR,
                    st.none() | _STAMP_NS)
_BURSTS = st.lists(_SAMPLE, min_size=1, max_size=6)


def test_any_odometry_gives_a_finite_command_or_none_and_never_poisons_the_node():
    times_ns, samples = _knots()
    good = _states(1)[0]

    def body(node) -> None:
        wrenches = _Captured()
        node._wrench_pub = wrenches
        node._attitude_pub = _Captured()
        node._internals_pub = _Captured()
        node._on_reference(serialize_message(messages.knots_to_trajectory_msg(times_ns, samples)))
        valid = {'stamp_ns': 0, 'wall_s': time.monotonic(), 'new_flights': 0}

        def send_valid() -> bool:
            before = len(wrenches.sent)
            node._on_odometry(_odometry_bytes(good.position_m, good.velocity_mps,
                                              good.quaternion_wxyz, good.body_rates_radps,
                                              valid['stamp_ns']))
            valid['wall_s'] = time.monotonic()
            return len(wrenches.sent) > before

        assert send_valid()

        # One node for every example, as in a flight: what a burst leaves behind must not
        # poison the valid odometry that follows it.
        @given(burst=_BURSTS)
        @settings(max_examples=300, derandomize=True, database=None, deadline=None,
                  suppress_health_check=list(HealthCheck))
        def one_burst(burst) -> None:
            for position, velocity, quaternion, rates, stamp_ns in burst:
                node._on_odometry(_odometry_bytes(
                    good.position_m if position is None else position,
                    good.velocity_mps if velocity is None else velocity,
                    good.quaternion_wxyz if quaternion is None else quaternion,
                    good.body_rates_radps if rates is None else rates,
                    valid['stamp_ns'] + PERIOD_NS if stamp_ns is None else stamp_ns))
            for data in wrenches.sent:
                assert np.all(np.isfinite(_wrench_values(data)))
            # A stamp the node kept from the burst may be ahead of the valid stream by at
            # most its tolerance plus the time since (a plausible sample), never by more,
            # unless the valid stream fell silent long enough for a new flight (core.gate).
            kept_ns = node._gate.last_ns or 0
            slack_ns = (FUTURE_TOLERANCE_S + time.monotonic() - valid['wall_s']) * 1e9
            assert kept_ns <= valid['stamp_ns'] + slack_ns or \
                node._gate.counts['new_flights'] > valid['new_flights'], (kept_ns, burst)
            valid['new_flights'] = node._gate.counts['new_flights']
            valid['stamp_ns'] = max(valid['stamp_ns'], kept_ns) + PERIOD_NS
            assert send_valid(), burst
            assert np.all(np.isfinite(_wrench_values(wrenches.sent[-1])))
        one_burst()
    _run_controller(body)
