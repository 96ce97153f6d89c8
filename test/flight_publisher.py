# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""A stand-in for a flight's nodes: publishes every topic of a flight with real rclpy over DDS.

Run as a child process by the recorder tests and benchmark::

    python test/flight_publisher.py --steps 500 --rate-hz 250 [--namespace uav1]

It waits until each publisher has a subscriber, publishes ``--steps`` control steps (sim time
``k * period`` on ``/clock`` and in every header), waits until reliable delivery is acknowledged
and prints one JSON line ``{"counts": {topic: n}, "wall_s": ...}``. The values are a deterministic
function of the step (:func:`synthetic_internals`), so a test can recompute what a bag must hold.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from anfitsmc_ros.core.internals import INTERNALS_LAYOUT  # noqa: E402
from anfitsmc_ros.core.timebase import NS_PER_S, control_period_ns  # noqa: E402

PHASES_S = [[0.0, 0.8], [0.8, 1.6], [1.6, 2.0]]


def synthetic_fields(t_s: np.ndarray) -> dict[str, np.ndarray]:
    """Internals fields at times ``t_s`` (N,): a helix flown with a known error."""
    t = np.asarray(t_s, dtype=float)
    desired = np.stack([3 * np.cos(t), 3 * np.sin(t), 2 + 0.5 * t], axis=-1)
    error = np.stack([0.1 * np.sin(2 * t), 0.05 * np.cos(3 * t), 0.02 * t], axis=-1)
    euler_d = np.stack([0.05 * np.sin(t), -0.04 * np.cos(t), np.full_like(t, 0.5)], axis=-1)
    euler = euler_d + np.stack([0.01 * np.cos(5 * t), 0.02 * np.sin(4 * t), 0.03 * t], axis=-1)
    inputs = np.stack([9.81 * 2 + np.sin(7 * t), 0.1 * np.sign(np.sin(11 * t)),
                       0.05 * np.cos(3 * t), 0.01 * t], axis=-1)
    ones = np.ones((t.size, 6))
    return {
        'stamp_s': t[:, None],
        'position_desired_m': desired,
        'velocity_desired_mps': np.stack([-3 * np.sin(t), 3 * np.cos(t), 0.5 + 0 * t], axis=-1),
        'position_m': desired - error,
        'euler_desired_rad': euler_d,
        'euler_rad': euler,
        'virtual_accel_mps2': np.stack([np.cos(t), np.sin(t), 0 * t], axis=-1),
        'surface': 0.1 * np.sin(t)[:, None] * ones,
        'k_hat': 0.01 * t[:, None] * ones * np.arange(1, 7),
        'sigma_hat': 0.5 + 0.1 * t[:, None] * ones,
        'saturated': (np.sin(11 * t) > 0.9)[:, None].astype(float) * np.ones((t.size, 5)),
        'inputs': inputs,
        # Motor 3 found degraded from 1 s on: the estimate falls from 1 to 0.6.
        'rotor_effectiveness': np.column_stack([np.ones(t.size), np.ones(t.size),
                                                np.where(t >= 1.0, 0.6, 1.0),
                                                np.ones(t.size)]),
        'fault_decision': (t >= 1.0)[:, None].astype(float),
        'fault_motor': 3.0 * (t >= 1.0)[:, None],
    }


def synthetic_motor_faults(t_s: float) -> dict[str, list[float]]:
    """Return the plant's truth at ``t_s``: motor 3 at 0.6 from 1 s on, as estimated."""
    return {'stamp_s': [float(t_s)],
            'motor_effectiveness': [1.0, 1.0, 0.6 if t_s >= 1.0 else 1.0, 1.0],
            'stuck_speed_radps': [float('nan')] * 4}


