# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``recorder``: every topic of a flight into a rosbag2 bag (MCAP storage), written with rosbags.

Raw CDR bytes with the receive time, a bag every rosbag2 reader opens, and a shutdown and
flushing that survive signals: docs/REPORTS.md section 2.
"""
from __future__ import annotations

import importlib
import signal
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import yaml
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.duration import Duration, Infinite
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from anfitsmc_ros.bag import (FLIGHT_INFO_FILE, FLIGHT_INFO_KEY, LOST_KEY, flush_writer,
                              make_flight_info, open_chunk_bytes, open_writer)
from anfitsmc_ros.core.events import RECORDING, emit_event
from anfitsmc_ros.core.entry import EXIT_FAILED, EXIT_OK, describe_os_error, freeze_heap
from anfitsmc_ros.nodes import HotPath, float_range, integer_range, run_node
from anfitsmc_ros.nodes.params import NodeParameters
from anfitsmc_ros.nodes.qos import TOPIC_TYPES, qos_for

#: The bridge's state topic: recorded when some node publishes it (its type is discovered).
OPTIONAL_TOPICS = ('bridge/state',)
#: Default ``topics`` parameter: every topic of a flight as ``name:type``, plus the optional ones.
DEFAULT_TOPICS = [f'{name}:{msgtype}' for name, msgtype in TOPIC_TYPES.items()] + list(
    OPTIONAL_TOPICS)
#: Messages taken from one subscription in one callback when several are queued: a recorder
#: that fell behind catches up without a wait-set round trip per message.
TAKE_BURST = 200
#: Recording, the recorder sleeps this long (s) after each wake-up that took messages, so one
#: wake-up takes the messages of several steps (a lockstep step sends seven within ~0.2 ms).
#: DDS acknowledges the samples as they arrive, so the publishers never wait on it.
BATCH_S = 0.005
#: How often (s) the executor serves the rest of the recorder while messages come: timers (the
#: flush policy, readiness, discovery), lost-sample events, parameter services.
SERVICE_PERIOD_S = 0.02


def parse_topic_spec(spec: str) -> tuple[str, str]:
    """``'odom:nav_msgs/msg/Odometry'`` -> ``('odom', 'nav_msgs/msg/Odometry')``.

    A spec without a type (``'bridge/state'``) gives an empty type: the recorder subscribes once
    a publisher of that topic appears and takes the type it announces.
    """
    name, _, msgtype = spec.strip().partition(':')
    name, msgtype = name.strip(), msgtype.strip()
    if not name:
        raise ValueError(f'topics: empty topic name in {spec!r}')
    if msgtype and msgtype.count('/') != 2:
        raise ValueError(f"topics: type of {name!r} must look like 'package/msg/Name', "
                         f'got {msgtype!r}')
    return name, msgtype


def message_class(msgtype: str):
    """Import the rclpy message class of ``'package/msg/Name'``."""
    package, kind, name = msgtype.split('/')
    try:
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ImportError, AttributeError) as err:
        raise ValueError(f'message type {msgtype!r} is not installed ({err})') from err


def offered_profile(profile: QoSProfile) -> QoSProfile:
    """``profile`` as a publisher actually offers it: the middleware's defaults filled in.

    A publisher created with liveliness SYSTEM_DEFAULT and zero (default) deadline, lifespan
    and lease duration offers AUTOMATIC and infinite ones: that is what DDS discovery reports
    and what rosbag2 records.
    """
    def resolved(duration: Duration) -> Duration:
        return Infinite if duration.nanoseconds == 0 else duration
    liveliness = profile.liveliness
    if liveliness == LivelinessPolicy.SYSTEM_DEFAULT:
        liveliness = LivelinessPolicy.AUTOMATIC
    return QoSProfile(
        history=profile.history, depth=profile.depth, reliability=profile.reliability,
        durability=profile.durability, deadline=resolved(profile.deadline),
        lifespan=resolved(profile.lifespan), liveliness=liveliness,
        liveliness_lease_duration=resolved(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def to_bag_qos(profile: QoSProfile) -> Qos:
    """Convert an offered rclpy profile to the rosbags Qos that rosbag2 would store for it.

    Durations are ``rmw_time_t`` seconds and nanoseconds; infinity is RMW_DURATION_INFINITE
    (9223372036 s, 854775807 ns), as rosbag2 Jazzy writes it.
    """
    def time(duration) -> QosTime:
        sec, nsec = divmod(int(duration.nanoseconds), 1_000_000_000)
        return QosTime(sec, nsec)
    return Qos(
        history=QosHistory(int(profile.history)),
        depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=time(profile.deadline),
        lifespan=time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def ensure_type(typestore, msgtype: str) -> None:
    """Register ``msgtype`` from its installed ``.msg`` file when the typestore lacks it.

    The bag embeds each type's full definition, so the typestore must know it and its fields.
    """
    if msgtype in typestore.fielddefs:
        return
    from ament_index_python.packages import get_package_share_directory
    package, kind, name = msgtype.split('/')
    try:
        path = Path(get_package_share_directory(package)) / kind / f'{name}.msg'
        typestore.register(get_types_from_msg(path.read_text(encoding='utf-8'), msgtype))
        typestore.generate_msgdef(msgtype, ros_version=2)
    except Exception as err:  # ament index, file system or parser: all mean "cannot embed it"
        raise ValueError(f'message type {msgtype!r}: no definition to embed in the bag '
                         f'({type(err).__name__}: {err})') from err


#: The recorder's own parameters: (name, default, description, descriptor bounds); ``--help``
#: lists them.
PARAMETERS = (
    ('output_dir', '', "bag directory to create (must not exist); '' = bags/flight_<UTC time>",
     {}),
    ('topics', DEFAULT_TOPICS, "topics as 'name:package/msg/Type' (relative names resolve in "
     "the node's namespace); a name without ':type' is recorded once it is published", {}),
    ('queue_depth', 10000, 'subscription history depth per topic (messages): the buffer that '
     'absorbs bursts while the bag is written',
     {'integer_range': integer_range(1, 1_000_000)}),
    ('flush_period_s', 0.25, 'the open MCAP chunk is closed, flushed and fsynced once it is '
     'this old (s, wall clock): the most a SIGKILL can lose of what was taken',
     {'floating_point_range': float_range(0.01, 60.0)}),
    ('flush_chunk_bytes', 262144, '... or once it holds this many bytes (at most 1 MiB, where '
     'rosbags closes a chunk itself without flushing it)',
     {'integer_range': integer_range(1024, 1 << 20)}),
    ('fsync', True, 'fsync the bag at every flush (survives an OS crash, not only SIGKILL)', {}),
    ('ready_topics', [''], "topics of 'topics' whose subscriptions must each have matched a "
     "publisher before the recorder prints its 'recording' event (fly starts the flight after "
     "it); [''] = none, the event comes at once", {}),
    ('drain_timeout_s', 8.0, 'after SIGINT/SIGTERM, keep taking queued messages until none came '
     'for 0.2 s or this long has passed (s)', {'floating_point_range': float_range(0.0, 60.0)}),
)


class Recorder(Node):
    """Raw subscriptions to the flight's topics, written into one MCAP bag."""

    def __init__(self, argv: list[str] | None = None):
        super().__init__('recorder')
        # Checked as the other nodes check theirs: a value out of range, of the wrong type or
        # not finite is one line and exit 2 (nodes.params), never rclpy's traceback.
        params = NodeParameters(self, argv)
        for name, default, description, bounds in PARAMETERS:
            params.declare(name, default, ParameterDescriptor(description=description,
                                                              **bounds))
        # The flight description (bag.flight_info; fly passes bag.recorder_parameters(info)):
        # stored as flight.yaml beside the bag at once and in metadata.yaml's custom_data.
        for name, kind, what in (
                ('flight.scenario', Parameter.Type.STRING, 'scenario name'),
                ('flight.controller', Parameter.Type.STRING, 'controller flown'),
                ('flight.control_rate_hz', Parameter.Type.DOUBLE, 'control rate (Hz)'),
                ('flight.duration_s', Parameter.Type.DOUBLE, 'scenario duration (s)'),
                ('flight.phases_s', Parameter.Type.DOUBLE_ARRAY,
                 'metric phases as flat [start0, end0, start1, end1, ...] (s)'),
                ('flight.event_times_s', Parameter.Type.DOUBLE_ARRAY,
                 'disturbance / fault onsets (s)'),
                ('flight.event_labels', Parameter.Type.STRING_ARRAY, 'one label per onset')):
            self.declare_parameter(name, kind, ParameterDescriptor(description=what))
        params.finish()

        self._queue_depth = self.get_parameter('queue_depth').value
        self._drain_timeout_s = float(self.get_parameter('drain_timeout_s').value)
        specs = [parse_topic_spec(s) for s in self.get_parameter('topics').value]
        resolved_names = [self.resolve_topic_name(name) for name, _ in specs]
        repeated = sorted({n for n in resolved_names if resolved_names.count(n) > 1})
        if repeated:
            raise ValueError(f'topics: {repeated} listed more than once')
        self._ready_topics = [self.resolve_topic_name(name)
                              for name in self.get_parameter('ready_topics').value if name]
        typed = {resolved for resolved, (_, msgtype) in zip(resolved_names, specs) if msgtype}
        unknown = sorted(set(self._ready_topics) - typed)
        if unknown:
            raise ValueError(f'ready_topics: {unknown} are not among the typed topics')
        flight_info = make_flight_info(**{
            name: self._optional('flight.' + name)
            for name in ('scenario', 'controller', 'control_rate_hz', 'duration_s', 'phases_s',
                         'event_times_s', 'event_labels')})

        output_dir = self.get_parameter('output_dir').value
        if not output_dir:
            output_dir = 'bags/flight_' + datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')
        self.bag_dir = Path(output_dir)
        if self.bag_dir.exists():
            raise ValueError(f'output_dir {str(self.bag_dir)!r} exists already; rosbag2 bags '
                             'are never overwritten, give a new directory')
        self.bag_dir.parent.mkdir(parents=True, exist_ok=True)

        # Every configured type is checked before the bag directory exists.
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        for _, msgtype in specs:
            if msgtype:
                message_class(msgtype)
                ensure_type(self._typestore, msgtype)
        self._writer = open_writer(self.bag_dir)
        self._flush_period_ns = int(float(self.get_parameter('flush_period_s').value) * 1e9)
        self._flush_chunk_bytes = int(self.get_parameter('flush_chunk_bytes').value)
        self._fsync = bool(self.get_parameter('fsync').value)
        self._flush_due_ns = time.monotonic_ns() + self._flush_period_ns
        if flight_info:
            text = yaml.safe_dump(flight_info, sort_keys=False)
            (self.bag_dir / FLIGHT_INFO_FILE).write_text(text, encoding='utf-8')
            self._writer.set_custom_data(FLIGHT_INFO_KEY, text)
        self._clock = self.get_clock()
        self.counts: dict[str, int] = {}
        self.lost: dict[str, int] = {}
        self._raw_subscriptions = []
        self._readers: dict[str, object] = {}     # resolved name -> subscription
        self._pending: dict[str, str] = {}      # resolved name -> configured name (no type yet)
        self._closed = False
        #: Set by _record(): the recorded topics are waited on there, not in the executor.
        self.hot_path: HotPath | None = None

        # Subscriptions exist before the first spin: the plant counts odom's subscribers.
        try:
            for (name, msgtype), resolved in zip(specs, resolved_names):
                if msgtype:
                    self._subscribe(resolved, name, msgtype)
                else:
                    self._pending[resolved] = name
        except Exception:
            self.close()    # a finished (empty) bag rather than a torn one
            raise
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # The messages check the flush policy themselves; the timer covers a quiet topic set.
        self.create_timer(min(0.05, self._flush_period_ns / 4e9), self._flush_if_due,
                          clock=steady)
        if self._pending:
            self.create_timer(0.5, self._discover, clock=steady)
        self._ready_timer = self.create_timer(0.01, self._report_ready, clock=steady)
        self.get_logger().info(
            f'recording {len(self._raw_subscriptions)} topics into {self.bag_dir}')

    def _optional(self, name: str):
        try:
            return self.get_parameter(name).value
        except ParameterUninitializedException:
            return None

    def _subscribe(self, resolved: str, name: str, msgtype: str,
                   offered: QoSProfile | None = None) -> None:
        """Record ``resolved``; ``offered`` is the publishers' QoS (default: the package's)."""
        ensure_type(self._typestore, msgtype)
        offered = offered or [offered_profile(qos_for(name))]
        connection = self._writer.add_connection(
            resolved, msgtype, typestore=self._typestore,
            offered_qos_profiles=[to_bag_qos(p) for p in offered])
        depth = max(p.depth for p in offered)
        reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
        transient = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
        # Same reliability and durability as the publisher (a transient-local one hands over
        # what it sent before we matched), a much deeper history.
        # Every publisher must match: reliable only if all are, transient local likewise.
        profile = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=max(self._queue_depth, depth),
            reliability=(ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT),
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient
                        else DurabilityPolicy.VOLATILE))
        self.counts[resolved] = 0
        write = self._writer.write
        now = self._clock.now
        counts = self.counts
        msg_class = message_class(msgtype)
        subscription = []

        def on_message(data: bytes) -> None:
            # One append into the open chunk per message; then whatever else is queued on this
            # topic, so a backlog costs one executor round trip per burst, not per message.
            write(connection, now().nanoseconds, data)
            counts[resolved] += 1
            self._flush_if_due()
            for _ in range(TAKE_BURST - 1):
                with subscription[0].handle:
                    taken = subscription[0].handle.take_message(msg_class, True)
                if taken is None:
                    return
                write(connection, now().nanoseconds, taken[0])
                counts[resolved] += 1
                self._flush_if_due()

        self.lost[resolved] = 0

        def on_lost(status) -> None:
            # DDS SAMPLE_LOST: a sample this reader will never get (e.g. a KEEP_LAST writer
            # dropped it before delivery). Counted per topic and stored with the bag.
            self.lost[resolved] += int(status.total_count_change)

        events = SubscriptionEventCallbacks(message_lost=on_lost)
        subscription.append(self.create_subscription(
            msg_class, resolved, on_message, profile, raw=True, event_callbacks=events))
        self._raw_subscriptions.append(subscription[0])
        self._readers[resolved] = subscription[0]
        if self.hot_path is not None:
            self.hot_path.add(subscription[0])

    def hot_subscriptions(self) -> list:
        """Return the subscriptions a recording waits on directly: the clock's, then the topics.

        Under ``use_sim_time`` the clock's is rclpy's own /clock subscription (TimeSource): the
        receive times then follow /clock as promptly as the messages are taken.
        """
        clock = [s for s in self.subscriptions if s.topic_name == '/clock' and not s.raw]
        return clock + list(self._raw_subscriptions)

    def _report_ready(self) -> None:
        """Print the ``recording`` event once every ready topic's reader has matched a writer.

        The reader's own count (not the publisher's): only a matched reader takes the samples
        a reliable volatile writer sends, so a flight started after this event is recorded
        from its first step on these topics.
        """
        if any(self._readers[topic].get_publisher_count() < 1
               for topic in self._ready_topics):
            return
        self.destroy_timer(self._ready_timer)
        emit_event(RECORDING, {'topics': self._ready_topics})

    def _discover(self) -> None:
        """Subscribe to optional topics once a publisher announces their type and QoS."""
        if not self._pending:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic not in self._pending or not types:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            name = self._pending.pop(topic)
            # As rosbag2 records them: each publisher's profile as discovery reports it.
            offered = [info.qos_profile for info in publishers]
            try:
                self._subscribe(topic, name, types[0], offered)
                self.get_logger().info(f'recording {topic} ({types[0]})')
            except (ValueError, KeyError, OSError) as err:
                self.get_logger().error(f'cannot record {topic}: {err}')

    def _flush_if_due(self) -> None:
        """Flush when the open chunk is ``flush_period_s`` old or ``flush_chunk_bytes`` big."""
        if (time.monotonic_ns() >= self._flush_due_ns
                or open_chunk_bytes(self._writer) >= self._flush_chunk_bytes):
            self.flush()

    def flush(self) -> None:
        """Put every message taken so far on disk (SIGKILL insurance); logs the count."""
        # rosbags keeps one chunk in memory until it reaches 1 MiB; closing it early is a
        # valid MCAP layout (many small chunks) and bounds what a SIGKILL loses.
        self._flush_due_ns = time.monotonic_ns() + self._flush_period_ns
        if self._closed or not flush_writer(self._writer, fsync=self._fsync):
            return
        self.get_logger().debug(f'flushed: {sum(self.counts.values())} messages on disk')

    def drain(self, executor) -> None:
        """Take what already arrived (publishers may stop at the same signal) before closing."""
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        deadline = steady.now().nanoseconds + int(self._drain_timeout_s * 1e9)
        quiet_since = steady.now().nanoseconds
        last = sum(self.counts.values())
        while steady.now().nanoseconds < deadline:
            executor.spin_once(timeout_sec=0.05)
            total = sum(self.counts.values())
            now_ns = steady.now().nanoseconds
            if total != last:
                last, quiet_since = total, now_ns
            elif now_ns - quiet_since > 200_000_000:
                return

    def close(self) -> None:
        """Finish the bag: summary and footer into the MCAP, then metadata.yaml. Idempotent."""
        if self._closed:
            return
        self._closed = True
        lost = {topic: n for topic, n in self.lost.items() if n}
        self._writer.set_custom_data(LOST_KEY, yaml.safe_dump(lost) if lost else '{}')
        self._writer.close()
        summary = ', '.join(f'{topic} {count}' for topic, count in self.counts.items())
        self.get_logger().info(f'bag closed: {self.bag_dir} ({summary})')
        if lost:
            self.get_logger().warning(f'messages lost before they reached the recorder: {lost}')

    def abandon(self) -> None:
        """Stop writing after a write failed (a full disk): what was flushed stays on disk."""
        self._closed = True

    def destroy_node(self) -> None:  # noqa: D102 (rclpy's)
        try:
            self.close()
        except OSError as err:      # the bag stays torn: --reindex keeps what was flushed
            self.get_logger().error(f'bag not closed: {describe_os_error(err)}')
        super().destroy_node()


