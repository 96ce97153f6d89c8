# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The controller's start-up: from its process start to its first answers.

    python benchmarks/bench_startup.py [--runs 3] [--domain-id N]

Starts ``python -m anfitsmc_ros.nodes.controller`` with the shipped param files (what
``ros2 run anfitsmc_ros controller`` runs) on a private ROS_DOMAIN_ID, ``--runs`` times, and
times, from the ``Popen`` on, when this process (rclpy started beforehand) sees the
``list_parameters`` service, when a ``list_parameters`` request is answered, and when the
controller takes odometry (its ``odom`` subscription, made once its kernels are in and a
reference came: a latched reference is published here). The kernels are loaded from the cache
(run ``python -m anfitsmc_ros.core.warm controller`` first, or the first run compiles them,
announced). Printed per run and as medians, with the load average.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import rclpy  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.srv import ListParameters  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402

from anfitsmc_ros.core.reference import trajectory_knots  # noqa: E402
from anfitsmc_ros.core.scenario import load_scenario  # noqa: E402
from anfitsmc_ros.nodes import messages  # noqa: E402
from anfitsmc_ros.nodes.qos import ODOM_QOS, REFERENCE_QOS  # noqa: E402

CONFIG = REPO / 'config'
PERIOD_NS = 4_000_000


def _reference() -> MultiDOFJointTrajectory:
    scenario = load_scenario(CONFIG / 'scenarios' / 'paper.yaml')
    times_s, samples = trajectory_knots(scenario.trajectory, 2.0, PERIOD_NS)
    return messages.knots_to_trajectory_msg([k * PERIOD_NS for k in range(len(times_s))],
                                            samples)


def one_run(node, client, odom_pub, env: dict[str, str], timeout_s: float) -> dict[str, float]:
    """Start the controller once; the seconds to each answer (then stop it)."""
    argv = [sys.executable, '-m', 'anfitsmc_ros.nodes.controller', '--ros-args',
            '--params-file', str(CONFIG / 'vehicle.yaml'),
            '--params-file', str(CONFIG / 'controller.yaml')]
    for _ in range(20):     # a graph as it is now: no endpoint of an earlier run left in it
        rclpy.spin_once(node, timeout_sec=0.01)
    if client.service_is_ready() or odom_pub.get_subscription_count():
        raise RuntimeError('another controller is on this ROS_DOMAIN_ID: pick another one')
    start_s = time.monotonic()
    child = subprocess.Popen(argv, cwd=REPO, env=env, stdin=subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    times: dict[str, float] = {}
    future = None
    try:
        while len(times) < 3:
            now_s = time.monotonic() - start_s
            if now_s > timeout_s or child.poll() is not None:
                raise RuntimeError(f'the controller gave no answer within {now_s:.0f} s '
                                   f'(exit status {child.poll()})')
            if 'service_s' not in times and client.service_is_ready():
                times['service_s'] = now_s
            if 'service_s' in times and future is None:
                future = client.call_async(ListParameters.Request())
            if future is not None and future.done() and 'parameters_s' not in times:
                times['parameters_s'] = now_s
            if 'odometry_s' not in times and odom_pub.get_subscription_count() > 0:
                times['odometry_s'] = now_s
            rclpy.spin_once(node, timeout_sec=0.01)
    finally:
        child.send_signal(2)
        try:
            child.wait(timeout=20)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
    return times


def main(argv: list[str] | None = None) -> int:
    """Entry point; prints the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--domain-id', type=int, default=None,
                        help="ROS_DOMAIN_ID of the runs (default the environment's, else 77)")
    parser.add_argument('--timeout', type=float, default=300.0, metavar='S')
    args = parser.parse_args(argv)
    domain = str(args.domain_id if args.domain_id is not None
                 else os.environ.get('ROS_DOMAIN_ID', '77'))
    os.environ['ROS_DOMAIN_ID'] = domain
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(REPO), env.get('PYTHONPATH', '')]))
    rclpy.init()
    node = rclpy.create_node('bench_startup')
    client = node.create_client(ListParameters, '/controller/list_parameters')
    node.create_publisher(MultiDOFJointTrajectory, 'reference', REFERENCE_QOS).publish(
        _reference())
    odom_pub = node.create_publisher(Odometry, 'odom', ODOM_QOS)
    print(f'controller start-up, {args.runs} runs, ROS_DOMAIN_ID={domain}, '
          f'{platform.processor() or platform.machine()}, {os.cpu_count()} cores')
    runs = []
    try:
        for run in range(args.runs):
            load = os.getloadavg()[0]
            times = one_run(node, client, odom_pub, env, args.timeout)
            runs.append(times)
            print(f'run {run}: list_parameters service seen {times["service_s"]:.2f} s, '
                  f'answered {times["parameters_s"]:.2f} s, odometry taken '
                  f'{times["odometry_s"]:.2f} s (load average {load:.1f})', flush=True)
            # The next run's node must not meet this one's endpoints in discovery.
            gone_by_s = time.monotonic() + 10.0
            while (client.service_is_ready() or odom_pub.get_subscription_count()) and \
                    time.monotonic() < gone_by_s:
                rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    labels = {'service_s': 'service seen', 'parameters_s': 'list_parameters answered',
              'odometry_s': 'odometry taken'}
    for key, label in labels.items():
        print(f'median {label}: {statistics.median(r[key] for r in runs):.2f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
