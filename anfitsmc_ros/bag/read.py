# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Reading flights back from a bag: metadata, counts, messages, the internals, the flight log."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, NamedTuple, Sequence

import numpy as np
import yaml

from anfitsmc_ros.bag.info import (
    DISTURBANCE_TOPIC,
    FLIGHT_INFO_FILE,
    FLIGHT_INFO_KEY,
    INTERNALS_TOPIC,
    LOST_KEY,
    MOTOR_FAULTS_LAYOUT,
    MOTOR_FAULTS_TOPIC,
    BagError,
    _torn,
)
from anfitsmc_ros.core.internals import INTERNALS_LAYOUT, field_slices
from anfitsmc_ros.core.timebase import NS_PER_S


def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _check_bag_dir(bag_dir: str | Path) -> Path:
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise BagError(f'{bag_dir}: not a bag directory')
    if not (bag_dir / 'metadata.yaml').is_file():
        if list(bag_dir.glob('*.mcap')):
            raise _torn(bag_dir, f'{bag_dir}: no metadata.yaml, the recorder did not close '
                                 f'this bag (killed?)')
        raise BagError(f'{bag_dir}: no metadata.yaml and no .mcap file: not a rosbag2 bag')
    return bag_dir


# metadata.yaml and the YAML texts in its custom_data are written by the recorder or rosbag2,
# not by hand (a user's files go through core.config's checking loader): libyaml's parser,
# PyYAML's C binding where it is built with it, reads them several times faster than the
# pure-Python one, which took half of the time of reindexing a bag.
_BAG_YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def parse_bag_yaml(text: str) -> Any:
    """Parse a YAML text of a bag (metadata.yaml, a custom_data value) as ``yaml.safe_load``."""
    return yaml.load(text, Loader=_BAG_YAML_LOADER)


def read_metadata(bag_dir: str | Path) -> dict:
    """Read the ``rosbag2_bagfile_information`` mapping of ``metadata.yaml``."""
    bag_dir = _check_bag_dir(bag_dir)
    path = bag_dir / 'metadata.yaml'
    try:
        data = parse_bag_yaml(path.read_text(encoding='utf-8'))
    except (UnicodeDecodeError, yaml.YAMLError) as err:
        problem = ' '.join(str(err).split())
        raise BagError(f'{path}: not a rosbag2 metadata file ({problem})') from None
    info = data.get('rosbag2_bagfile_information') if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise BagError(f'{path}: no rosbag2_bagfile_information mapping')
    return info


def read_flight_info(bag_dir: str | Path) -> dict:
    """Read the flight description: metadata.yaml's custom_data, else the sidecar, else ``{}``."""
    bag_dir = Path(bag_dir)
    text = None
    if (bag_dir / 'metadata.yaml').is_file():
        text = (read_metadata(bag_dir).get('custom_data') or {}).get(FLIGHT_INFO_KEY)
    if text is None and (bag_dir / FLIGHT_INFO_FILE).is_file():
        text = (bag_dir / FLIGHT_INFO_FILE).read_text(encoding='utf-8')
    if not text:
        return {}
    info = parse_bag_yaml(text)
    if not isinstance(info, dict):
        raise BagError(f'{bag_dir}: the flight description is not a YAML mapping')
    return info


def lost_messages(bag_dir: str | Path) -> dict[str, int] | None:
    """Messages missing from the bag per topic (only nonzero ones).

    DDS-reported losses on the way to the recorder, plus those :func:`reindex` found cut off a
    once-complete file. ``{}`` means none was lost; None means the bag does not say (not written
    by the recorder, or rebuilt by :func:`reindex` after a killed recorder).
    """
    text = (read_metadata(bag_dir).get('custom_data') or {}).get(LOST_KEY)
    if text is None:
        return None
    lost = parse_bag_yaml(text) or {}
    if not isinstance(lost, dict):
        raise BagError(f'{bag_dir}: custom_data {LOST_KEY} is not a mapping')
    return {str(topic): int(n) for topic, n in lost.items()}


def topic_counts(bag_dir: str | Path) -> dict[str, int]:
    """Messages per topic as metadata.yaml states them."""
    entries = read_metadata(bag_dir).get('topics_with_message_count')
    try:
        return {str(entry['topic_metadata']['name']): int(entry['message_count'])
                for entry in entries}
    except (KeyError, TypeError, ValueError):
        raise BagError(f'{Path(bag_dir) / "metadata.yaml"}: topics_with_message_count is not a '
                       'list of {topic_metadata: {name}, message_count}') from None


