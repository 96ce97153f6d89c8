"""Reading flights back from rosbag2 (MCAP) bags, and repairing a bag whose recorder was killed.

Everything a report needs comes from the bag directory the ``recorder`` wrote:

- ``controller/internals`` (std_msgs/Float64MultiArray, field labels in ``layout.dim``, layout in
  :mod:`anfitsmc_ros.core.internals`): desired and measured position and angles, U1..U4, k̂, σ̂;
- ``plant/disturbance`` (geometry_msgs/AccelStamped): the lumped disturbance, when simulated;
- the flight description (scenario, controller, phases, disturbance and fault onsets): the
  ``anfitsmc_ros.flight`` entry of ``metadata.yaml``'s custom_data, and the same YAML in the
  sidecar ``flight.yaml`` written when recording starts (so it survives a killed recorder).

Command line::

    python -m anfitsmc_ros.bag --reindex BAG_DIR   # rebuild metadata.yaml + MCAP summary
    python -m anfitsmc_ros.bag BAG_DIR             # topics and counts

ROS-free: rosbags and the mcap library only.
"""
from __future__ import annotations

import argparse
import math
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
import yaml

from anfitsmc_ros.core.internals import INTERNALS_LAYOUT
from anfitsmc_ros.core.timebase import NS_PER_S

#: Sidecar file in the bag directory with the flight description (YAML mapping).
FLIGHT_INFO_FILE = 'flight.yaml'
#: Key of the same description in metadata.yaml's custom_data.
FLIGHT_INFO_KEY = 'anfitsmc_ros.flight'
#: Key in custom_data of the messages DDS reported lost per topic (YAML mapping, ``{}`` = none).
LOST_KEY = 'anfitsmc_ros.lost_messages'
INTERNALS_TOPIC = 'controller/internals'
DISTURBANCE_TOPIC = 'plant/disturbance'


class BagError(ValueError):
    """A bag is missing, unfinished or lacks what was asked for; the message says which."""


# --- the flight description -----------------------------------------------------------------

def flight_info(scenario, controller: str) -> dict:
    """The description a bag carries of its flight, from a ``core.scenario.Scenario``.

    Returns ``{'scenario', 'controller', 'control_rate_hz', 'duration_s', 'phases_s':
    [[start, end], ...], 'events': [{'t_s', 'label'}, ...]}``; events are the onsets of the
    disturbance terms, actuator faults and motor faults, sorted by time.
    """
    events: list[tuple[float, str]] = []
    for term in getattr(scenario.disturbances, 'terms', ()):
        events.append((float(term.start_s), 'disturbance'))
    for term in getattr(scenario.actuator_faults, 'terms', ()):
        events.append((float(term.start_s), 'actuator fault'))
    for fault in scenario.motor_faults:
        events.append((float(fault.start_s), f'motor {fault.motor} at {fault.effectiveness:g}'))
    unique = sorted(set(events))
    return {
        'scenario': str(scenario.name),
        'controller': str(controller),
        'control_rate_hz': float(scenario.control_rate_hz),
        'duration_s': float(scenario.duration_s),
        'phases_s': [[float(a), float(b)] for a, b in scenario.phases],
        'events': [{'t_s': t, 'label': label} for t, label in unique],
    }


def recorder_parameters(info: dict) -> list[str]:
    """``--ros-args`` ``-p`` arguments that hand ``info`` (see :func:`flight_info`) to the recorder.

    The recorder stores it as ``flight.yaml`` beside the bag and in metadata.yaml's custom_data.
    """
    args = []
    for key in ('scenario', 'controller'):
        if info.get(key):
            args += ['-p', f'flight.{key}:={info[key]}']
    for key in ('control_rate_hz', 'duration_s'):
        if info.get(key) is not None:
            args += ['-p', f'flight.{key}:={float(info[key])!r}']
    phases = [float(v) for phase in info.get('phases_s', []) for v in phase]
    if phases:
        args += ['-p', 'flight.phases_s:=[' + ','.join(repr(v) for v in phases) + ']']
    events = info.get('events', [])
    if events:
        args += ['-p', 'flight.event_times_s:=['
                 + ','.join(repr(float(e['t_s'])) for e in events) + ']']
        args += ['-p', 'flight.event_labels:=['
                 + ','.join("'" + str(e['label']).replace("'", '') + "'" for e in events) + ']']
    return args