def _record(recorder: Recorder, stop: list) -> int:
    """Record until ``stop`` holds a signal, drain, close; exit 1 if a write fails."""
    executor = SingleThreadedExecutor()
    executor.add_node(recorder)
    # rclpy's executor rebuilds its wait set of every entity for each message: seven messages a
    # step cost it more than the writing (docs/NODES.md#benchmark). The topics are waited on in
    # a wait set of their own, several steps per wake-up; the executor serves the rest.
    freeze_heap()       # a full collection would hold the writing back by tens of ms
    hot = HotPath(recorder, executor, service_period_s=SERVICE_PERIOD_S, batch_s=BATCH_S)
    for subscription in recorder.hot_subscriptions():
        hot.add(subscription)
    recorder.hot_path = hot
    try:
        hot.spin(stop=lambda: bool(stop))
        recorder.drain(executor)
        recorder.close()
    except OSError as err:      # a full disk, a bag folder removed: the run failed
        recorder.abandon()
        print(f'recorder: error: writing {recorder.bag_dir} failed ({describe_os_error(err)}); '
              'every message flushed before is on disk: python -m anfitsmc_ros.bag --reindex '
              f'{recorder.bag_dir}', file=sys.stderr, flush=True)
        return EXIT_FAILED
    return EXIT_OK


def main(args: list[str] | None = None) -> int:
    """Record until SIGINT/SIGTERM, then drain, close the bag and exit 0.

    A bad parameter, an output_dir that exists or cannot be made, or an uninstalled type: one
    line and exit 2; a write that fails while recording (disk full): one line and exit 1.
    """
    # rclpy's handlers would shut the context down (or raise) in the middle of a write; ours
    # only ask the loop to stop. Installed first: a signal while the bag is being opened still
    # ends in a closed bag.
    stop: list = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda number, frame: stop.append(number))
    return run_node('recorder', lambda: Recorder(args), lambda node: _record(node, stop), args,
                    bad_parameter=(ValueError, OSError),
                    signal_handler_options=SignalHandlerOptions.NO,
                    help_parameters=[(name, text) for name, _, text, _ in PARAMETERS])


if __name__ == '__main__':
    sys.exit(main())