def _match(names: Iterable[str], topic: str) -> str | None:
    """Find the bag topic that is ``topic``: exact, or a namespaced relative name.

    A namespaced relative name is ``/uav1/odom`` for ``odom``.
    """
    names = list(names)
    if topic in names:
        return topic
    relative = topic.lstrip('/')
    hits = [n for n in names if n == '/' + relative or n.endswith('/' + relative)]
    if len(hits) > 1:
        raise BagError(f'topic {topic!r} is ambiguous in this bag: {sorted(hits)}')
    return hits[0] if hits else None


def read_messages(bag_dir: str | Path, topic: str) -> list[tuple[int, Any]]:
    """``(receive time ns, deserialized message)`` of one topic, in log order.

    ``topic`` may be relative (``odom``) and matches a namespaced recording (``/uav1/odom``).
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    bag_dir = _check_bag_dir(bag_dir)
    reader = AnyReader([bag_dir], default_typestore=_typestore())
    try:
        reader.open()
    except AnyReaderError as err:
        files = ', '.join(str(p) for p in sorted(bag_dir.glob('*.mcap'))) or str(bag_dir)
        raise _torn(bag_dir, f'{files}: the MCAP file is cut short or damaged ({err})') from None
    try:
        name = _match((c.topic for c in reader.connections), topic)
        if name is None:
            raise BagError(f'{bag_dir}: no topic {topic!r} (has '
                           f'{sorted({c.topic for c in reader.connections})})')
        connections = [c for c in reader.connections if c.topic == name]
        return [(t_ns, reader.deserialize(raw, c.msgtype))
                for c, t_ns, raw in reader.messages(connections=connections)]
    finally:
        reader.close()


def read_internals(bag_dir: str | Path, topic: str = INTERNALS_TOPIC) -> np.ndarray:
    """Read the (N, INTERNALS_SIZE) stack of internals vectors in the current layout's order.

    Each message's ``layout.dim`` labels decide where its fields are, so a bag stays readable
    if the wire order changes; a field missing from the bag is an error naming it.
    """
    messages = read_messages(bag_dir, topic)
    if not messages:
        raise BagError(f'{bag_dir}: topic {topic!r} has no messages')
    rows = []
    cached_layout, index = None, None
    for _, msg in messages:
        layout = tuple((d.label, int(d.size)) for d in msg.layout.dim)
        if layout != cached_layout:
            index = _layout_index(layout, bag_dir)
            cached_layout = layout
        data = np.asarray(msg.data, dtype=float)
        if data.size != sum(size for _, size in layout):
            raise BagError(f'{bag_dir}: an internals message has {data.size} values, its '
                           f'layout.dim says {sum(size for _, size in layout)}')
        rows.append(data[index])
    return np.vstack(rows)


def _layout_index(layout: Sequence[tuple[str, int]], bag_dir) -> np.ndarray:
    recorded = field_slices(layout)
    index = []
    for name, size in INTERNALS_LAYOUT:
        part = recorded.get(name)
        if part is None or part.stop - part.start != size:
            raise BagError(f'{bag_dir}: internals field {name!r} (size {size}) is missing from '
                           f'the recorded layout {list(layout)}')
        index.extend(range(part.start, part.stop))
    return np.asarray(index, dtype=int)


def read_flight_log(bag_dir: str | Path):
    """Read the flight's ``core.metrics.FlightLog``, built from the recorded internals."""
    from anfitsmc_ros.core.metrics import FlightLog
    return FlightLog.from_internals(read_internals(bag_dir))


def read_disturbance(bag_dir: str | Path) -> tuple[np.ndarray, np.ndarray] | None:
    """``(t_s (N,), d (N, 6))`` from ``plant/disturbance`` header stamps, or None if absent."""
    try:
        messages = read_messages(bag_dir, DISTURBANCE_TOPIC)
    except BagError:
        return None
    if not messages:
        return None
    t_s = np.array([m.header.stamp.sec + m.header.stamp.nanosec / NS_PER_S for _, m in messages])
    values = np.array([[m.accel.linear.x, m.accel.linear.y, m.accel.linear.z,
                        m.accel.angular.x, m.accel.angular.y, m.accel.angular.z]
                       for _, m in messages])
    return t_s, values


