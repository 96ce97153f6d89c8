# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Thin rclpy nodes: each translates messages to and from the ROS-free core (anfitsmc_ros.core)."""

from __future__ import annotations

import math
import sys
from typing import TYPE_CHECKING, Any, Callable

from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.nodes.ros_args import ros_arguments

if TYPE_CHECKING:
    from anfitsmc_ros.core.vehicle import VehicleParams

#: Exit status of a node given a bad parameter (or scenario or vehicle file).
EXIT_BAD_PARAMETER = 2


def float_range(low: float, high: float) -> list:
    """Build a ParameterDescriptor's ``floating_point_range``: ``low`` to ``high``, any step."""
    from rcl_interfaces.msg import FloatingPointRange
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


def integer_range(low: int, high: int) -> list:
    """Build the ``integer_range`` of a ParameterDescriptor: ``low`` to ``high`` in steps of 1."""
    from rcl_interfaces.msg import IntegerRange
    return [IntegerRange(from_value=low, to_value=high, step=1)]


def plain_value(value: Any) -> Any:
    """Convert a parameter value to str / bool / int / float / list of floats.

    rclpy gives array.array for double-array parameters; the core wants plain values.
    """
    if isinstance(value, (str, bool, int, float)) or value is None:
        return value
    return [float(v) for v in value]


def declare_vehicle_parameters(parameters: Any) -> None:
    """Declare ``vehicle.<field>`` read-only, defaults from the package's config/vehicle.yaml.

    One parameter per field of :class:`~anfitsmc_ros.core.vehicle.VehicleParams`, same name.
    ``parameters`` is the node's :class:`~anfitsmc_ros.nodes.params.NodeParameters`: each
    value is checked for its type as it is declared.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    from anfitsmc_ros.core.vehicle import load_vehicle
    for key, value in load_vehicle().to_mapping().items():
        parameters.declare(f'vehicle.{key}', value, ParameterDescriptor(
            description=f'vehicle parameter vehicle.{key} (config/vehicle.yaml)',
            read_only=True))


def vehicle_from_parameters(node: Any) -> VehicleParams:
    """Read the vehicle of the ``vehicle.<field>`` parameters, validated.

    A ConfigError names the key.
    """
    from anfitsmc_ros.core.vehicle import VEHICLE_KEYS, VehicleParams
    return VehicleParams.from_mapping(
        {key: plain_value(node.get_parameter(f'vehicle.{key}').value) for key in VEHICLE_KEYS},
        'parameter vehicle')


def wait_for_acks(publishers: list, timeout_s: float) -> bool:
    """Wait until every subscriber of every publisher acknowledged everything (reliable QoS).

    Waits at most ``timeout_s`` in all; returns whether all were.
    """
    import time

    from rclpy.duration import Duration
    deadline = time.monotonic() + timeout_s
    done = True
    for publisher in publishers:
        remaining = max(deadline - time.monotonic(), 0.0)
        done = publisher.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))) and done
    return done


#: Options that ask a node for its help instead of starting it (before ``--ros-args``).
HELP_OPTIONS = ('-h', '--help')


def help_requested(args: list[str] | None = None) -> bool:
    """Tell whether the node's own options (those before ``--ros-args``) ask for help."""
    argv = list(sys.argv if args is None else args)[1:]
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    return any(option in HELP_OPTIONS for option in argv)


def node_help(name: str, description: str, parameters: list[tuple[str, str]] = ()) -> str:
    """Build the ``--help`` text of a node: usage, what it is, its parameters if listed.

    ``description`` is the node module's docstring (its first paragraph is used);
    ``parameters`` are (name, description) pairs.
    """
    import textwrap
    summary = ' '.join((description or '').strip().split('\n\n')[0].split())
    files = (f'Parameters: config/{name}.yaml holds the defaults; a --params-file section '
             f"'/**/{name}:' (or '/**:') applies in any namespace, and -p NAME:=VALUE on this "
             'command line wins over every file.')
    lines = [f'usage: {name} [--ros-args [--params-file FILE] [-p NAME:=VALUE] '
             '[-r __ns:=/NAMESPACE] ...]', '', textwrap.fill(summary, 79), '',
             textwrap.fill(files, 79)]
    if parameters:
        lines += ['', 'parameters:']
        lines += [textwrap.fill(f'{key}: {text}', 79, initial_indent='  ',
                                subsequent_indent='      ') for key, text in parameters]
    return '\n'.join(lines) + '\n'


#: The loggers of the ROS client library and middleware beneath the nodes: a plain
#: ``--log-level debug`` leaves them at info (their wait-set lines, hundreds a second, would
#: bury the package's own), unless the command line names them (``--log-level rcl:=debug``).
MIDDLEWARE_LOGGERS = ('rcl', 'rclpy', 'rmw_fastrtps_cpp', 'rmw_fastrtps_shared_cpp',
                      'rmw_cyclonedds_cpp', 'rmw_dds_common')
_BELOW_INFO = ('debug',)


