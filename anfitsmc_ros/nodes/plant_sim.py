# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The ``plant_sim`` node: the simulated vehicle, and the clock of a simulated flight.

It publishes the plant's odometry (through the scenario's sensing model) and integrates each
command, in lockstep or in real time; its rules, events and exit codes: docs/NODES.md.
"""
from __future__ import annotations

import bisect
import math
import signal
import sys
import time
from typing import Any, Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64MultiArray

from anfitsmc_ros.bag import MOTOR_FAULTS_LAYOUT, MOTOR_FAULTS_TOPIC
from anfitsmc_ros.core import events
from anfitsmc_ros.core.events import emit_event
from anfitsmc_ros.core.entry import freeze_heap
from anfitsmc_ros.core.frames import world_to_body
from anfitsmc_ros.core.metrics import state_diverged
from anfitsmc_ros.core.plant import make_plant
from anfitsmc_ros.core.scenario import load_scenario, scenario_path
from anfitsmc_ros.core.schedules import MotorFault, motor_effectiveness_at, stuck_speeds_at
from anfitsmc_ros.core.sensing import OdometryModel
from anfitsmc_ros.core.warm import compile_kernels
from anfitsmc_ros.core.timebase import NS_PER_S, ns_to_s
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.nodes import (
    HotPath, cdr, declare_vehicle_parameters, float_range, integer_range, make_executor,
    messages, run_node, shut_down_under_us, vehicle_from_parameters, wait_for_acks)
from anfitsmc_ros.nodes.params import NodeParameters
from anfitsmc_ros.nodes.qos import CLOCK_QOS, COMMAND_QOS, DIAGNOSTICS_QOS, ODOM_QOS, \
    PLANT_DATA_QOS, no_events_publisher, no_events_subscription

EXIT_NO_PEERS = 3
#: Exit status of a flight stopped before its end, as a shell reports the signal (128 + n).
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM


def latency_stats(latencies_s: list[float]) -> dict:
    """p50 / p99 / max of latencies in milliseconds (NaN when there are none)."""
    if not latencies_s:
        return {'latency_p50_ms': math.nan, 'latency_p99_ms': math.nan,
                'latency_max_ms': math.nan}
    ms = np.asarray(latencies_s) * 1e3
    return {'latency_p50_ms': float(np.percentile(ms, 50)),
            'latency_p99_ms': float(np.percentile(ms, 99)), 'latency_max_ms': float(ms.max())}


class MotorFaultTruth:
    """The plant's rotor faults as a step function of time, for ``plant/motor_faults``.

    Evaluated once per switch with the plant's own schedule functions (so the values are those
    the plant integrates, ``core.schedules``), then looked up per step: no compiled call, and
    no allocation of the fault records, on the lockstep's path.
    """

    def __init__(self, faults: Sequence[MotorFault]) -> None:
        self._switches_s = sorted({t for f in faults for t in (f.start_s, f.end_s)
                                   if math.isfinite(t)})
        # Before the first switch every motor is healthy; from each switch on (a fault acts
        # on [start, end)) its value there holds until the next.
        self._rows = [np.array([1.0] * 4 + [math.nan] * 4)] + [
            np.array(motor_effectiveness_at(faults, t)
                     + [math.nan if v is None else v for v in stuck_speeds_at(faults, t)])
            for t in self._switches_s]

    def at(self, t_s: float) -> np.ndarray:
        """Effectiveness (4) then stuck speed (4, NaN: free) of motors 1..4 at ``t_s``."""
        return self._rows[bisect.bisect_right(self._switches_s, t_s)]


class PlantSimNode(Node):
    """Steps ``core.plant`` one control period per command (lockstep) or per period (real time).

    Parameters
    ----------
    argv
        The node's command line (default ``sys.argv``): its ``-p`` overrides win over the
        param files (:class:`~anfitsmc_ros.nodes.params.NodeParameters`).
    **node_options
        Passed to rclpy's Node (``context=`` for a node in a test process).
    """

    def __init__(self, argv: list[str] | None = None, **node_options: Any) -> None:
        super().__init__('plant_sim', **node_options)
        self._params = NodeParameters(self, argv)
        self._declare_parameters()
        self._params.finish()
        self._params.log_start()
        get = lambda name: self.get_parameter(name).value  # noqa: E731
        self._scenario_file = scenario_path(get('scenario'))
        self.scenario = load_scenario(self._scenario_file)
        self._vehicle = vehicle_from_parameters(self)
        self.plant = make_plant(self.scenario, self._vehicle)
        #: The scenario's sensing model, one sample per published odometry (core.sensing).
        self._odometry = OdometryModel(self.scenario.sensing)
        # The compiled plant before the first step: in lockstep the controller waits for the
        # next odometry, and a compilation (a minute, once after a source change) must not be
        # in that wait.
        compile_kernels(('plant',), self.get_logger().warning)
        self.lockstep = bool(get('lockstep'))
        self._command_timeout_s = float(get('command_timeout_s'))
        self._wait_for = int(get('wait_for_subscribers'))
        self._start_timeout_s = float(get('start_timeout_s'))
        self._settle_s = float(get('settle_s'))
        self._progress_period_s = float(get('progress_period_s'))
        self._diagnostics_period_s = float(get('diagnostics_period_s'))
        self.period_ns = self.scenario.control_period_ns
        self.steps = int(round(self.scenario.duration_s * NS_PER_S)) // self.period_ns

        # Per-step topics: no QoS event handlers (see qos.no_events_publisher).
        events = no_events_publisher
        self._odom_pub = self.create_publisher(Odometry, 'odom', ODOM_QOS,
                                               event_callbacks=events())
        self._clock_pub = self.create_publisher(ClockMsg, '/clock', CLOCK_QOS,
                                                event_callbacks=events())
        self._disturbance_pub = self.create_publisher(AccelStamped, 'plant/disturbance',
                                                      PLANT_DATA_QOS, event_callbacks=events())
        self._motors_pub = self.create_publisher(Float64MultiArray, 'plant/motor_speeds',
                                                 PLANT_DATA_QOS, event_callbacks=events())
        self._faults_pub = self.create_publisher(Float64MultiArray, MOTOR_FAULTS_TOPIC,
                                                 PLANT_DATA_QOS, event_callbacks=events())
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                                      DIAGNOSTICS_QOS)
        self.command_subscription = self.create_subscription(
            WrenchStamped, 'cmd_wrench', self._on_command, COMMAND_QOS, raw=True,
            event_callbacks=no_events_subscription())
        self._odom_cdr = cdr.OdometryEncoder(messages.WORLD_FRAME, messages.BODY_FRAME)
        # The linear part acts in the world frame (docs/NODES.md#topics).
        self._disturbance_cdr = cdr.VectorPairEncoder(messages.WORLD_FRAME)
        self._motors_cdr = cdr.Float64ArrayEncoder([('motor_speeds_radps', 4, 4)])
        # The truth the fault observer's estimate is drawn against (docs/FAULTS.md).
        self._faults_cdr = cdr.Float64ArrayEncoder(
            [(name, size, size) for name, size in MOTOR_FAULTS_LAYOUT])
        self._fault_truth = MotorFaultTruth(self.scenario.motor_faults)
        self._faults_row = np.zeros(sum(size for _, size in MOTOR_FAULTS_LAYOUT))
        self._faults_sent: np.ndarray | None = None

        hover_n = self._vehicle.mass_kg * self._vehicle.gravity_mps2
        #: Held when no command has come yet: hover thrust, no torque.
        self._inputs = np.array([hover_n, 0.0, 0.0, 0.0])
        self._awaiting_ns: int | None = None      # stamp of the odometry being answered
        self._answer: np.ndarray | None = None    # the command answering it
        self._published_wall: dict[int, float] = {}
        self.counts = dict(steps=0, commands=0, late_commands=0, stale_commands=0,
                           rejected_commands=0, missed_periods=0, overruns=0)
        self.latencies_s: list[float] = []
        self._last_diagnostics = 0.0
        self._last_progress = 0.0
        self.wall_s = 0.0
        self.diverged = False
        self.get_logger().info(
            f'scenario {self.scenario.name!r} ({self._scenario_file.name}): '
            f'{self.scenario.duration_s:g} s, {self.steps} control periods of '
            f'{ns_to_s(self.period_ns) * 1e3:g} ms, '
            f'{"lockstep" if self.lockstep else "real time"}')

    def _declare_parameters(self) -> None:
        declare = self._params.declare
        declare('scenario', '', ParameterDescriptor(
            description="scenario file, or a name in config/scenarios ('' = paper)",
            read_only=True))
        declare('lockstep', True, ParameterDescriptor(
            description='true: wait for the command of each step (deterministic, as fast as '
            'possible); false: free-run on the wall clock at real-time factor 1', read_only=True))
        declare('command_timeout_s', 1.0, ParameterDescriptor(
            description='lockstep: longest wait for the command of a step (s, wall clock); '
            'then the previous command is held and the step counted late',
            floating_point_range=float_range(0.001, 600.0)))
        declare('wait_for_subscribers', 1, ParameterDescriptor(
            description='number of odom subscribers (controller, recorder, ...) to wait for '
            'before t_0', integer_range=integer_range(0, 100),
            read_only=True))
        declare('start_timeout_s', 60.0, ParameterDescriptor(
            description='give up (exit 3) when the subscribers are not there after this (s)',
            floating_point_range=float_range(0.1, 3600.0), read_only=True))
        declare('settle_s', 0.5, ParameterDescriptor(
            description='wait after the subscribers appear, so every other endpoint pair of '
            'the flight is matched too before t_0 (s)',
            floating_point_range=float_range(0.0, 60.0), read_only=True))
        declare('progress_period_s', 1.0, ParameterDescriptor(
            description='period of the progress lines on stdout (s, wall clock)',
            floating_point_range=float_range(0.01, 3600.0)))
        declare('diagnostics_period_s', 1.0, ParameterDescriptor(
            description='period of the /diagnostics status (s, wall clock)',
            floating_point_range=float_range(0.01, 3600.0)))
        declare_vehicle_parameters(self._params)

    # -------------------------------------------------------------------------- commands
    def _on_command(self, data: bytes) -> None:
        try:
            t_ns, inputs = cdr.wrench_inputs_from_cdr(data)
        except ValueError:      # not little-endian CDR: let rclpy decode it
            msg = deserialize_message(data, WrenchStamped)
            t_ns, inputs = messages.time_ns(msg.header.stamp), messages.wrench_to_inputs(msg)
        if not np.all(np.isfinite(inputs)):
            self.counts['rejected_commands'] += 1
            return
        if self.lockstep:
            if t_ns != self._awaiting_ns or self._answer is not None:
                self.counts['stale_commands'] += 1     # late answer to a step already taken
                return
            self._answer = inputs
            return
        sent = self._published_wall.pop(t_ns, None)
        if sent is None:
            self.counts['stale_commands'] += 1
            return
        self.latencies_s.append(time.monotonic() - sent)
        if t_ns == self._awaiting_ns:
            self._answer = inputs
        self._inputs = inputs

    # ------------------------------------------------------------------------ publishing
    def _publish_state(self, t_ns: int, true_state: VehicleState) -> None:
        # Serialized directly (nodes/cdr.py): /clock first, so nodes on sim time are at t_k
        # when the odometry of t_k arrives; then what the controller waits for.
        self._clock_pub.publish(cdr.clock_to_cdr(t_ns))
        state = self._odometry.measure(true_state)
        q = state.quaternion_wxyz
        velocity_body = world_to_body(q, state.velocity_mps)
        self._odom_pub.publish(self._odom_cdr.encode(state.position_m, q, velocity_body,
                                                     state.body_rates_radps, t_ns))
        self._disturbance_pub.publish(self._disturbance_cdr.encode(self.plant.disturbance(),
                                                                   t_ns))
        self._motors_pub.publish(self._motors_cdr.encode(self.plant.motor_speeds_radps()))
        # The truth changes only at a fault's switch: sent at the first step and at each change,
        # not with every step's messages (bag.MotorFaultTruth.held_at gives it per step).
        t_s = ns_to_s(t_ns)
        faults = self._fault_truth.at(t_s)
        if faults is not self._faults_sent:
            self._faults_sent = faults
            self._faults_row[0] = t_s
            self._faults_row[1:] = faults
            self._faults_pub.publish(self._faults_cdr.encode(self._faults_row))

    def summary(self) -> dict:
        """Counters and (real time) latency figures of the flight so far."""
        out = {'scenario': self.scenario.name,
               'mode': 'lockstep' if self.lockstep else 'real_time',
               't_s': ns_to_s(self.plant.t_ns), 'duration_s': self.scenario.duration_s,
               'wall_s': self.wall_s, 'diverged': self.diverged, **self.counts}
        if self.wall_s > 0:
            out['real_time_factor'] = ns_to_s(self.plant.t_ns) / self.wall_s
        if not self.lockstep:
            out.update(latency_stats(self.latencies_s))
            out['missed_share'] = self.counts['missed_periods'] / max(self.counts['steps'], 1)
        return out

    def publish_diagnostics(self, final: bool = False, interrupted: bool = False) -> None:
        """Publish the ``/diagnostics`` summary: WARN naming late, rejected or missed commands.

        ``interrupted``: the flight was stopped before its end (WARN, with the time reached).
        """
        summary = self.summary()
        problems = [f'{summary[k]} {k.replace("_", " ")}' for k in
                    ('late_commands', 'rejected_commands', 'missed_periods') if summary[k]]
        if interrupted:
            problems.insert(0, f'interrupted at t = {summary["t_s"]:.3f} s')
        level = messages.LEVEL_WARN if problems else messages.LEVEL_OK
        message = ('finished' if final else 'running') + (': ' + ', '.join(problems)
                                                          if problems else '')
        # Named by the fully qualified name: /diagnostics is one topic for every namespace, and
        # the controller of this namespace reads "finished" as the normal end of the flight.
        status = messages.diagnostic_status(f'{self.get_fully_qualified_name()}: plant_sim',
                                            level, message, summary,
                                            hardware_id=self.scenario.name)
        array = DiagnosticArray()
        # The node clock (sim time on use_sim_time), as every node of a flight stamps.
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        self._diagnostics_pub.publish(array)

    def _periodic(self, wall: float, t_ns: int) -> None:
        if wall - self._last_progress >= self._progress_period_s:
            self._last_progress = wall
            emit_event(events.PROGRESS, {'t_s': ns_to_s(t_ns),
                                         'duration_s': self.scenario.duration_s})
        if wall - self._last_diagnostics >= self._diagnostics_period_s:
            self._last_diagnostics = wall
            self.publish_diagnostics()

    def wait_for_delivery(self, timeout_s: float) -> bool:
        """Until every subscriber acknowledged everything published (reliable QoS)."""
        done = wait_for_acks((self._clock_pub, self._odom_pub, self._disturbance_pub,
                              self._motors_pub, self._faults_pub, self._diagnostics_pub),
                             timeout_s)
        if not done:
            self.get_logger().warn(f'not every message was acknowledged within {timeout_s:g} s')
        return done

    # ---------------------------------------------------------------------------- loops
    def wait_for_peers(self, executor: SingleThreadedExecutor) -> bool:
        """Spin until ``wait_for_subscribers`` nodes subscribe to odom; False on timeout."""
        deadline = time.monotonic() + self._start_timeout_s
        while self.count_subscribers('odom') < self._wait_for or \
                (self.lockstep and self._wait_for > 0 and self.count_publishers('cmd_wrench') < 1):
            if time.monotonic() > deadline:
                self.get_logger().error(
                    f'after {self._start_timeout_s:g} s: {self.count_subscribers("odom")} of '
                    f'{self._wait_for} odom subscribers, {self.count_publishers("cmd_wrench")} '
                    'cmd_wrench publishers; is the controller running and has it a reference?')
                return False
            executor.spin_once(timeout_sec=0.02)
        settle_until = time.monotonic() + self._settle_s
        while time.monotonic() < settle_until:
            executor.spin_once(timeout_sec=0.02)
        return True

    def run_lockstep(self, hot: HotPath) -> None:
        """Fly the scenario step by step, each step waiting for its command.

        As ``core.batch``: odometry at t_0 .. t_N (N = duration / period); the answer to t_N is
        awaited (so every node has it) but not integrated. A diverged state ends the flight
        before it is published, as the batch simulator stops there.
        """
        start = time.monotonic()
        plant = self.plant
        for k in range(self.steps + 1):
            t_ns = k * self.period_ns
            state = plant.state()       # read once a step: the check and the odometry share it
            if self._check_diverged(t_ns, state):
                break
            self._awaiting_ns, self._answer = t_ns, None
            self._publish_state(t_ns, state)
            deadline = time.monotonic() + self._command_timeout_s
            while self._answer is None:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    self.counts['late_commands'] += 1
                    if self.counts['late_commands'] <= 10:
                        self.get_logger().warn(f'no command for t = {ns_to_s(t_ns):.3f} s within '
                                               f'{self._command_timeout_s:g} s; holding the '
                                               'previous one')
                    break
                hot.spin_once(remaining)
            if self._answer is not None:
                self._inputs = self._answer
                self.counts['commands'] += 1
            if k < self.steps:
                plant.step(self._inputs, self.period_ns)
                self.counts['steps'] += 1
            wall = time.monotonic()
            self.wall_s = wall - start
            self._periodic(wall, plant.t_ns)
        self._awaiting_ns = None

    def _check_diverged(self, t_ns: int, state: VehicleState) -> bool:
        if self.diverged or not state_diverged(state,
                                               self.scenario.trajectory.sample(ns_to_s(t_ns))):
            return self.diverged
        self.diverged = True
        self.get_logger().error(f'the flight diverged at t = {ns_to_s(t_ns):.3f} s (state '
                                'non-finite, > 50 m from the reference or tilted past 90 deg); '
                                'ending it')
        return True

    def run_real_time(self, hot: HotPath) -> None:
        """Fly the scenario on the steady clock; the newest command is applied at each period."""
        period_s = ns_to_s(self.period_ns)
        plant = self.plant
        start = time.monotonic()
        for k in range(self.steps + 1):
            t_ns = k * self.period_ns
            due = start + k * period_s
            if k > 0:
                if self._answer is None:
                    self.counts['missed_periods'] += 1
                plant.step(self._inputs, self.period_ns)
                self.counts['steps'] += 1
            state = plant.state()
            if self._check_diverged(t_ns, state):
                break
            now = time.monotonic()
            if now > due + period_s:
                self.counts['overruns'] += 1          # this loop itself is a period late
            self._awaiting_ns, self._answer = t_ns, None
            # Late answers still count for latency, up to 10 periods late.
            self._published_wall.pop(t_ns - 10 * self.period_ns, None)
            self._published_wall[t_ns] = time.monotonic()
            self._publish_state(t_ns, state)
            if k == self.steps:
                break
            next_due = due + period_s
            while True:
                remaining = next_due - time.monotonic()
                if remaining <= 0.0:
                    break
                hot.spin_once(remaining)
            wall = time.monotonic()
            self.wall_s = wall - start
            self._periodic(wall, t_ns)
        # Commands answering the last odometry may still be in flight: take them for latency.
        drain_until = time.monotonic() + 0.1
        while time.monotonic() < drain_until:
            hot.spin_once(0.01)
        self.counts['commands'] = len(self.latencies_s)
        self.wall_s = time.monotonic() - start


def _fly(node: PlantSimNode) -> int:
    """Wait for the peers, fly the scenario, report and deliver; the exit status."""
    executor = make_executor()
    executor.add_node(node)
    if not node.wait_for_peers(executor):
        return EXIT_NO_PEERS
    freeze_heap()       # the kernels' objects out of the collector's reach before t_0
    hot = HotPath(node, executor)
    hot.add(node.command_subscription)
    code = 0
    try:
        if node.lockstep:
            node.run_lockstep(hot)
        else:
            node.run_real_time(hot)
    except KeyboardInterrupt:
        code = EXIT_INTERRUPTED
    except ExternalShutdownException:
        code = EXIT_TERMINATED
    except RuntimeError as err:
        # A signal shuts the context down under a waiting loop: rclpy then raises RCLError
        # about the invalid context. Any other RuntimeError is a fault.
        if not shut_down_under_us(err, node.context):
            raise
        code = EXIT_TERMINATED
    if code == 0 and not node.context.ok():
        code = EXIT_TERMINATED      # the loops end quietly when the context is shut down
    if node.context.ok():       # after a signal rclpy may have shut the context down
        node.publish_diagnostics(final=True, interrupted=bool(code))
    summary = node.summary()
    if code:
        summary['interrupted'] = True
        node.get_logger().warn(
            f'interrupted at t = {summary["t_s"]:.3f} s of {summary["duration_s"]:g} s: '
            'the flight is not whole')
    # Strict JSON: a figure with nothing to measure (no latency without answers) is null.
    emit_event(events.SUMMARY, summary)
    node.get_logger().info(('interrupted: ' if code else 'finished: ') + ', '.join(
        f'{k} = {v:.4g}' if isinstance(v, float) else f'{k} = {v}'
        for k, v in summary.items()))
    if code == 0:
        # A lagging recorder still holds unacknowledged samples: deliver them before exiting.
        node.wait_for_delivery(timeout_s=10.0)
    return code


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run anfitsmc_ros plant_sim``: fly the scenario once, then exit."""
    return run_node('plant_sim', lambda: PlantSimNode(args), _fly, args)


if __name__ == '__main__':
    sys.exit(main())
