# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The ``mavlink_bridge`` node: commands to the autopilot, its telemetry back as ``odom``.

A thin translator around ``anfitsmc_ros.mavlink.link.MavlinkLink``, which holds every MAVLink
rule: ``cmd_wrench`` + ``cmd_attitude`` in, one setpoint out; telemetry in, ``odom`` (and in
lockstep ``/clock``) out; Trigger services on a node of their own; ``bridge/state``,
``/diagnostics`` and JSON events for ``fly``. Topics, services, stamps, lockstep and hand-back:
docs/HARDWARE.md, section 5 "The bridge"; the parameters: :mod:`.mavlink_bridge_params`.
"""
from __future__ import annotations

import sys
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import QuaternionStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from std_srvs.srv import Trigger

from anfitsmc_ros.core import events
from anfitsmc_ros.core.config import (ConfigError, config_dir, flatten, get_choice,
                                      load_param_file, unflatten)
from anfitsmc_ros.core.events import emit_event
from anfitsmc_ros.core.timebase import NS_PER_S
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle
from anfitsmc_ros.mavlink import companion
from anfitsmc_ros.mavlink.config import LinkConfig
from anfitsmc_ros.mavlink.link import MavlinkLink
from rosgraph_msgs.msg import Clock as ClockMsg

from anfitsmc_ros.nodes import (EXIT_BAD_PARAMETER, cdr, help_requested,
                                make_executor, messages, node_help, shut_down_under_us)
from anfitsmc_ros.nodes.mavlink_bridge_params import PARAMETERS, parameter_descriptor
from anfitsmc_ros.nodes.params import NodeParameters, ParameterError, preflight
from anfitsmc_ros.nodes.qos import CLOCK_QOS, COMMAND_QOS, DIAGNOSTICS_QOS, ODOM_QOS

NODE_NAME = 'mavlink_bridge'
EXIT_NO_LINK = 3
STAMP_SOURCES = ('offboard', 'ros')
#: Before the offboard mode is accepted, odom stamps start this far below zero (s) and count up;
#: a longer wait holds them just below 0 (1 ns apart), so they keep increasing through the
#: switch to flight time and a bag's time axis stays readable.
PRE_FLIGHT_OFFSET_S = 10.0
_PRE_FLIGHT_LATEST_NS = -1_000_000
#: Real time: a telemetry gap longer than this many telemetry periods counts as late.
LATE_PERIODS = 1.5
STATE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


class MavlinkBridgeNode(Node):
    """Subscribes the controller's commands, drives the link, publishes odometry and health."""

    def __init__(self, argv: list[str] | None = None) -> None:
        super().__init__(NODE_NAME)
        defaults_file = config_dir() / 'mavlink_bridge.yaml'
        defaults = flatten(load_param_file(defaults_file, NODE_NAME))
        unknown = set(defaults) - {entry[0] for entry in PARAMETERS}
        if unknown:
            raise ConfigError(defaults_file, sorted(unknown)[0], 'is not a bridge parameter')
        # NodeParameters: the node's own -p wins over the files in any namespace, and every
        # value is checked against its descriptor before the link sees it.
        declared = NodeParameters(self, argv)
        for entry in PARAMETERS:
            if entry[0] not in defaults:
                raise ConfigError(defaults_file, entry[0], 'is missing')
            declared.declare(entry[0], defaults[entry[0]], parameter_descriptor(*entry))
        declared.finish()
        declared.log_start()
        params = unflatten({entry[0]: self._plain(self.get_parameter(entry[0]).value)
                            for entry in PARAMETERS})
        vehicle = load_vehicle(params['vehicle_file'] or None)
        self.stamp_source = get_choice(params, 'stamp_source', 'parameter', STAMP_SOURCES)
        # offboard_on_start is the node's to apply: only once enough nodes listen to odom (the
        # controller, and the recorder when one runs), so a recorded flight is whole from t = 0.
        self._offboard_pending = bool(params['offboard_on_start'])
        # An offboard request is out (on start or by the service) and not yet given up on.
        self._flight_wanted = False
        self._wait_for_subscribers = int(params['wait_for_subscribers'])
        config = LinkConfig.from_params({**params, 'offboard_on_start': False},
                                        vehicle.mass_kg, vehicle.gravity_mps2, 'parameter')
        self._weight = (vehicle.mass_kg, vehicle.gravity_mps2)
        self._pairer = companion.CommandPairer(config.setpoint.mode != 'actuator')
        self._flight_epoch_ns: int | None = None
        self._start_ns = time.monotonic_ns()
        self._last_stamp_ns = None
        self.lockstep = bool(params['lockstep'])
        self._stamps = companion.LockstepStamps(config.telemetry_rate_hz) if self.lockstep \
            else None
        self._sim_s = 0.0               # lockstep: the newest telemetry's sim time (s)
        self._answered_us: int | None = None     # lockstep: the last telemetry stamp answered
        self._late = {'telemetry_late': 0, 'telemetry_missed': 0, 'telemetry_repeated': 0,
                      'commands_dropped': 0}
        self._telemetry_period_s = 1.0 / config.telemetry_rate_hz
        self._last_telemetry_s: float | None = None
        self._odom_pub = self.create_publisher(Odometry, 'odom', ODOM_QOS)
        self._clock_pub = self.create_publisher(ClockMsg, '/clock', CLOCK_QOS) \
            if self.lockstep else None
        self._state_pub = self.create_publisher(String, 'bridge/state', STATE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)
        # Lockstep: every clock of the link (heartbeats, retries, stream, failsafes) is sim time.
        link_clock = (lambda: self._sim_s) if self.lockstep else time.monotonic
        self.link = MavlinkLink(config, on_state=self._on_state, on_event=self._on_event,
                                clock=link_clock, real_time=not self.lockstep)
        #: real time: when each odom stamp was published (monotonic s), for the answer's delay
        self._published_s: dict[int, float] = {}
        self._published_lock = threading.Lock()
        self.create_subscription(WrenchStamped, 'cmd_wrench', self._on_wrench, COMMAND_QOS)
        self.create_subscription(QuaternionStamped, 'cmd_attitude', self._on_attitude,
                                 COMMAND_QOS)
        # The services wait for the autopilot's answer, so they live on a second node with
        # an executor of its own: a pending ACK never delays a setpoint.
        self.service_node = rclpy.create_node(f'{self.get_name()}_services',
                                              namespace=self.get_namespace())
        for name, handler in (('arm', self._srv_arm), ('disarm', self._srv_disarm),
                              ('start_offboard', self._srv_offboard), ('land', self._srv_land),
                              ('hold', self._srv_hold)):
            self.service_node.create_service(Trigger, f'{self.get_name()}/{name}', handler)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._state = ''
        self.create_timer(params['diagnostics_period_s'], self._publish_diagnostics, clock=steady)
        self.create_timer(0.05, self._publish_state, clock=steady)
        self.link.open()
        self.get_logger().info(f'{config.setpoint.mode} mode on {config.connection}, '
                               f'stamps {self.stamp_source}; waiting for the autopilot heartbeat')

    @staticmethod
    def _plain(value):
        plain = isinstance(value, (list, tuple)) or hasattr(value, 'tolist')
        return list(value) if plain else value

    # --- telemetry -------------------------------------------------------------------------

    def _stamp_ns(self) -> int:
        if self.stamp_source == 'ros':
            return self.get_clock().now().nanoseconds
        now_ns = time.monotonic_ns()
        if self._flight_epoch_ns is None and self.link.offboard.active:
            self._flight_epoch_ns = now_ns
            self.get_logger().info('offboard mode accepted: flight time 0')
            emit_event(events.OFFBOARD, {'vehicle_mode': self.link.vehicle_mode})
        if self._flight_epoch_ns is None:
            return min(now_ns - self._start_ns - int(PRE_FLIGHT_OFFSET_S * NS_PER_S),
                       _PRE_FLIGHT_LATEST_NS)
        return now_ns - self._flight_epoch_ns

    def _on_state(self, state: VehicleState) -> None:
        if not self.context.ok():
            return                      # shutting down: the link thread outlives the context
        if self.lockstep:
            self._on_lockstep_state(state, self.link.telemetry.stamp_us)
            return
        now_s = time.monotonic()
        if self._last_telemetry_s is not None:
            gap_periods = (now_s - self._last_telemetry_s) / self._telemetry_period_s
            if gap_periods > LATE_PERIODS:
                self._late['telemetry_late'] += 1
                self._late['telemetry_missed'] += max(int(round(gap_periods)) - 1, 0)
        self._last_telemetry_s = now_s
        stamp_ns = self._stamp_ns()
        if self._last_stamp_ns is not None and stamp_ns <= self._last_stamp_ns:
            stamp_ns = self._last_stamp_ns + 1
        self._last_stamp_ns = stamp_ns
        with self._published_lock:      # the link thread writes, the executor's reads
            self._published_s[stamp_ns] = now_s
            if len(self._published_s) > companion.PAIRING_WINDOW:
                del self._published_s[next(iter(self._published_s))]      # the oldest
        self._odom_pub.publish(messages.state_to_odometry(state, stamp_ns))

    def _on_lockstep_state(self, state: VehicleState, stamp_us: int) -> None:
        """One telemetry sample in lockstep (the link thread): answer, repeat or start."""
        self._sim_s = stamp_us * 1e-6
        kind, flight_ns = self._stamps.update(stamp_us, self.link.offboard.active)
        if kind == companion.REPEAT:
            # A re-sent step: the same setpoint again if there is one (never a second
            # controller update); in flight without one, the controller's answer is on its
            # way; before flight, the stream may just have been wanted.
            self._late['telemetry_repeated'] += 1
            if stamp_us == self._answered_us:
                self.link.resend_setpoint()
                return
            if flight_ns is not None:
                return
        if kind == companion.STALE:
            return
        if flight_ns is None:
            # Streamed only once the flight is wanted (the controller listens): the stream
            # before the mode switch then lasts stream_before_mode_s of sim time.
            if self.link.offboard.wanted:
                thrust_n, torque_nm, attitude = companion.preflight_command(state, *self._weight)
                if self.link.submit(thrust_n, torque_nm, attitude, time_us=stamp_us):
                    self._answered_us = stamp_us
            return
        if self._flight_epoch_ns is None:
            self._flight_epoch_ns = flight_ns
            self.get_logger().info('offboard mode accepted: flight time 0 (lockstep)')
            emit_event(events.OFFBOARD, {'vehicle_mode': self.link.vehicle_mode})
        # As plant_sim does: /clock first, so the controller's clock has reached the stamp.
        self._clock_pub.publish(cdr.clock_to_cdr(flight_ns))
        self._odom_pub.publish(messages.state_to_odometry(state, flight_ns))

    def _on_event(self, level: str, text: str) -> None:
        # rclpy fixes one severity per call site: one call per level.
        if level == 'error':
            self.get_logger().error(text)
        elif level == 'warn':
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    # --- commands --------------------------------------------------------------------------

    def _on_wrench(self, msg: WrenchStamped) -> None:
        self._collect(messages.time_ns(msg.header.stamp), 0, messages.wrench_to_inputs(msg))

    def _on_attitude(self, msg: QuaternionStamped) -> None:
        q = msg.quaternion
        self._collect(messages.time_ns(msg.header.stamp), 1, [q.w, q.x, q.y, q.z])

    def _collect(self, stamp_ns: int, slot: int, value) -> None:
        command = self._pairer.add(stamp_ns, slot, value)
        self._late['commands_dropped'] = self._pairer.dropped
        if command is None:
            return
        inputs, attitude = command
        if not self.lockstep:
            with self._published_lock:
                published_s = self._published_s.pop(stamp_ns, None)
            if published_s is not None:
                self.link.answered(time.monotonic() - published_s)
            self.link.submit(inputs[0], inputs[1:4], attitude)
            return
        if self._stamps.epoch_us is None:
            return      # not a flight stamp
        stamp_us = self._stamps.stamp_us(stamp_ns)
        if stamp_us == self._answered_us:
            return      # a repeated answer: the vehicle has it (or gets it re-sent)
        if self.link.submit(inputs[0], inputs[1:4], attitude, time_us=stamp_us):
            self._answered_us = stamp_us

    # --- services --------------------------------------------------------------------------

    def _answer(self, response, request, wait_s: float):
        request.wait(wait_s)
        response.success = request.accepted
        response.message = request.text or f'{request.label}: no answer within {wait_s:g} s'
        return response

    def _command_wait_s(self) -> float:
        cfg = self.link.config
        return cfg.command_timeout_s * (cfg.command_retries + 1) + 0.5

    def _srv_arm(self, _request, response):
        return self._answer(response, self.link.arm(True), self._command_wait_s())

    def _srv_disarm(self, _request, response):
        return self._answer(response, self.link.arm(False), self._command_wait_s())

    def _srv_land(self, _request, response):
        return self._answer(response, self.link.land(), self._command_wait_s())

    def _srv_hold(self, _request, response):
        return self._answer(response, self.link.hold(), self._command_wait_s())

    def _srv_offboard(self, _request, response):
        cfg = self.link.config
        self._flight_wanted = True
        self.link.start_offboard()
        wait_s = cfg.mode_attempts * (cfg.stream_before_mode_s + self._command_wait_s()) + 2.0
        self.link.offboard.done.wait(wait_s)
        response.success = self.link.offboard.active
        response.message = self.link.offboard.text or (
            f'no offboard mode within {wait_s:g} s (stream running '
            f'{self.link.stream_duration_s():.1f} s; is the controller publishing?)')
        return response

    # --- health ----------------------------------------------------------------------------

    def _publish_state(self) -> None:
        if self._offboard_pending and \
                self._odom_pub.get_subscription_count() >= self._wait_for_subscribers:
            self._offboard_pending = False
            self._flight_wanted = True
            self.link.start_offboard()
            self.get_logger().info(
                'offboard_on_start: offboard mode wanted once the stream has run')
        if self._flight_wanted:
            gave_up = self._gave_up()
            if gave_up is not None:
                # Once per request: whoever waits on the flight (fly) stops waiting now.
                self._flight_wanted = False
                emit_event(events.GAVE_UP, {'state': gave_up[0], 'reason': gave_up[1]})
        state = self.link.state_name()
        if state != self._state:
            self._state = state
            self._state_pub.publish(String(data=state))

    def _gave_up(self) -> tuple[str, str] | None:
        """(state, reason) when the wanted flight cannot happen or go on; None while it can.

        The mode refused past its attempts (or not to be asked for), signed traffic failing
        our key, the autopilot's heartbeat lost (before control: nothing to fly with; after
        it: control is gone), the stale-setpoint failsafe, or a hand-back (stale telemetry,
        not keeping up).
        """
        if self.link.offboard.gave_up:
            return 'offboard_refused', self.link.offboard.text
        status = self.link.status()
        state = status['state']
        if state == 'signing_mismatch':
            return state, ('the autopilot signs its MAVLink frames with another key than '
                           'signing.key_file: no verified heartbeat')
        if state in ('link_lost', 'failsafe', 'handed_back'):
            return state, status['last_error'] or state
        return None

    def _publish_diagnostics(self) -> None:
        status = {**self.link.status(), **self._late, 'lockstep': self.lockstep}
        state = status['state']
        if state in ('link_lost', 'failsafe', 'handed_back', 'waiting_heartbeat',
                     'signing_mismatch'):
            level = messages.LEVEL_ERROR if state != 'waiting_heartbeat' else messages.LEVEL_WARN
        elif any(status[key] for key in ('commands_refused', 'rejected_unsigned', 'bad_crc',
                                         'bad_signature', 'foreign_datagrams')):
            level = messages.LEVEL_WARN
        else:
            level = messages.LEVEL_OK
        message = state if not status['last_error'] else f'{state}: {status["last_error"]}'
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [messages.diagnostic_status(
            f'{self.get_fully_qualified_name()}: link', level, message, status,
            hardware_id=self.link.config.connection)]
        self._diag_pub.publish(array)

    def destroy_node(self) -> None:
        """Close the link before the nodes go: no setpoint leaves after the node is gone."""
        self.link.close()
        self.service_node.destroy_node()
        super().destroy_node()