def make_flight_info(scenario: str = '', controller: str = '', control_rate_hz: float | None = None,
                     duration_s: float | None = None, phases_s: Sequence[float] = (),
                     event_times_s: Sequence[float] = (),
                     event_labels: Sequence[str] = ()) -> dict:
    """The description from flat values (the recorder's parameters); checks them.

    ``phases_s`` is flat ``[start0, end0, start1, end1, ...]``.
    """
    phases_s = list(phases_s or [])
    if len(phases_s) % 2:
        raise ValueError(f'flight.phases_s must hold start/end pairs, got {len(phases_s)} values')
    values = phases_s + list(event_times_s or [])
    if not all(math.isfinite(v) for v in values):
        raise ValueError('flight.phases_s / flight.event_times_s must be finite')
    if len(event_times_s or []) != len(event_labels or []):
        raise ValueError(f'flight.event_times_s has {len(event_times_s or [])} values, '
                         f'flight.event_labels {len(event_labels or [])}: they must pair up')
    info: dict[str, Any] = {}
    if scenario:
        info['scenario'] = scenario
    if controller:
        info['controller'] = controller
    if control_rate_hz is not None:
        info['control_rate_hz'] = float(control_rate_hz)
    if duration_s is not None:
        info['duration_s'] = float(duration_s)
    if phases_s:
        info['phases_s'] = [[float(phases_s[i]), float(phases_s[i + 1])]
                            for i in range(0, len(phases_s), 2)]
    if event_times_s:
        info['events'] = [{'t_s': float(t), 'label': str(label)}
                          for t, label in zip(event_times_s, event_labels)]
    return info


# --- reading ------------------------------------------------------------------------------

def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _check_bag_dir(bag_dir: str | Path) -> Path:
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise BagError(f'{bag_dir}: not a bag directory')
    if not (bag_dir / 'metadata.yaml').is_file():
        if list(bag_dir.glob('*.mcap')):
            raise BagError(f'{bag_dir}: no metadata.yaml, the recorder did not close this bag '
                           f'(killed?); repair it with: python -m anfitsmc_ros.bag --reindex '
                           f'{bag_dir}')
        raise BagError(f'{bag_dir}: no metadata.yaml and no .mcap file: not a rosbag2 bag')
    return bag_dir