def quiet_middleware(argv: list[str]) -> list[str]:
    """Return ``argv`` with ``--log-level <logger>:=info`` added for every middleware logger.

    Only when ``--ros-args`` sets the default level below info (``--log-level debug``) and
    that logger is not given a level of its own.
    """
    ros_args = ros_arguments(argv)
    rules = [rule.rpartition(':=') for rule in ros_args.log_levels]
    named = {logger for logger, _, _ in rules if logger}
    below_info = any(not logger and level.lower() in _BELOW_INFO for logger, _, level in rules)
    if not below_info:
        return list(argv)
    extra = []
    for logger in MIDDLEWARE_LOGGERS:
        if logger not in named:
            extra += ['--log-level', f'{logger}:=info']
    return [*argv, *([] if ros_args.ends_inside else ['--ros-args']), *extra]


#: Timer slack (ns) of a node's threads: how late the kernel may end a timed wait to batch
#: wake-ups. Linux's default, 50 us, made every zero-timeout wait of the executor sleep ~90 us
#: and every real-time period end up to 50 us late (docs/NODES.md#benchmark).
TIMER_SLACK_NS = 1000
_PR_SET_TIMERSLACK = 29


def precise_wakeups(slack_ns: int = TIMER_SLACK_NS) -> bool:
    """Set this thread's timer slack to ``slack_ns``; return whether the system took it.

    Threads started afterwards (the middleware's, once rclpy is initialised) inherit it; a
    system without prctl (not Linux) keeps its own and the node runs as before.
    """
    import ctypes
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return False
    return prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(slack_ns), 0, 0, 0) == 0


def run_node(name: str, make_node: Callable[[], Any],
             run: Callable[[Any], int | None] | None = None, args: list[str] | None = None, *,
             bad_parameter: tuple[type[Exception], ...] = (ConfigError,),
             signal_handler_options=None,
             help_parameters: list[tuple[str, str]] = ()) -> int:
    """Run the body of a node's ``main()``: init rclpy, build the node, run it, always clean up.

    ``make_node()`` builds the node (its constructor reads and checks the parameters);
    ``-h`` / ``--help`` among the node's own options prints :func:`node_help` (with
    ``help_parameters``, (name, description) pairs) and returns 0 without starting rclpy.
    The process's timed waits are made precise first (:func:`precise_wakeups`).
    ``run(node)`` runs it and may return an exit status (default:
    spin it with :func:`make_executor` until the context shuts down). Exit status: what ``run``
    returned, or 0, also on Ctrl-C (KeyboardInterrupt) and when the context is shut down from
    outside (ExternalShutdownException); :data:`EXIT_BAD_PARAMETER` after printing one line
    ``<name>: invalid parameter: <error>`` on stderr when the param files or ``-p`` values are
    malformed (checked by :func:`~anfitsmc_ros.nodes.params.preflight` before rclpy reads
    them), when rclpy refuses them, or when building or running raises one of
    ``bad_parameter``, a ParameterError, a GainError or an rclpy ParameterException. Then the
    node is destroyed and rclpy shut down.
    """
    if help_requested(args):
        # Help only: no rclpy, no node. The node module's docstring says what it is for.
        module = sys.modules.get(getattr(make_node, '__module__', ''), None)
        sys.stdout.write(node_help(name, getattr(module, '__doc__', '') or '',
                                   help_parameters))
        return 0
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    from anfitsmc_ros.core.controllers import GainError
    from anfitsmc_ros.core.entry import skip_final_collection
    from anfitsmc_ros.nodes.params import ParameterError, preflight

    skip_final_collection()

    def refuse(err: Exception) -> int:
        # One line, whatever the error's text: fly and users read the first line of stderr.
        text = ' '.join(str(err).split())
        print(f'{name}: invalid parameter: {text}', file=sys.stderr)
        return EXIT_BAD_PARAMETER

    precise_wakeups()       # before rclpy starts the middleware's threads
    try:
        argv = sys.argv if args is None else args
        preflight(argv)
        rclpy.init(args=quiet_middleware(argv), signal_handler_options=signal_handler_options)
    except (ParameterError, RuntimeError) as err:      # RCLError is a RuntimeError
        return refuse(err)
    node = None
    code = 0
    try:
        node = make_node()
        code = (run or _spin)(node) or 0
    except (ParameterError, GainError, ParameterException, *bad_parameter) as err:
        code = refuse(err)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError as err:
        if not shut_down_under_us(err):
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def shut_down_under_us(err: RuntimeError, context=None) -> bool:
    """Tell whether ``err`` is rclpy noticing its context was shut down (a signal), not a fault.

    rclpy's SIGINT handler shuts the context down and then raises KeyboardInterrupt, but the
    interrupt can land in a finalizer, where Python ignores it: the executor then meets the
    invalid context and raises RCLError (a RuntimeError) instead. That is the stop asked for.
    """
    import rclpy
    return not (rclpy.ok() if context is None else context.ok())


def _spin(node) -> None:
    executor = make_executor()
    executor.add_node(node)
    executor.spin()


def make_executor():
    """Make the executor every node of the package spins with: rclpy's SingleThreadedExecutor.

    (rclpy.experimental's EventsExecutor dispatches faster but, in these wheels, neither
    receives transient-local data reliably nor stops on SIGINT/SIGTERM, so it is not used.)
    """
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()