def motor_faults_msg(t_s: float):
    """``plant/motor_faults`` at ``t_s``, one labelled dimension per field, as plant_sim sends."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from anfitsmc_ros.bag import MOTOR_FAULTS_LAYOUT
    fields = synthetic_motor_faults(t_s)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=name, size=size, stride=size)
                      for name, size in MOTOR_FAULTS_LAYOUT]
    msg.data = [v for name, _ in MOTOR_FAULTS_LAYOUT for v in fields[name]]
    return msg


def synthetic_internals(t_s: np.ndarray) -> np.ndarray:
    """Build the (N, INTERNALS_SIZE) stack of internals vectors at ``t_s``, in the wire order."""
    fields = synthetic_fields(t_s)
    return np.concatenate([fields[name].reshape(len(t_s), size)
                           for name, size in INTERNALS_LAYOUT], axis=1)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--steps', type=int, default=500)
    parser.add_argument('--rate-hz', type=float, default=250.0,
                        help='publishing pace; 0 = as fast as possible')
    parser.add_argument('--control-rate-hz', type=float, default=250.0,
                        help='sim-time spacing of the steps')
    parser.add_argument('--namespace', default='')
    parser.add_argument('--publish-times', action='store_true',
                        help='also print the monotonic time each step left (internals_sent_s)')
    parser.add_argument('--bridge-state', action='store_true',
                        help="also publish the bridge's bridge/state (std_msgs/String, transient "
                             'local), once before any subscriber exists and every 100 steps')
    parser.add_argument('--publisher-depth', type=int, default=0,
                        help="override the publishers' history depth (0 = the package QoS)")
    parser.add_argument('--subscribers', type=int, default=1,
                        help='wait for this many subscribers on every topic first')
    options = parser.parse_args()

    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock

    from anfitsmc_ros.core.types import ReferenceSample
    from anfitsmc_ros.nodes import messages
    from anfitsmc_ros.nodes.qos import TOPIC_QOS, TOPIC_TYPES
    from anfitsmc_ros.nodes.recorder import message_class

    rclpy.init()
    node = rclpy.create_node('flight_publisher', namespace=options.namespace or None)

    def profile(name):
        qos = TOPIC_QOS[name]
        if options.publisher_depth and name != 'reference':
            qos = QoSProfile(history=qos.history, depth=options.publisher_depth,
                             reliability=qos.reliability, durability=qos.durability)
        return qos

    pubs = {name: node.create_publisher(message_class(TOPIC_TYPES[name]), name, profile(name))
            for name in TOPIC_TYPES}
    counts = {name: 0 for name in pubs}
    if options.bridge_state:
        from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
        from std_msgs.msg import String
        pubs['bridge/state'] = node.create_publisher(String, 'bridge/state', QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        # Before anyone listens: only transient-local delivery brings it to the recorder.
        pubs['bridge/state'].publish(String(data='connecting'))
        counts['bridge/state'] = 1
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() < options.subscribers for p in pubs.values()):
        if time.monotonic() > deadline:
            print('flight_publisher: no subscriber appeared', file=sys.stderr)
            return 1
        time.sleep(0.02)

    period_ns = control_period_ns(options.control_rate_hz)
    times_s = np.arange(options.steps) * period_ns / NS_PER_S
    stack = synthetic_internals(times_s)
    columns = synthetic_fields(times_s)

    def publish(name, msg):
        pubs[name].publish(msg)
        counts[name] += 1

    knots = [ReferenceSample(np.array([3.0, 0.0, 2.0]), np.zeros(3), np.zeros(3), 0.5)]
    publish('reference', messages.knots_to_trajectory_msg([0], knots))
    start = time.monotonic()
    sent_s: list[float] = []
    for k in range(options.steps):
        if options.rate_hz > 0:
            delay = start + k / options.rate_hz - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        t_ns = k * period_ns
        stamp = messages.time_msg(t_ns)
        publish('/clock', Clock(clock=stamp))
        fields = {name: values[k] for name, values in columns.items()}
        odom = messages.Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = messages.WORLD_FRAME
        odom.child_frame_id = messages.BODY_FRAME
        p = fields['position_m']
        odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = (
            float(p[0]), float(p[1]), float(p[2]))
        odom.pose.pose.orientation.w = 1.0
        publish('odom', odom)
        publish('controller/internals', messages.internals_to_msg(stack[k]))
        if options.publish_times:
            sent_s.append(time.monotonic())
        wrench = messages.WrenchStamped()
        wrench.header.stamp = stamp
        wrench.header.frame_id = messages.BODY_FRAME
        u = fields['inputs']
        wrench.wrench.force.z = float(u[0])
        wrench.wrench.torque.x, wrench.wrench.torque.y, wrench.wrench.torque.z = (
            float(u[1]), float(u[2]), float(u[3]))
        publish('cmd_wrench', wrench)
        attitude = messages.QuaternionStamped()
        attitude.header.stamp = stamp
        attitude.header.frame_id = messages.WORLD_FRAME
        attitude.quaternion.w = 1.0
        publish('cmd_attitude', attitude)
        disturbance = np.full(6, np.sin(3 * np.pi * times_s[k]) if times_s[k] >= 0.8 else 0.0)
        publish('plant/disturbance', messages.disturbance_to_accel(disturbance, t_ns))
        publish('plant/motor_speeds', messages.array_msg([400.0 + k % 7] * 4, 'motor_speed_radps'))
        if k == 0 or (synthetic_motor_faults(times_s[k])['motor_effectiveness']
                      != synthetic_motor_faults(times_s[k - 1])['motor_effectiveness']):
            publish('plant/motor_faults', motor_faults_msg(times_s[k]))   # on change, as plant_sim
        if options.bridge_state and k % 100 == 99:
            publish('bridge/state', String(data=f'offboard {k}'))
        if k % 250 == 0:
            status = messages.diagnostic_status('flight_publisher', 0, 'ok', {'step': k})
            array = message_class('diagnostic_msgs/msg/DiagnosticArray')(status=[status])
            array.header.stamp = stamp
            publish('/diagnostics', array)
    wall_s = time.monotonic() - start
    for pub in pubs.values():
        if not pub.wait_for_all_acked(Duration(seconds=20)):
            print(f'flight_publisher: {pub.topic_name} not acknowledged', file=sys.stderr)
            return 1
    resolved = {node.resolve_topic_name(name): n for name, n in counts.items()}
    # start_monotonic: CLOCK_MONOTONIC is system-wide, so another process can tell which steps
    # were out at a given moment (step k leaves at start + k / rate).
    report = {'counts': resolved, 'wall_s': wall_s, 'start_monotonic': start}
    if options.publish_times:
        report['internals_sent_s'] = sent_s
    print(json.dumps(report), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
