# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark: the Python parts of a lockstep step, one by one, in one process without peers.

    python benchmarks/bench_node_parts.py [--calls 2000] [--domain-id 78]

A plant_sim and a controller node (the package's param files, the paper scenario) are built in
this process on a private domain with nobody subscribed, and each part of their per-step work is
called ``--calls`` times: CPU time (user + system) and wall time per call. Publishing here
reaches no reader, so it is the rclpy + middleware floor of a publish; what delivery adds, and
the wake-ups, are in ``bench_ros.py``'s CPU per step (docs/NODES.md#benchmark). Also timed: one
turn of rclpy's executor over each node (what ``HotPath`` pays every service period) and a
zero-timeout wait of a one-subscription wait set with Linux's default timer slack and with the
nodes' (``nodes.precise_wakeups``).
"""
from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _timed(calls: int, fn) -> tuple[float, float]:
    """(CPU us, wall us) per call of ``fn`` after one warm-up call."""
    fn()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for _ in range(calls):
        fn()
    return ((time.process_time() - cpu0) / calls * 1e6,
            (time.perf_counter() - wall0) / calls * 1e6)


def _row(name: str, times: tuple[float, float]) -> None:
    print(f'  {name:44s} {times[0]:8.1f} {times[1]:8.1f}', flush=True)


def _zero_wait(calls: int, slack_ns: int, node, subscription) -> tuple[float, float]:
    """Time a zero-timeout wait in a thread of its own, with timer slack ``slack_ns``."""
    from rclpy.impl.implementation_singleton import rclpy_implementation

    from anfitsmc_ros.nodes import precise_wakeups
    out = {}

    def run() -> None:
        precise_wakeups(slack_ns)
        wait_set = rclpy_implementation.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)

        def wait() -> None:
            wait_set.clear_entities()
            wait_set.add_subscription(subscription.handle)
            wait_set.wait(0)
        out['times'] = _timed(calls, wait)
    thread = threading.Thread(target=run)
    thread.start()
    thread.join()
    return out['times']


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--calls', type=int, default=2000)
    parser.add_argument('--domain-id', type=int, default=78)
    args = parser.parse_args(argv)
    os.environ['ROS_DOMAIN_ID'] = str(args.domain_id)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy

    from anfitsmc_ros.core.frames import world_to_body
    from anfitsmc_ros.core.internals import pack
    from anfitsmc_ros.core.scenario import load_scenario, scenario_path
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor

    from anfitsmc_ros.nodes import cdr, messages
    from anfitsmc_ros.nodes.qos import ODOM_QOS
    from anfitsmc_ros.nodes.controller import ControllerNode
    from anfitsmc_ros.nodes.plant_sim import PlantSimNode
    config = REPO / 'config'
    # One context (and domain) per node, so neither reads what the other publishes.
    contexts = [rclpy.Context(), rclpy.Context()]
    for offset, context in enumerate(contexts):
        rclpy.init(args=['bench_node_parts'], context=context,
                   domain_id=args.domain_id + offset)
    plant_node = PlantSimNode(['plant_sim', '--ros-args', '--params-file',
                               str(config / 'vehicle.yaml'), '--params-file',
                               str(config / 'plant_sim.yaml')], context=contexts[0])
    controller = ControllerNode(['controller', '--ros-args', '--params-file',
                                 str(config / 'vehicle.yaml'), '--params-file',
                                 str(config / 'fly.yaml'), '--params-file',
                                 str(config / 'controller.yaml')],
                                context=contexts[1])
    n = args.calls
    print(f'per call, {n} calls (us): {"CPU":>8s} {"wall":>8s}; load average '
          f'{os.getloadavg()[0]:.1f}')

    print('plant_sim, per step:')
    plant = plant_node.plant
    inputs = plant_node._inputs.copy()
    _row('plant.step (RK4, 4 physics steps)', _timed(n, lambda: plant.step(
        inputs, plant_node.period_ns)))
    state = plant.state()
    _row('plant.state()', _timed(n, plant.state))
    _row('divergence check', _timed(n, lambda: plant_node._check_diverged(plant.t_ns, state)))
    _row('plant.disturbance() + motor_speeds_radps()', _timed(
        n, lambda: (plant.disturbance(), plant.motor_speeds_radps())))
    q = state.quaternion_wxyz
    _row('world_to_body (odometry twist)', _timed(n, lambda: world_to_body(
        q, state.velocity_mps)))
    body = world_to_body(q, state.velocity_mps)
    _row('odometry encode (cdr)', _timed(n, lambda: plant_node._odom_cdr.encode(
        state.position_m, q, body, state.body_rates_radps, 4_000_000)))
    odometry = plant_node._odom_cdr.encode(state.position_m, q, body, state.body_rates_radps,
                                           4_000_000)
    _row('one publish, no reader', _timed(n, lambda: plant_node._odom_pub.publish(odometry)))
    _row('_publish_state (4 publishes, no reader)', _timed(
        n, lambda: plant_node._publish_state(plant.t_ns, state)))
    wrench = cdr.VectorPairEncoder(messages.BODY_FRAME).encode(
        [0.0, 0.0, 9.0, 0.0, 0.0, 0.0], 0)
    plant_node._awaiting_ns = 0

    def on_command() -> None:
        plant_node._answer = None
        plant_node._on_command(wrench)
    _row('cmd_wrench callback (decode, checks)', _timed(n, on_command))

    print('controller, per odometry:')
    scenario = load_scenario(scenario_path('paper'))
    controller._trajectory = scenario.trajectory
    encoder = cdr.OdometryEncoder(messages.WORLD_FRAME, messages.BODY_FRAME)
    step = [0]

    def odometry_bytes() -> bytes:
        step[0] += 1
        return encoder.encode(state.position_m, q, body, state.body_rates_radps,
                              step[0] * 4_000_000)
    data = odometry_bytes()
    _row('decode (cdr)', _timed(n, lambda: cdr.odometry_with_frames_from_cdr(data)))
    _, frame, child, decoded = cdr.odometry_with_frames_from_cdr(data)
    reference = scenario.trajectory.sample(1.0)
    _row('reference sample', _timed(n, lambda: scenario.trajectory.sample(1.0)))
    law = controller._controller
    _row('control law update (anfitsmc)', _timed(n, lambda: law.update(
        1.0, decoded, reference, 0.004)))
    command = law.update(1.0, decoded, reference, 0.004)
    _row('internals pack', _timed(n, lambda: pack(1.0, reference, command)))
    _row('node clock now()', _timed(n, lambda: controller.get_clock().now().nanoseconds))
    gate_step = [0]

    def admit() -> None:
        gate_step[0] += 1
        controller._gate.admit(gate_step[0] * 4_000_000, decoded, frame, child,
                               time.monotonic(), gate_step[0] * 4_000_000)
    _row('odometry gate', _timed(n, admit))
    _row('odometry callback (3 publishes, no reader)', _timed(
        n, lambda: controller._on_odometry(odometry_bytes())))

    print('per service period / per wait:')
    for node in (plant_node, controller):
        executor = SingleThreadedExecutor(context=node.context)    # make_executor's kind
        executor.add_node(node)
        _row(f'executor turn, {node.get_name()}', _timed(
            max(n // 4, 1), lambda: executor.spin_once(timeout_sec=0.0)))
        executor.remove_node(node)
    # A topic nobody publishes: the wait finds nothing and returns at its timeout.
    subscription = plant_node.create_subscription(Odometry, 'bench/nothing', lambda _: None,
                                                  ODOM_QOS, raw=True)
    for slack_ns, text in ((50_000, '50 us timer slack (Linux)'), (1000, '1 us timer slack')):
        _row(f'zero-timeout wait, {text}', _zero_wait(n, slack_ns, plant_node, subscription))
    controller.destroy_node()
    plant_node.destroy_node()
    for context in contexts:
        rclpy.shutdown(context=context)
    return 0


if __name__ == '__main__':
    sys.exit(main())