def _spin_quietly(executor) -> None:
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError as err:
        if not shut_down_under_us(err):
            raise


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run anfitsmc_ros mavlink_bridge`` (``--help``: the parameters)."""
    if help_requested(args):
        sys.stdout.write(node_help(NODE_NAME, __doc__, [(name, text)
                                                        for name, _, _, text in PARAMETERS]))
        return 0
    try:
        preflight(sys.argv if args is None else args)
        rclpy.init(args=args)
    except (ParameterError, RuntimeError) as err:      # RCLError is a RuntimeError
        print(f'{NODE_NAME}: invalid parameter: {" ".join(str(err).split())}', file=sys.stderr)
        return EXIT_BAD_PARAMETER
    node = executor = service_executor = service_thread = None
    code = 0
    try:
        node = MavlinkBridgeNode(args)
        service_executor = SingleThreadedExecutor()
        service_executor.add_node(node.service_node)
        service_thread = threading.Thread(target=_spin_quietly, args=(service_executor,),
                                          daemon=True)
        service_thread.start()
        executor = make_executor()
        executor.add_node(node)
        executor.spin()
    except (ConfigError, InvalidParameterValueException, ParameterError) as err:
        print(f'{NODE_NAME}: invalid parameter: {" ".join(str(err).split())}', file=sys.stderr)
        code = EXIT_BAD_PARAMETER
    except ConnectionError as err:
        print(f'{NODE_NAME}: {err}', file=sys.stderr)
        code = EXIT_NO_LINK
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError as err:
        if not shut_down_under_us(err):
            raise
    finally:
        # Order matters: first nothing may publish any more (the link thread), then every
        # executor stops and joins its threads, and only then the nodes go. Destroying a node
        # an executor still holds aborts or crashes the process at exit.
        if node is not None:
            node.link.close()
        for spinner in (service_executor, executor):
            if spinner is not None:
                spinner.shutdown(timeout_sec=2.0)
        if service_thread is not None:
            service_thread.join(timeout=2.0)
        if node is not None:
            node.destroy_node()
            # one JSON line for fly (and anyone scripting a flight): the link's final counters
            emit_event(events.SUMMARY, {**node.link.status(), **node._late})
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