def read_metadata(bag_dir: str | Path) -> dict:
    """The ``rosbag2_bagfile_information`` mapping of ``metadata.yaml``."""
    bag_dir = _check_bag_dir(bag_dir)
    with (bag_dir / 'metadata.yaml').open(encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    if not isinstance(data, dict) or 'rosbag2_bagfile_information' not in data:
        raise BagError(f'{bag_dir}/metadata.yaml: no rosbag2_bagfile_information mapping')
    return data['rosbag2_bagfile_information']


def read_flight_info(bag_dir: str | Path) -> dict:
    """The flight description: metadata.yaml's custom_data, else the sidecar, else ``{}``."""
    bag_dir = Path(bag_dir)
    text = None
    if (bag_dir / 'metadata.yaml').is_file():
        text = (read_metadata(bag_dir).get('custom_data') or {}).get(FLIGHT_INFO_KEY)
    if text is None and (bag_dir / FLIGHT_INFO_FILE).is_file():
        text = (bag_dir / FLIGHT_INFO_FILE).read_text(encoding='utf-8')
    if not text:
        return {}
    info = yaml.safe_load(text)
    if not isinstance(info, dict):
        raise BagError(f'{bag_dir}: the flight description is not a YAML mapping')
    return info


def lost_messages(bag_dir: str | Path) -> dict[str, int] | None:
    """Messages DDS reported lost on their way to the recorder, per topic (only nonzero ones).

    ``{}`` means none was lost; None means the bag does not say (not written by the recorder,
    or rebuilt by :func:`reindex` after a killed recorder).
    """
    text = (read_metadata(bag_dir).get('custom_data') or {}).get(LOST_KEY)
    if text is None:
        return None
    lost = yaml.safe_load(text) or {}
    if not isinstance(lost, dict):
        raise BagError(f'{bag_dir}: custom_data {LOST_KEY} is not a mapping')
    return {str(topic): int(n) for topic, n in lost.items()}


def topic_counts(bag_dir: str | Path) -> dict[str, int]:
    """Messages per topic as metadata.yaml states them."""
    return {entry['topic_metadata']['name']: int(entry['message_count'])
            for entry in read_metadata(bag_dir)['topics_with_message_count']}


def _match(names: Iterable[str], topic: str) -> str | None:
    """The bag topic that is ``topic``: exact, or a namespaced relative name (``/uav1/odom``)."""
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
    from rosbags.highlevel import AnyReader
    bag_dir = _check_bag_dir(bag_dir)
    with AnyReader([bag_dir], default_typestore=_typestore()) as reader:
        name = _match((c.topic for c in reader.connections), topic)
        if name is None:
            raise BagError(f'{bag_dir}: no topic {topic!r} (has '
                           f'{sorted({c.topic for c in reader.connections})})')
        connections = [c for c in reader.connections if c.topic == name]
        return [(t_ns, reader.deserialize(raw, c.msgtype))
                for c, t_ns, raw in reader.messages(connections=connections)]


def read_internals(bag_dir: str | Path, topic: str = INTERNALS_TOPIC) -> np.ndarray:
    """The (N, INTERNALS_SIZE) stack of internals vectors in the current layout's order.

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
    offsets, offset = {}, 0
    for name, size in layout:
        offsets[name] = (offset, size)
        offset += size
    index = []
    for name, size in INTERNALS_LAYOUT:
        if name not in offsets or offsets[name][1] != size:
            raise BagError(f'{bag_dir}: internals field {name!r} (size {size}) is missing from '
                           f'the recorded layout {list(layout)}')
        start = offsets[name][0]
        index.extend(range(start, start + size))
    return np.asarray(index, dtype=int)


def read_flight_log(bag_dir: str | Path):
    """The flight's ``core.metrics.FlightLog``, built from the recorded controller internals."""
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


@dataclass
class Flight:
    """One recorded flight as the report uses it."""

    bag_dir: Path
    info: dict
    internals: np.ndarray                       # (N, INTERNALS_SIZE), current layout order
    counts: dict[str, int] = field(default_factory=dict)
    disturbance: tuple[np.ndarray, np.ndarray] | None = None
    lost: dict[str, int] | None = None          # see lost_messages

    @property
    def name(self) -> str:
        """The controller flown, else the bag's directory name."""
        return str(self.info.get('controller') or self.bag_dir.name)


def read_flight(bag_dir: str | Path) -> Flight:
    """Everything the report needs from one bag."""
    bag_dir = _check_bag_dir(bag_dir)
    return Flight(bag_dir=bag_dir, info=read_flight_info(bag_dir),
                  internals=read_internals(bag_dir), counts=topic_counts(bag_dir),
                  disturbance=read_disturbance(bag_dir), lost=lost_messages(bag_dir))


# --- writing without ROS ------------------------------------------------------------------

def log_to_internals(log) -> np.ndarray:
    """A ``core.metrics.FlightLog`` back as its (N, INTERNALS_SIZE) internals stack."""
    columns = []
    for name, size in INTERNALS_LAYOUT:
        values = np.asarray(getattr(log, name), dtype=float)
        columns.append(values.reshape(len(values), size))
    return np.concatenate(columns, axis=1)


def write_internals_bag(bag_dir: str | Path, stack, info: dict | None = None,
                        disturbance: np.ndarray | None = None) -> Path:
    """A bag of a flight flown without ROS (batch simulator): internals, optional disturbance.

    ``stack`` is the (N, INTERNALS_SIZE) internals stack (``stamp_s`` first) or a
    ``FlightLog``; each message is logged at its own stamp, as the recorder would under sim
    time. ``disturbance`` is (N, 6). The result reads back with :func:`read_flight` and
    reports like a recorded flight.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    from anfitsmc_ros.core.internals import INTERNALS_SIZE
    if hasattr(stack, 'stamp_s'):
        stack = log_to_internals(stack)
    stack = np.asarray(stack, dtype=float)
    if stack.ndim != 2 or stack.shape[1] != INTERNALS_SIZE:
        raise ValueError(f'internals stack must be (N, {INTERNALS_SIZE}), got {stack.shape}')
    typestore = _typestore()
    types = typestore.types
    dims = [types['std_msgs/msg/MultiArrayDimension'](label=name, size=size, stride=size)
            for name, size in INTERNALS_LAYOUT]
    layout = types['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=0)
    bag_dir = Path(bag_dir)
    writer = Writer(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    if info:
        text = yaml.safe_dump(info, sort_keys=False)
        (bag_dir / FLIGHT_INFO_FILE).write_text(text, encoding='utf-8')
        writer.set_custom_data(FLIGHT_INFO_KEY, text)
    internals_type = 'std_msgs/msg/Float64MultiArray'
    internals = writer.add_connection('/' + INTERNALS_TOPIC, internals_type, typestore=typestore)
    accel = None
    if disturbance is not None:
        accel = writer.add_connection('/' + DISTURBANCE_TOPIC, 'geometry_msgs/msg/AccelStamped',
                                      typestore=typestore)
    for k, row in enumerate(stack):
        t_ns = int(round(row[0] * NS_PER_S))
        msg = types[internals_type](layout=layout, data=row.copy())
        writer.write(internals, t_ns, typestore.serialize_cdr(msg, internals_type))
        if accel is not None:
            sec, nanosec = divmod(t_ns, NS_PER_S)
            d = [float(v) for v in disturbance[k]]
            msg = types['geometry_msgs/msg/AccelStamped'](
                header=types['std_msgs/msg/Header'](
                    stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
                    frame_id='base_link'),
                accel=types['geometry_msgs/msg/Accel'](
                    linear=types['geometry_msgs/msg/Vector3'](x=d[0], y=d[1], z=d[2]),
                    angular=types['geometry_msgs/msg/Vector3'](x=d[3], y=d[4], z=d[5])))
            writer.write(accel, t_ns,
                         typestore.serialize_cdr(msg, 'geometry_msgs/msg/AccelStamped'))
    writer.close()
    return bag_dir


# --- repair -------------------------------------------------------------------------------

def scan_mcap(path: str | Path) -> tuple[dict, dict, list, bool]:
    """Read an MCAP file record by record as far as it is intact.

    Returns ``(schemas {id: Schema}, channels {id: Channel}, messages [(channel_id, log_time,
    data)], complete)``; ``complete`` is False when the file ends early (no footer), as when
    the writer was killed. Only whole chunks are read (a torn last chunk is dropped).
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas, channels, messages = {}, {}, []
    complete = False
    with open(path, 'rb') as stream:
        try:
            for record in StreamReader(stream, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append((record.channel_id, record.log_time, bytes(record.data)))
                elif isinstance(record, Footer):
                    complete = True
        except McapError:
            pass    # truncated (EndOfFile) or torn: keep what came before
    return schemas, channels, messages, complete


def reindex(bag_dir: str | Path) -> dict[str, int]:
    """Rebuild a bag whose recorder died: a complete MCAP (summary, footer) and metadata.yaml.

    Every message in the intact chunks is kept with its schema, channel QoS and log time; the
    sidecar ``flight.yaml`` goes back into custom_data. A bag that is already complete is
    rewritten with the same messages and custom_data (idempotent). Returns messages per topic.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.typesys import get_types_from_msg

    bag_dir = Path(bag_dir)
    mcaps = sorted(bag_dir.glob('*.mcap'))
    if len(mcaps) != 1:
        raise BagError(f'{bag_dir}: expected one .mcap file to reindex, found {len(mcaps)}')
    source = mcaps[0]
    schemas, channels, messages, _ = scan_mcap(source)
    if not channels:
        raise BagError(f'{source}: no channel reached the disk; nothing to recover')

    typestore = _typestore()
    # Written under the bag's own name (the MCAP embeds its file name) in a scratch folder.
    scratch = bag_dir.parent / f'.{bag_dir.name}.reindex'
    if scratch.exists():
        shutil.rmtree(scratch)
    scratch.mkdir()
    work = scratch / source.stem
    writer = Writer(work, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    # A complete bag keeps its custom_data; a torn one gets the description from the sidecar.
    custom = {}
    if (bag_dir / 'metadata.yaml').is_file():
        custom = dict(read_metadata(bag_dir).get('custom_data') or {})
    info_file = bag_dir / FLIGHT_INFO_FILE
    if FLIGHT_INFO_KEY not in custom and info_file.is_file():
        custom[FLIGHT_INFO_KEY] = info_file.read_text(encoding='utf-8')
    for key, value in custom.items():
        writer.set_custom_data(str(key), str(value))
    connections = {}
    for channel_id, channel in sorted(channels.items()):
        schema = schemas[channel.schema_id]
        if schema.name not in typestore.fielddefs:
            typestore.register(get_types_from_msg(schema.data.decode(), schema.name))
        qos_text = channel.metadata.get('offered_qos_profiles', '')
        connections[channel_id] = writer.add_connection(
            channel.topic, schema.name, msgdef=schema.data.decode(),
            rihs01=typestore.hash_rihs01(schema.name),
            serialization_format=channel.message_encoding,
            offered_qos_profiles=parse_qos(qos_text))
    counts = {channel.topic: 0 for channel in channels.values()}
    for channel_id, log_time, data in messages:
        writer.write(connections[channel_id], log_time, data)
        counts[channels[channel_id].topic] += 1
    writer.close()
    rebuilt = work / source.name
    # The MCAP first, then metadata.yaml: a bag with metadata.yaml is always a complete one.
    rebuilt.replace(source)
    (work / 'metadata.yaml').replace(bag_dir / 'metadata.yaml')
    shutil.rmtree(scratch)
    return counts


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m anfitsmc_ros.bag [--reindex] BAG_DIR...``."""
    parser = argparse.ArgumentParser(
        prog='python -m anfitsmc_ros.bag',
        description='Inspect flight bags, or repair one whose recorder was killed.')
    parser.add_argument('bags', nargs='+', type=Path, help='bag directories')
    parser.add_argument('--reindex', action='store_true',
                        help='rebuild metadata.yaml and the MCAP summary from the intact chunks')
    options = parser.parse_args(argv)
    try:
        for bag_dir in options.bags:
            counts = reindex(bag_dir) if options.reindex else topic_counts(bag_dir)
            print(f'{bag_dir}: {sum(counts.values())} messages')
            for topic, count in counts.items():
                print(f'  {topic}: {count}')
            lost = lost_messages(bag_dir)
            print('  lost on the way: ' + ('unknown' if lost is None else str(lost or 'none')))
    except BagError as err:
        print(f'error: {err}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