class HotPath:
    """Waits on the per-step subscriptions directly; the rest of the node via the executor.

    rclpy's executor rebuilds its wait set from every entity of the node (parameter services,
    timers, event handlers, ...) on each wake-up: a few hundred microseconds of Python per
    message, more than the control law. A lockstep step needs one message per node, so those
    subscriptions are waited on in a wait set of their own (what ``rclpy.wait_for_message``
    does) and their callbacks run at once; the executor still serves everything else (reference,
    parameters, timers, /clock) every ``service_period_s``.

    ``batch_s`` > 0: after a wake-up that handled messages, sleep that long before the next
    wait, so one wake-up takes what several steps sent (a node off the control path: the
    recorder); its callbacks must then take what is queued behind the first message.

    Idle (no hot subscription yet, or no hot message for ``IDLE_AFTER_S``), :meth:`spin`
    waits in the executor alone, for up to ``IDLE_WAIT_S``: it wakes on what is ready (a
    timer, a service request, and the hot subscriptions too, which are the node's), instead of
    polling every service period. The first hot message makes it hot again.
    """

    #: No hot message for this long (s) and the node is idle.
    IDLE_AFTER_S = 1.0
    #: The longest an idle wait lasts (s): how late a stop flag set by a Python signal handler
    #: (which runs once the wait returns) is seen.
    IDLE_WAIT_S = 0.25

    #: How often (s) the executor serves the rest of a hot node. Each turn costs ~0.13-0.17 ms
    #: of CPU (its wait set rebuilt from every entity) and more of wall time; a lockstep step
    #: at 4x real time is 1 ms (docs/NODES.md#benchmark).
    SERVICE_PERIOD_S = 0.05

    def __init__(self, node, executor, service_period_s: float = SERVICE_PERIOD_S, clock=None,
                 batch_s: float = 0.0):
        import time

        from rclpy.impl.implementation_singleton import rclpy_implementation
        from rclpy.signals import SignalHandlerGuardCondition
        self._time = clock or time.monotonic
        self._sleep = time.sleep
        self._batch_s = batch_s
        self._impl = rclpy_implementation
        self._node = node
        self._executor = executor
        self._period_s = service_period_s
        self._next_service_s = 0.0
        self._subscriptions: list = []
        self._wait_set = None
        self._sigint = SignalHandlerGuardCondition(context=node.context)
        self._last_hot_s = -math.inf        # when a hot message was last handled

    def add(self, subscription) -> None:
        """Handle ``subscription`` on the hot path from now on."""
        callback = subscription.callback

        def noted(message) -> None:
            # Whoever takes it (this wait set, or the executor while idle), it makes us hot.
            self._last_hot_s = self._time()
            callback(message)
        subscription.callback = noted
        self._subscriptions.append(subscription)
        self._wait_set = None

    def idle(self) -> bool:
        """Tell whether there is no hot subscription, or no hot message for IDLE_AFTER_S."""
        return not self._subscriptions or \
            self._time() - self._last_hot_s > self.IDLE_AFTER_S

    def spin_once(self, timeout_s: float) -> int:
        """Wait at most ``timeout_s`` for hot messages and handle them; return how many.

        The executor's work is handled too when it is due.
        """
        now = self._time()
        if now >= self._next_service_s:
            self._next_service_s = now + self._period_s
            self._executor.spin_once(timeout_sec=0.0)
            timeout_s = min(timeout_s, self._period_s)
        else:
            timeout_s = min(timeout_s, self._next_service_s - now)
        if not self._subscriptions:
            self._executor.spin_once(timeout_sec=max(timeout_s, 0.0))
            return 0
        if self._wait_set is None:
            self._wait_set = self._impl.WaitSet(len(self._subscriptions), 1, 0, 0, 0, 0,
                                                self._node.context.handle)
        wait_set = self._wait_set
        wait_set.clear_entities()
        for subscription in self._subscriptions:
            wait_set.add_subscription(subscription.handle)
        wait_set.add_guard_condition(self._sigint.handle)
        wait_set.wait(max(int(timeout_s * 1e9), 0))
        ready = wait_set.get_ready_entities('subscription')
        handled = 0
        for subscription in self._subscriptions:
            if subscription.handle.pointer in ready:
                taken = subscription.handle.take_message(subscription.msg_type,
                                                         subscription.raw)
                if taken is not None:
                    subscription.callback(taken[0])
                    handled += 1
        return handled

    def spin(self, stop=lambda: False) -> None:
        """Until the context shuts down or ``stop()`` is true."""
        context = self._node.context
        was_idle = None
        while context.ok() and not stop():
            idle = self.idle()
            if idle != was_idle:
                self._node.get_logger().debug('idle: waiting on events' if idle else
                                              'hot: serving the node every '
                                              f'{self._period_s:g} s')
                was_idle = idle
            if idle:
                self._executor.spin_once(timeout_sec=self.IDLE_WAIT_S)
            elif self.spin_once(self._period_s) and self._batch_s > 0.0:
                self._sleep(self._batch_s)
