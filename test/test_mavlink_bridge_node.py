# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The mavlink_bridge node as a process: DDS on one side, MAVLink over UDP loopback on the other.

The simulated vehicle (PX4 profile) runs in this test process; a test node stands in for the
controller, answering each ``odom`` with a hover command stamped like the odometry, and calls
the bridge's std_srvs services as a user would.
"""
from __future__ import annotations

import math
import os
import subprocess
import time
import tty

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import QuaternionStamped, WrenchStamped
from nav_msgs.msg import Odometry
from numpy.testing import assert_allclose
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from rcl_interfaces.srv import DescribeParameters
from std_srvs.srv import Trigger

import anfitsmc_ros.mavlink  # noqa: F401
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import config_dir, flatten, load_param_file
from anfitsmc_ros.mavlink.sim import SimConfig, VehicleSim
from anfitsmc_ros.nodes import messages
from anfitsmc_ros.nodes.mavlink_bridge import NODE_NAME
from anfitsmc_ros.nodes.mavlink_bridge_params import PARAMETERS
from anfitsmc_ros.nodes.qos import COMMAND_QOS, DIAGNOSTICS_QOS, ODOM_QOS

from node_harness import RosPeer, node_argv, start, stop

WEIGHT_N = 2.0 * 9.81


@pytest.fixture
def vehicle():
    params = load_param_file(config_dir() / 'vehicle_sim.yaml', 'mavlink_vehicle_sim')
    params.update(connection='udpin:127.0.0.1:0', scenario='hover', offboard_loss_timeout_s=30.0)
    sim = VehicleSim(SimConfig.from_params(params))
    sim.port = sim.open()
    sim.start()
    yield sim
    sim.stop()


def test_parameter_table_is_the_param_file():
    """Each key of config/mavlink_bridge.yaml has a row in the table, and nothing else does."""
    defaults = flatten(load_param_file(config_dir() / 'mavlink_bridge.yaml', NODE_NAME))
    assert sorted(defaults) == sorted(name for name, *_ in PARAMETERS)
    for name, _, bounds, text in PARAMETERS:
        assert text, name
        if bounds is not None:
            assert bounds[0] <= defaults[name] <= bounds[1], name


class StandInController:
    """Answers every odometry with a hover command (or ``thrust_n``) of the same stamp."""

    def __init__(self, peer: RosPeer):
        node = peer.node
        self.answering = True
        self.thrust_n = WEIGHT_N
        self.odom: list[Odometry] = []
        self.states: list[str] = []
        self.diagnostics: list[dict] = []
        self.wrench = node.create_publisher(WrenchStamped, 'cmd_wrench', COMMAND_QOS)
        self.attitude = node.create_publisher(QuaternionStamped, 'cmd_attitude', COMMAND_QOS)
        node.create_subscription(Odometry, 'odom', self._on_odom, ODOM_QOS)
        node.create_subscription(String, 'bridge/state', lambda m: self.states.append(m.data),
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 DIAGNOSTICS_QOS)
        self.clients = {name: node.create_client(Trigger, f'mavlink_bridge/{name}')
                        for name in ('arm', 'start_offboard', 'land')}

    def _on_odom(self, msg: Odometry) -> None:
        self.odom.append(msg)
        if not self.answering:
            return
        wrench = WrenchStamped()
        wrench.header.stamp = msg.header.stamp
        wrench.header.frame_id = 'base_link'
        wrench.wrench.force.z = self.thrust_n
        attitude = QuaternionStamped()
        attitude.header.stamp = msg.header.stamp
        attitude.header.frame_id = 'odom'
        attitude.quaternion.w = 1.0
        self.wrench.publish(wrench)
        self.attitude.publish(attitude)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == '/mavlink_bridge: link':
                self.diagnostics.append({kv.key: kv.value for kv in status.values})

    def call(self, peer: RosPeer, name: str, timeout_s: float = 15.0):
        client = self.clients[name]
        assert peer.spin_until(client.service_is_ready, 10.0), f'service {name} not offered'
        future = client.call_async(Trigger.Request())
        assert peer.spin_until(future.done, timeout_s), f'{name}: no response'
        return future.result()


def test_bridge_node_services_odometry_diagnostics_and_failsafe(ros_env, ros_domain_id,
                                                                tmp_path, vehicle):
    bridge = start(node_argv('mavlink_bridge', ['mavlink_bridge.yaml'],
                             f'mavlink_bridge:connection:=udpout:127.0.0.1:{vehicle.port}',
                             'mavlink_bridge:stream_before_mode_s:=1.1',
                             'mavlink_bridge:diagnostics_period_s:=0.3',
                             # the stale-setpoint failsafe is the rule under test, not a
                             # hand-back of the test process's pauses
                             'mavlink_bridge:handback.enabled:=false'),
                   ros_env, tmp_path / 'bridge.log')
    peer = RosPeer(ros_domain_id)
    try:
        ctl = StandInController(peer)
        assert peer.spin_until(lambda: len(ctl.odom) > 300, 20.0), (
            (tmp_path / 'bridge.log').read_text())
        # Streaming for more than a second, yet nothing asked: no mode change, no arming.
        assert vehicle.counters['setpoints'] > 200
        assert vehicle.counters['arm_requests'] == 0 and vehicle.counters['mode_requests'] == 0
        assert not vehicle.armed and vehicle.mode_name() == 'POSCTL'
        # Odometry is the vehicle's state in ENU / FLU.
        last = ctl.odom[-1]
        assert (last.header.frame_id, last.child_frame_id) == ('odom', 'base_link')
        p = last.pose.pose.position
        assert_allclose([p.x, p.y, p.z], vehicle.state().position_m, atol=1e-3)
        pre_flight_s = last.header.stamp.sec + last.header.stamp.nanosec * 1e-9
        assert -10.0 <= pre_flight_s < 0.0         # before OFFBOARD: pre-flight time
        # Parameters carry the table's descriptors: read-only, typed, with its ranges.
        describe = peer.node.create_client(DescribeParameters,
                                           'mavlink_bridge/describe_parameters')
        assert peer.spin_until(describe.service_is_ready, 10.0)
        table = {name: (kind, bounds, text) for name, kind, bounds, text in PARAMETERS}
        names = ['connection', 'baud', 'setpoint.hover_thrust', 'signing.key_file']
        future = describe.call_async(DescribeParameters.Request(names=names))
        assert peer.spin_until(future.done, 10.0)
        for descriptor in future.result().descriptors:
            kind, bounds, text = table[descriptor.name]
            assert descriptor.read_only and descriptor.description == text
            assert descriptor.type == kind
            ranges = [(r.from_value, r.to_value) for r in
                      (*descriptor.integer_range, *descriptor.floating_point_range)]
            assert ranges == ([bounds] if bounds else [])
        answer = ctl.call(peer, 'start_offboard')
        assert answer.success, answer.message
        assert 'OFFBOARD' in answer.message and vehicle.mode_name() == 'OFFBOARD'
        answer = ctl.call(peer, 'arm')
        assert answer.success and vehicle.armed
        assert peer.spin_until(lambda: ctl.states and ctl.states[-1] == 'offboard')
        peer.spin_for(0.5)
        stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in ctl.odom[-50:]]
        assert all(b > a for a, b in zip(stamps, stamps[1:])) and 0.0 < stamps[-1] < 10.0
        # A non-finite command is refused and counted; nothing non-finite reaches the vehicle.
        ctl.thrust_n = math.nan
        peer.spin_for(0.1)
        ctl.thrust_n = WEIGHT_N
        assert peer.spin_until(lambda: ctl.diagnostics and
                               int(ctl.diagnostics[-1]['setpoints_rejected']) > 0, 5.0)
        assert vehicle.counters['bad_frames'] == 0
        diag = ctl.diagnostics[-1]
        assert int(diag['setpoints_sent']) > 300 and diag['autopilot'] == 'px4'
        for key in ('packets_received', 'bad_crc', 'rejected_unsigned', 'commands_refused'):
            assert key in diag
        # The controller goes quiet: the bridge stops forwarding and asks for LAND.
        ctl.answering = False
        assert peer.spin_until(lambda: ctl.states[-1] == 'failsafe')
        assert peer.spin_until(lambda: vehicle.mode_name() == 'AUTO.LAND')
        assert vehicle.counters['failsafes'] == 0       # the bridge's request, not PX4's timer
    finally:
        peer.close()
        code = stop(bridge)
    assert code == 0, (tmp_path / 'bridge.log').read_text()


def test_bridge_refuses_an_open_key_and_reports_a_signing_mismatch(ros_env, ros_domain_id,
                                                                   tmp_path):
    key = tmp_path / 'signing.key'
    key.write_bytes(os.urandom(32))
    key.chmod(0o644)
    # A key file others may read: refused before anything is opened (exit 2).
    refused = subprocess.run(node_argv('mavlink_bridge', ['mavlink_bridge.yaml'],
                                       f'mavlink_bridge:signing.key_file:={key}'),
                             env=ros_env, capture_output=True, text=True, timeout=60,
                             stdin=subprocess.DEVNULL)
    assert refused.returncode == 2 and 'chmod 600' in refused.stderr, refused.stderr
    key.chmod(0o600)
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    os.set_blocking(master, False)
    bridge = start(node_argv('mavlink_bridge', ['mavlink_bridge.yaml'],
                             f'mavlink_bridge:connection:={os.ttyname(slave)}',
                             f'mavlink_bridge:signing.key_file:={key}',
                             'mavlink_bridge:diagnostics_period_s:=0.3'),
                   ros_env, tmp_path / 'bridge.log')
    peer = RosPeer(ros_domain_id)
    states: list[str] = []
    reports: list = []
    peer.node.create_subscription(String, 'bridge/state', lambda m: states.append(m.data),
                                  QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                             durability=DurabilityPolicy.TRANSIENT_LOCAL))
    peer.node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: reports.extend(s for s in m.status if s.name == '/mavlink_bridge: link'),
        DIAGNOSTICS_QOS)
    # An autopilot that signs with another key: its heartbeats are signed, and wrong.
    other = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    other.signing.secret_key = os.urandom(32)
    other.signing.sign_outgoing = True
    other.signing.timestamp = int((time.time() - 1420070400) * 100_000)
    beat = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR,
                                             mavlink.MAV_AUTOPILOT_PX4, 0, 0, 3, 3)

    def mismatch_reported() -> bool:
        try:
            os.write(master, beat.pack(other))
        except BlockingIOError:     # the pty is full: a loaded bridge reads it late
            pass
        try:
            os.read(master, 65536)           # what the bridge sends: keep the pty flowing
        except BlockingIOError:
            pass
        return bool(states and states[-1] == 'signing_mismatch' and reports
                    and reports[-1].message.startswith('signing_mismatch'))
    try:
        assert peer.spin_until(mismatch_reported, 20.0), (tmp_path / 'bridge.log').read_text()
        last = reports[-1]
        assert last.level == messages.LEVEL_ERROR
        values = {kv.key: kv.value for kv in last.values}
        assert int(values['bad_signature']) > 0 and values['autopilot'] == ''
    finally:
        peer.close()
        code = stop(bridge)
        os.close(master)
        os.close(slave)
    assert code == 0, (tmp_path / 'bridge.log').read_text()
