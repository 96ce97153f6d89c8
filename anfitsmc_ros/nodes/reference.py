# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The ``reference`` node: the scenario's trajectory as knots, published once on ``reference``.

The trajectory is sampled at the control period (``core.reference.trajectory_knots``), the very
times the controller will be asked about, so the controller's ``PiecewiseTrajectory`` returns the
batch simulator's reference values at every step. The message is reliable + transient local: the
node stays up holding it, and a subscriber that starts later still receives it.
"""
from __future__ import annotations

import sys
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory

from anfitsmc_ros.core.reference import trajectory_knots
from anfitsmc_ros.core.scenario import load_scenario, scenario_path
from anfitsmc_ros.core.timebase import NS_PER_S, control_period_ns
from anfitsmc_ros.nodes import float_range, messages, run_node
from anfitsmc_ros.nodes.params import NodeParameters
from anfitsmc_ros.nodes.qos import REFERENCE_QOS


class ReferenceNode(Node):
    """Publishes one MultiDOFJointTrajectory and keeps it available (transient local).

    Parameters
    ----------
    argv
        The node's command line (default ``sys.argv``): its ``-p`` overrides win over the
        param files (:class:`~anfitsmc_ros.nodes.params.NodeParameters`).
    **node_options
        Passed to rclpy's Node (``context=`` for a node in a test process).
    """

    def __init__(self, argv: list[str] | None = None, **node_options: Any) -> None:
        super().__init__('reference', **node_options)
        params = NodeParameters(self, argv)
        declare = params.declare
        declare('scenario', '', ParameterDescriptor(
            description="scenario file, or a name in config/scenarios ('' = paper)",
            read_only=True))
        declare('knot_rate_hz', 0.0, ParameterDescriptor(
            description="rate the trajectory is sampled at (Hz); 0 = the scenario's control "
            'rate (the knots then fall exactly on the control steps)', read_only=True,
            floating_point_range=float_range(0.0, 10000.0)))
        declare('start_time_s', 0.0, ParameterDescriptor(
            description='time (s, sim or wall clock) of the first knot: header.stamp',
            read_only=True,
            floating_point_range=float_range(0.0, 1e9)))
        params.finish()
        params.log_start()
        path = scenario_path(self.get_parameter('scenario').value)
        scenario = load_scenario(path)
        rate_hz = self.get_parameter('knot_rate_hz').value or scenario.control_rate_hz
        period_ns = control_period_ns(rate_hz)
        start_ns = int(round(self.get_parameter('start_time_s').value * NS_PER_S))
        times_s, samples = trajectory_knots(scenario.trajectory, scenario.duration_s, period_ns)
        times_ns = [start_ns + k * period_ns for k in range(len(times_s))]
        self.message = messages.knots_to_trajectory_msg(times_ns, samples, stamp_ns=start_ns)
        self._publisher = self.create_publisher(MultiDOFJointTrajectory, 'reference',
                                                REFERENCE_QOS)
        self._publisher.publish(self.message)
        self.get_logger().info(f'published {scenario.name!r} reference: {len(samples)} knots '
                               f'every {period_ns / 1e6:g} ms over {scenario.duration_s:g} s')


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run anfitsmc_ros reference``: spins until Ctrl-C or shutdown."""
    return run_node('reference', lambda: ReferenceNode(args), args=args)


if __name__ == '__main__':
    sys.exit(main())
