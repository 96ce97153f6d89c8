# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The ``controller`` node: odometry + reference in, thrust/torque and attitude commands out.

Every valid odometry message is answered by one ``cmd_wrench``, one ``cmd_attitude`` and one
``controller/internals`` with the odometry's stamp; which odometry is answered is the pure
``core.gate.OdometryGate``. The node translates messages and reports (docs/NODES.md).
"""
from __future__ import annotations

import math
import signal
import struct
import sys
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import QuaternionStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSPolicyKind, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from anfitsmc_ros.core import gate
from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.controllers import fault
from anfitsmc_ros.core.controllers import (GainError, InputRefused, make_controller,
                                           restarted_states, validate_gains)
from anfitsmc_ros.core.entry import freeze_heap
from anfitsmc_ros.core.warm import compile_kernels
from anfitsmc_ros.core.internals import INTERNALS_LAYOUT, INTERNALS_SLICES, pack
from anfitsmc_ros.core.reference import PiecewiseTrajectory
from anfitsmc_ros.core.timebase import control_period_ns, ns_to_s
from anfitsmc_ros.nodes import (HotPath, cdr, make_executor, messages, run_node,
                                vehicle_from_parameters, wait_for_acks)
from anfitsmc_ros.nodes.controller_params import declare_controller_parameters, \
    gains_from_parameters, restart_text
from anfitsmc_ros.nodes.kernels import KernelLoad
from anfitsmc_ros.nodes.params import NodeParameters
from anfitsmc_ros.nodes.qos import COMMAND_QOS, DIAGNOSTICS_QOS, INTERNALS_QOS, ODOM_QOS, \
    REFERENCE_QOS, no_events_publisher


#: A warning of one kind (a stable key, not its text) is logged at most once per this (s).
WARN_REPEAT_S = 5.0
#: Mean |body yaw rate| over a diagnostics period above which yaw is reported lost (rad/s):
#: ten times the largest yaw rate the shipped references command (0.5 rad/s, the waypoints'
#: turn), a quarter of the spin a stuck rotor causes (20-30 rad/s).
SPIN_WARN_RADPS = 5.0
#: /clock as rclpy's own TimeSource reads it: the newest sample only.
_CLOCK_PROBE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class ControllerNode(Node):
    """Runs one control law (``controller_type``) on each odometry message.

    Parameters
    ----------
    argv
        The node's command line (default ``sys.argv``): its ``-p`` overrides win over the
        param files (:class:`~anfitsmc_ros.nodes.params.NodeParameters`).
    **node_options
        Passed to rclpy's Node (``context=`` for a node in a test process).
    """

    def __init__(self, argv: list[str] | None = None, **node_options: Any) -> None:
        super().__init__('controller', **node_options)
        self._params = NodeParameters(self, argv)
        self._gain_names = declare_controller_parameters(self._params)
        self._period_ns = control_period_ns(self.get_parameter('control_rate_hz').value)
        self._gate = gate.OdometryGate(
            self._period_ns, self.get_parameter('odom_timeout_s').value,
            self.get_parameter('odom_future_tolerance_s').value,
            self.get_parameter('quaternion_norm_tolerance').value)
        self._counts = dict(reference_rejected=0, commands_published=0, law_restarts=0,
                            gain_changes=0, qos_incompatible=0, updates_saturated=0, updates=0)
        self._qos_problem = ''          # the last incompatible QoS an endpoint offered
        dt_s = ns_to_s(self._period_ns)
        self._dt_s = dt_s
        # Start-up check: GainError / ConfigError propagate to main(), which exits non-zero.
        self._vehicle = vehicle_from_parameters(self)
        self._kind, self._gains = gains_from_parameters(self, self._gain_names, {})
        # The compiled law, and the law built on it, before the first odometry (in lockstep
        # the plant waits for the answer, and a load or compilation must not be in it), on a
        # thread: the parameter services answer meanwhile; odometry is taken once they are in.
        self._controller = None
        self.kernels = KernelLoad(('controller',), (self._kind,), self.get_logger().warning,
                                  then=self._build_first_controller)

        # Per-step topics: no QoS event handlers (see qos.no_events_publisher).
        self._wrench_pub = self.create_publisher(WrenchStamped, 'cmd_wrench', COMMAND_QOS,
                                                 event_callbacks=no_events_publisher())
        self._attitude_pub = self.create_publisher(QuaternionStamped, 'cmd_attitude',
                                                   COMMAND_QOS,
                                                   event_callbacks=no_events_publisher())
        self._internals_pub = self.create_publisher(Float64MultiArray, 'controller/internals',
                                                    INTERNALS_QOS,
                                                    event_callbacks=no_events_publisher())
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                                      DIAGNOSTICS_QOS)
        # Raw: a long reference is measured and refused before it is decoded (envelope).
        self.create_subscription(MultiDOFJointTrajectory, 'reference', self._on_reference,
                                 REFERENCE_QOS, raw=True,
                                 event_callbacks=self._qos_events('reference'))
        # The end of a simulated flight: the final status of the plant_sim of this namespace.
        namespace = self.get_namespace().rstrip('/')
        self._plant_status_name = f'{namespace}/plant_sim: plant_sim'
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 DIAGNOSTICS_QOS,
                                 event_callbacks=self._qos_events('/diagnostics'))
        # On sim time the node clock follows /clock through the executor, up to a service
        # period late; a stamp that looks ahead of it is checked against the newest /clock.
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._clock_probe = self.create_subscription(
            ClockMsg, '/clock', self._on_clock, _CLOCK_PROBE_QOS, raw=True) \
            if self._sim_time else None
        self._probe_ns = 0
        # The odometry subscription is created once a valid reference is in: a plant waiting
        # for its odometry subscriber then knows the controller can answer from the first step.
        self._odom_sub = None
        self._readiness_timer = None
        self._waits_said: set[str] = set()
        #: Set by main(): the odometry subscription is waited on there, not in the executor.
        self.hot_path: HotPath | None = None
        self._trajectory: PiecewiseTrajectory | None = None

        # Sum of |body yaw rate| and updates since the last /diagnostics, and the last mean.
        self._spin_sum_radps, self._spin_updates, self._spin_radps = 0.0, 0, math.nan
        self._last_command = None          # (wrench values, attitude) answering gate.last_ns
        self._wrench_cdr = cdr.VectorPairEncoder(messages.BODY_FRAME)
        self._attitude_cdr = cdr.QuaternionEncoder(messages.WORLD_FRAME)
        self._internals_cdr = cdr.Float64ArrayEncoder(
            [(name, size, size) for name, size in INTERNALS_LAYOUT])
        self._last_internals = None
        # The rotor fault observer's last (decision, motor), logged once per change.
        self._fault_seen = (fault.NOMINAL, 0)
        self._reference_problem = ''
        self._warned: dict[str, list] = {}    # warning key -> [steady time logged, suppressed]
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.get_parameter('diagnostics_period_s').value,
                          self._publish_diagnostics, clock=steady)
        self.create_timer(max(self._gate.odom_timeout_s / 5.0, 0.005), self._watchdog,
                          clock=steady)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Added last, so it runs first: the node never sees a value of the wrong type or range.
        self._params.finish()
        self._params.log_start()
        self.get_logger().info(f'{self._kind} at {1.0 / dt_s:g} Hz, waiting for a reference')

    def _build_first_controller(self) -> None:
        # On the load's thread; a gain change waits for it (_on_set_parameters).
        self._controller = make_controller(self._kind, self._vehicle, self._gains, self._dt_s)
        freeze_heap()       # before the first odometry: no full collection in flight

    # ------------------------------------------------------------------------ parameters
    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in parameters}
        gain_changes = {k: v for k, v in changes.items()
                        if k == 'controller_type' or k in self._gain_names}
        if gain_changes and not self.kernels.wait():    # a law to change needs the first one
            return SetParametersResult(successful=False, reason=self.kernels.state())
        if gain_changes:
            try:
                kind, gains = gains_from_parameters(self, self._gain_names, gain_changes)
                used_now = validate_gains(self._kind, self._gains)
                used_next = validate_gains(kind, gains)
                if kind != self._kind:      # its update, announced if not in the cache
                    compile_kernels(('controller',), self.get_logger().warning, laws=(kind,))
                controller = make_controller(kind, self._vehicle, gains, self._dt_s) \
                    if (kind, used_next) != (self._kind, used_now) else None
            except (GainError, ValueError) as err:
                self.get_logger().warn(f'parameter change refused: {err}')
                return SetParametersResult(successful=False, reason=str(err))
            # Only a value the active law uses reaches it: a `ros2 param load` of a dump, or a
            # gain of another law, leaves it be. Another law starts afresh; the same law goes
            # on bumpless, restarting only what the changed gains' rules name.
            if controller is not None:
                changed = ', '.join(sorted(gain_changes))
                if kind == self._kind:
                    restart = restarted_states(kind, used_now, used_next)
                    controller.carry_over(self._controller, restart)
                    self._counts['gain_changes'] += 1
                    self.get_logger().info(f'gains changed ({changed}); {kind} goes on, ' + (
                        restart_text(restart) if restart else 'every state carried over'))
                else:
                    self._counts['law_restarts'] += 1
                    self.get_logger().info(f'gains changed ({changed}); {kind} started')
                self._controller = controller
            self._kind, self._gains = kind, gains
        if 'odom_timeout_s' in changes:
            self._gate.odom_timeout_s = float(changes['odom_timeout_s'])
        if 'quaternion_norm_tolerance' in changes:
            self._gate.norm_tolerance = float(changes['quaternion_norm_tolerance'])
        if 'odom_future_tolerance_s' in changes:
            self._gate.future_tolerance_s = float(changes['odom_future_tolerance_s'])
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------------- reference
    def _on_reference(self, data: bytes) -> None:
        try:
            times_ns, samples = messages.trajectory_cdr_to_knots(data)
            trajectory = PiecewiseTrajectory([ns_to_s(int(t)) for t in times_ns], samples)
        except ValueError as err:
            self._counts['reference_rejected'] += 1
            self._reference_problem = f'reference rejected: {err}'
            self.get_logger().error(f'{self._reference_problem}; keeping the previous reference'
                                    if self._trajectory else self._reference_problem)
            return
        self._trajectory = trajectory
        first_s, last_s = ns_to_s(int(times_ns[0])), ns_to_s(int(times_ns[-1]))
        self.get_logger().info(f'reference with {len(samples)} knots, {first_s:g} s to '
                               f'{last_s:g} s')
        self._subscribe_odometry()

    def _subscribe_odometry(self) -> None:
        """Take odometry once there are a reference, the kernels and the internals readers."""
        if self._odom_sub is not None:
            return
        wanted = self.get_parameter('internals_subscribers').value
        waits = [] if self.kernels.ready else \
            [f'{self.kernels.state()}: odometry is taken once they are in']
        if self._internals_pub.get_subscription_count() < wanted:
            waits.append(f'waiting for {wanted} controller/internals subscriber(s)')
        if waits:
            for text in waits:
                if text not in self._waits_said:        # each wait said once
                    self._waits_said.add(text)
                    self.get_logger().info(text)
            if self._readiness_timer is None:
                self._readiness_timer = self.create_timer(
                    0.05, self._subscribe_odometry, clock=Clock(clock_type=ClockType.STEADY_TIME))
            return
        if self._readiness_timer is not None:
            self.destroy_timer(self._readiness_timer)
            self._readiness_timer = None
        # Raw: the bytes are decoded by cdr.odometry_from_cdr, no message object per step.
        self._odom_sub = self.create_subscription(
            Odometry, 'odom', self._on_odometry, ODOM_QOS, raw=True,
            event_callbacks=self._qos_events('odom'))
        if self.hot_path is not None:
            self.hot_path.add(self._odom_sub)

    # -------------------------------------------------------------------------- odometry
    def _qos_events(self, topic: str) -> SubscriptionEventCallbacks:
        """Report an endpoint of ``topic`` whose QoS or type cannot match ours (log, diagnostics).

        Events are waited on by the executor only (every service period), never per step.
        """
        def incompatible(info, what: str) -> None:
            self._counts['qos_incompatible'] += 1
            self._qos_problem = (f'{topic}: a publisher offers {what} incompatible with this '
                                 f'subscription ({info.total_count} so far); its messages are '
                                 'not received (QoS in docs/NODES.md)')
            self.get_logger().error(self._qos_problem)

        def policy(info) -> None:
            kind = QoSPolicyKind(info.last_policy_kind).name
            incompatible(info, f'a QoS ({kind} policy)')
        return SubscriptionEventCallbacks(
            incompatible_qos=policy,
            incompatible_type=lambda info: incompatible(info, 'another message type'),
            use_default_callbacks=False)

    def _on_odometry(self, data: bytes) -> None:
        if self._controller is None and not self.kernels.wait():
            return      # not subscribed before the law is in; a direct call waits for it
        now = time.monotonic()
        try:
            t_ns, frame_id, child_frame_id, state = cdr.odometry_with_frames_from_cdr(data)
        except ValueError:      # not little-endian CDR: let rclpy decode it
            msg = deserialize_message(data, Odometry)
            t_ns, state = messages.time_ns(msg.header.stamp), messages.odometry_to_state(msg)
            frame_id, child_frame_id = msg.header.frame_id, msg.child_frame_id
        verdict = self._gate.admit(
            t_ns, state, frame_id, child_frame_id, now, self.get_clock().now().nanoseconds,
            self._newest_clock_ns if self._clock_probe is not None else None)
        if verdict.action == gate.REPEAT:
            # The same state again (a re-sent message): the same answer, states untouched.
            self._send(t_ns, *self._last_command)
            return
        if verdict.action == gate.REFUSE:
            self._refused(verdict)
            return
        if verdict.new_flight:
            # Fresh integral, adaptive and filter states: nothing of the last flight carries.
            self._controller = make_controller(self._kind, self._vehicle, self._gains,
                                               self._dt_s)
            self._counts['law_restarts'] += 1
            self._last_command = None
            self.get_logger().warn(f'new flight: {verdict.new_flight}; {self._kind} restarted')
        t_s = ns_to_s(t_ns)
        reference = self._trajectory.sample(t_s)
        held_before = self._controller.steps_held
        try:
            command = self._controller.update(t_s, state, reference, verdict.dt_s)
        except InputRefused as err:     # states untouched
            self._refused(self._gate.refuse(
                'odometry_refused', f'odometry rejected by the control law: {err}', now))
            return
        inputs = command.inputs()
        if not (np.all(np.isfinite(inputs)) and np.all(np.isfinite(command.attitude_wxyz))):
            self._gate.counts['commands_nonfinite'] += 1
            self._refused(self._gate.refuse(
                'command_nonfinite', 'controller produced a non-finite command', now,
                odometry=False))
            return
        resumed = self._gate.answered(t_ns, now, verdict,
                                      self._controller.steps_held - held_before)
        if resumed:
            self.get_logger().info(f'valid odometry again after: {resumed}; commanding')
        if verdict.returned:
            self._warn('odometry_gap_returned', (
                f'odometry at {t_s:.9g} s continues the stream from before the gap: the '
                'sample that opened the gap is taken as odd'))
        # cmd_wrench first: the plant waits for it alone.
        self._last_command = ((0.0, 0.0, inputs[0], inputs[1], inputs[2], inputs[3]),
                              command.attitude_wxyz)
        self._send(t_ns, *self._last_command)
        internals = pack(t_s, reference, command)
        self._internals_pub.publish(self._internals_cdr.encode(internals))
        self._last_internals = internals
        self._counts['commands_published'] += 1
        self._counts['updates'] += 1
        self._spin_sum_radps += abs(float(state.body_rates_radps[2]))
        self._spin_updates += 1
        self._report_fault(internals)
        if np.any(internals[INTERNALS_SLICES['saturated']] > 0.5):
            self._counts['updates_saturated'] += 1

    def _fault_now(self, internals: np.ndarray) -> tuple[int, int, float]:
        """Return the observer's (decision, motor 1..4 or 0, estimated effectiveness) in a row."""
        decision = int(internals[INTERNALS_SLICES['fault_decision']][0])
        motor = int(internals[INTERNALS_SLICES['fault_motor']][0])
        estimates = internals[INTERNALS_SLICES['rotor_effectiveness']]
        return decision, motor, float(estimates[motor - 1]) if motor else 1.0

    def _report_fault(self, internals: np.ndarray) -> None:
        """Log a change of the rotor fault observer's decision, once per change."""
        decision, motor, estimate = self._fault_now(internals)
        if (decision, motor) == self._fault_seen:
            return
        self._fault_seen = (decision, motor)
        severity, text = fault.describe(decision, motor, estimate)
        logger = self.get_logger()
        if severity == 0:
            logger.info(f'rotor fault observer: {text} again; the law flies as before')
        elif severity == 1:
            logger.warn(f'rotor fault observer: {text}; its command is scaled')
        else:
            logger.error(f'rotor fault observer: {text}; {self._fault_strategy(decision)}')

    def _fault_strategy(self, decision: int) -> str:
        """Say what the allocation does about a lost or stuck rotor (docs/FAULTS.md)."""
        three_rotors = self._gains.get('allocation', {}).get('fault_three_rotor_flight', 0.0)
        if decision == fault.LOST and three_rotors:
            return ('it is flown at zero: yaw given up, the vehicle spins on the three rotors '
                    'left')
        return 'its command is scaled (floored), the law flies on'

    def _refused(self, verdict: gate.Verdict) -> None:
        """Log a refusal; hold (the command of the odometry it answers, that stamp) or stop."""
        self._warn(verdict.key, verdict.reason)
        if verdict.stop:
            self._report_stop(verdict.stop)
        elif verdict.hold_ns is not None and self._last_command is not None:
            self._send(verdict.hold_ns, *self._last_command)

    def _on_clock(self, data: bytes) -> None:
        if data[:4] == b'\x00\x01\x00\x00' and len(data) == 12:     # little-endian CDR
            sec, nanosec = struct.unpack_from('<iI', data, 4)
            t_ns = sec * 1_000_000_000 + nanosec
        else:
            t_ns = messages.time_ns(deserialize_message(data, ClockMsg).clock)
        if t_ns < self._probe_ns - int(self._gate.future_tolerance_s * 1e9):
            self._warn('clock_jumped_back', f'/clock jumped back from '
                       f'{ns_to_s(self._probe_ns):.9g} s to {ns_to_s(t_ns):.9g} s')
        # The latest, not the largest: one forged /clock must not open the future for good.
        self._probe_ns = t_ns

    def _newest_clock_ns(self) -> int:
        """Take the newest /clock waiting in the probe (now, not at the executor's turn)."""
        while True:
            taken = self._clock_probe.handle.take_message(ClockMsg, True)
            if taken is None:
                return self._probe_ns
            self._on_clock(taken[0])

    def _warn(self, key: str, text: str) -> None:
        """Log ``text`` unless a warning of kind ``key`` was logged less than WARN_REPEAT_S ago.

        Texts carry stamps, so the kind, not the text, is what repeats.
        """
        now = time.monotonic()
        last = self._warned.get(key)
        if last is not None and now - last[0] < WARN_REPEAT_S:
            last[1] += 1
            return
        suppressed = last[1] if last is not None else 0
        self._warned[key] = [now, 0]
        self.get_logger().warn(text + (f' ({suppressed} more like it in the last '
                                       f'{WARN_REPEAT_S:g} s not logged)' if suppressed else ''))

    def _send(self, t_ns: int, wrench_values, attitude_wxyz) -> None:
        """cmd_wrench (force x, y, z, torque x, y, z) and cmd_attitude stamped ``t_ns``."""
        self._wrench_pub.publish(self._wrench_cdr.encode(wrench_values, t_ns))
        self._attitude_pub.publish(self._attitude_cdr.encode(attitude_wxyz, t_ns))

    def _report_stop(self, text: str) -> None:
        if self._gate.flight_finished:
            self.get_logger().info(f'flight ended (plant_sim finished); not commanding: {text}')
        else:
            self.get_logger().error(f'stopped commanding: {text}')
        self._publish_diagnostics()

    def _watchdog(self) -> None:
        text = self._gate.watch(time.monotonic())
        if text:
            self._report_stop(text)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == self._plant_status_name and status.message.startswith('finished'):
                self._gate.flight_finished = True

    def wait_for_delivery(self, timeout_s: float) -> bool:
        """Until every subscriber acknowledged every command and internals vector."""
        return wait_for_acks((self._wrench_pub, self._attitude_pub, self._internals_pub),
                             timeout_s)

    # ----------------------------------------------------------------------- diagnostics
    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        level, message = self._gate.status(now)
        if self._trajectory is None:
            level, message = gate.WARN, 'waiting for a valid reference' + (
                f'; {self._reference_problem}' if self._reference_problem else '')
        elif self._reference_problem and level == gate.OK:
            level, message = gate.WARN, f'{message}; last problem: {self._reference_problem}'
        if not self.kernels.ready:      # no odometry is taken before the law's kernels are in
            level = gate.ERROR if self.kernels.error else max(level, gate.WARN)
            message = f'not commanding: {self.kernels.state()}; {message}'
        if self._qos_problem:
            # Messages are being lost to it: an error while nothing is commanded.
            level = max(level, gate.WARN if self._gate.last_wall_s is not None and
                        not self._gate.stopped else gate.ERROR)
            message = f'{message}; {self._qos_problem}'
        if self._spin_updates:      # else the last period's mean stands: nothing new was seen
            self._spin_radps = self._spin_sum_radps / self._spin_updates
            self._spin_sum_radps, self._spin_updates = 0.0, 0
        if level == gate.OK and not self._gate.stopped and \
                self._spin_radps > SPIN_WARN_RADPS:
            # Still commanding, but yaw is gone: what a stuck or lost rotor does to a vehicle.
            level = gate.WARN
            message = (f'commanding; yaw lost: spinning at {self._spin_radps:.1f} rad/s '
                       '(a stuck or failed rotor?)')
        fault_values = {}
        if self._last_internals is not None:
            decision, motor, estimate = self._fault_now(self._last_internals)
            severity, text = fault.describe(decision, motor, estimate)
            if severity:
                level = max(level, gate.WARN if severity == 1 else gate.ERROR)
                message = f'{message}; {text}'
                if severity == 2:
                    message = f'{message}; {self._fault_strategy(decision)}'
            fault_values = {'fault_decision': fault.DECISIONS[decision], 'fault_motor': motor,
                            'rotor_effectiveness': ','.join(f'{v:.3g}' for v in (
                                self._last_internals[INTERNALS_SLICES['rotor_effectiveness']]))}
        last_ns = self._gate.last_ns
        values = {'controller_type': self._kind,
                  'odom_age_s': self._gate.odometry_age_s(now),
                  'odom_timeout_s': self._gate.odom_timeout_s,
                  **self._gate.counts, **self._counts,
                  'last_stamp_s': ns_to_s(last_ns) if last_ns else 0.0}
        if self._counts['updates']:
            values['saturation_share'] = (self._counts['updates_saturated'] /
                                          self._counts['updates'])
        values.update(self._estimates_at_bounds())
        delay_s = self._controller.odometry_delay_s if self._controller is not None else 0.0
        values['odometry_delay_s'] = delay_s
        values['yaw_rate_abs_mean_radps'] = self._spin_radps
        values.update(fault_values)
        if delay_s > 0.0:
            # What the prediction's model misses: a lost motor shows up here first.
            bias = self._controller.prediction_bias
            values['prediction_bias_body_radps2'] = ','.join(f'{v:.4g}' for v in bias[:3])
            values['prediction_bias_world_mps2'] = ','.join(f'{v:.4g}' for v in bias[3:])
        status = messages.diagnostic_status(f'{self.get_fully_qualified_name()}: controller',
                                            int(level), message, values,
                                            hardware_id=self._kind)
        array = DiagnosticArray()
        # The node clock: sim time on use_sim_time, as every other node of a flight stamps.
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        self._diagnostics_pub.publish(array)
        self.get_logger().debug(f'diagnostics: level {int(level)}: {message}')

    def _estimates_at_bounds(self) -> dict:
        """How many k_hat / sigma_hat are at 0 or at their projection bound (adaptive law only)."""
        if self._last_internals is None or self._kind != 'anfitsmc':
            return {}
        law = self._gains['anfitsmc']
        out = {}
        for field, bound in (('k_hat', 'k_max'), ('sigma_hat', 'sigma_max')):
            values = self._last_internals[INTERNALS_SLICES[field]]
            upper = np.asarray(law[bound], dtype=float)
            at = np.isclose(values, upper, rtol=1e-9, atol=0.0) | (values <= 0.0)
            out[f'{field}_at_bound'] = ','.join(a for a, hit in
                                                zip(('x', 'y', 'z', 'roll', 'pitch', 'yaw'), at)
                                                if hit) or 'none'
        return out


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run anfitsmc_ros controller``."""
    # SIGINT / SIGTERM only set a flag, so the last commands and internals can still be
    # delivered (acknowledged) to a recorder before the context goes down.
    stopping = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stopping.append(True))

    def run(node: ControllerNode) -> int:
        executor = make_executor()
        executor.add_node(node)
        node.hot_path = HotPath(node, executor)
        node.hot_path.spin(stop=lambda: bool(stopping) or node.kernels.error is not None)
        if isinstance(node.kernels.error, (GainError, ConfigError)):
            raise node.kernels.error        # a law the parameters cannot build: exit 2, named
        if node.kernels.error is not None:
            node.get_logger().error(f'{node.kernels.state()}; exiting')
            return 1
        if node.get_parameter('internals_subscribers').value > 0:
            # A recorder is part of the flight: it gets the last steps before this node goes.
            # (Acknowledgements follow the writer's heartbeats: this takes up to ~3 s.)
            node.wait_for_delivery(timeout_s=5.0)
        return 0

    return run_node('controller', lambda: ControllerNode(args), run, args,
                    bad_parameter=(GainError, ConfigError),
                    signal_handler_options=SignalHandlerOptions.NO)


if __name__ == '__main__':
    sys.exit(main())