class MotorFaultTruth(NamedTuple):
    """The plant's rotor faults over a flight, a step function: each row holds until the next.

    As read from ``plant/motor_faults`` a row is a change (plant_sim publishes at its first
    step and at the first step after each switch); :meth:`held_at` gives one row per step.
    """

    t_s: np.ndarray                     # (N,)
    effectiveness: np.ndarray           # (N, 4), motors 1..4
    stuck_speed_radps: np.ndarray       # (N, 4), NaN where the motor is free

    def faulty(self) -> np.ndarray:
        """(N, 4) booleans: the motor produces less than its healthy share, or is stuck."""
        return (self.effectiveness < 1.0) | np.isfinite(self.stuck_speed_radps)

    def held_at(self, t_s: np.ndarray) -> 'MotorFaultTruth':
        """Return the rows in force at each of ``t_s`` (s): the last change at or before it.

        Before the first change (never, for plant_sim's bags) the first row holds.
        """
        t_s = np.asarray(t_s, dtype=float)
        rows = np.maximum(np.searchsorted(self.t_s, t_s, side='right') - 1, 0)
        return MotorFaultTruth(t_s, self.effectiveness[rows], self.stuck_speed_radps[rows])


def read_motor_faults(bag_dir: str | Path) -> MotorFaultTruth | None:
    """Read ``plant/motor_faults``, the plant's rotor faults; None when the bag has none.

    A bag of an older plant_sim has none, nor one of a flight through MAVLink (its vehicle
    publishes no ROS topic). The fields are found by their ``layout.dim`` labels, so the
    message's order may change; a field missing from it is an error naming it.
    """
    if _match(topic_counts(bag_dir), MOTOR_FAULTS_TOPIC) is None:
        return None
    messages = read_messages(bag_dir, MOTOR_FAULTS_TOPIC)
    if not messages:
        return None
    rows, cached_layout, parts = [], None, None
    for _, msg in messages:
        layout = tuple((d.label, int(d.size)) for d in msg.layout.dim)
        if layout != cached_layout:
            parts = field_slices(layout)
            for name, size in MOTOR_FAULTS_LAYOUT:
                part = parts.get(name)
                if part is None or part.stop - part.start != size:
                    raise BagError(f'{bag_dir}: {MOTOR_FAULTS_TOPIC} field {name!r} (size '
                                   f'{size}) is missing from the recorded layout {list(layout)}')
            cached_layout = layout
        data = np.asarray(msg.data, dtype=float)
        if data.size != sum(size for _, size in layout):
            raise BagError(f'{bag_dir}: a {MOTOR_FAULTS_TOPIC} message has {data.size} values, '
                           f'its layout.dim says {sum(size for _, size in layout)}')
        rows.append(np.concatenate([data[parts[name]] for name, _ in MOTOR_FAULTS_LAYOUT]))
    stack = np.vstack(rows)
    fields = {name: stack[:, part] for name, part in field_slices(MOTOR_FAULTS_LAYOUT).items()}
    return MotorFaultTruth(fields['stamp_s'][:, 0], fields['motor_effectiveness'],
                           fields['stuck_speed_radps'])


@dataclass
class Flight:
    """One recorded flight as the report uses it."""

    bag_dir: Path
    info: dict
    internals: np.ndarray                       # (N, INTERNALS_SIZE), current layout order
    counts: dict[str, int] = field(default_factory=dict)
    disturbance: tuple[np.ndarray, np.ndarray] | None = None
    lost: dict[str, int] | None = None          # see lost_messages
    motor_faults: MotorFaultTruth | None = None  # the plant's truth, see read_motor_faults

    @property
    def name(self) -> str:
        """The controller flown, else the bag's directory name."""
        return str(self.info.get('controller') or self.bag_dir.name)


def read_flight(bag_dir: str | Path) -> Flight:
    """Everything the report needs from one bag."""
    bag_dir = _check_bag_dir(bag_dir)
    return Flight(bag_dir=bag_dir, info=read_flight_info(bag_dir),
                  internals=read_internals(bag_dir), counts=topic_counts(bag_dir),
                  disturbance=read_disturbance(bag_dir), lost=lost_messages(bag_dir),
                  motor_faults=read_motor_faults(bag_dir))


# --- writing without ROS ------------------------------------------------------------------

def log_to_internals(log) -> np.ndarray:
    """Turn a ``core.metrics.FlightLog`` back into its (N, INTERNALS_SIZE) internals stack."""
    columns = []
    for name, size in INTERNALS_LAYOUT:
        values = np.asarray(getattr(log, name), dtype=float)
        columns.append(values.reshape(len(values), size))
    return np.concatenate(columns, axis=1)
