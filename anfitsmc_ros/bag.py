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
import functools
import hashlib
import io
import json
import math
import os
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
#: Key in custom_data of the messages lost per topic (YAML mapping, ``{}`` = none).
LOST_KEY = 'anfitsmc_ros.lost_messages'
INTERNALS_TOPIC = 'controller/internals'
DISTURBANCE_TOPIC = 'plant/disturbance'


class BagError(ValueError):
    """A bag is missing, unfinished or lacks what was asked for; the message says which."""


class TornBagError(BagError):
    """A bag whose MCAP was not finished or was cut: ``--reindex`` repairs it."""


def _torn(bag_dir: Path, problem: str) -> TornBagError:
    return TornBagError(f'{problem}; repair it with: python -m anfitsmc_ros.bag --reindex '
                        f'{bag_dir}')


# --- the flight description -----------------------------------------------------------------

def flight_info(scenario, controller: str) -> dict:
    """Return the description a bag carries of its flight, from a ``core.scenario.Scenario``.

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
    """Return the ``--ros-args`` ``-p`` arguments that hand ``info`` to the recorder.

    ``info`` is a flight description (see :func:`flight_info`). The recorder stores it as
    ``flight.yaml`` beside the bag and in metadata.yaml's custom_data.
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


def make_flight_info(scenario: str = '', controller: str = '',
                     control_rate_hz: float | None = None, duration_s: float | None = None,
                     phases_s: Sequence[float] = (), event_times_s: Sequence[float] = (),
                     event_labels: Sequence[str] = ()) -> dict:
    """Build the description from flat values (the recorder's parameters), checking them.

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
            raise _torn(bag_dir, f'{bag_dir}: no metadata.yaml, the recorder did not close '
                                 f'this bag (killed?)')
        raise BagError(f'{bag_dir}: no metadata.yaml and no .mcap file: not a rosbag2 bag')
    return bag_dir


def read_metadata(bag_dir: str | Path) -> dict:
    """Read the ``rosbag2_bagfile_information`` mapping of ``metadata.yaml``."""
    bag_dir = _check_bag_dir(bag_dir)
    with (bag_dir / 'metadata.yaml').open(encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    if not isinstance(data, dict) or 'rosbag2_bagfile_information' not in data:
        raise BagError(f'{bag_dir}/metadata.yaml: no rosbag2_bagfile_information mapping')
    return data['rosbag2_bagfile_information']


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
    info = yaml.safe_load(text)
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
    lost = yaml.safe_load(text) or {}
    if not isinstance(lost, dict):
        raise BagError(f'{bag_dir}: custom_data {LOST_KEY} is not a mapping')
    return {str(topic): int(n) for topic, n in lost.items()}


def topic_counts(bag_dir: str | Path) -> dict[str, int]:
    """Messages per topic as metadata.yaml states them."""
    return {entry['topic_metadata']['name']: int(entry['message_count'])
            for entry in read_metadata(bag_dir)['topics_with_message_count']}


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
    """Turn a ``core.metrics.FlightLog`` back into its (N, INTERNALS_SIZE) internals stack."""
    columns = []
    for name, size in INTERNALS_LAYOUT:
        values = np.asarray(getattr(log, name), dtype=float)
        columns.append(values.reshape(len(values), size))
    return np.concatenate(columns, axis=1)


def write_internals_bag(bag_dir: str | Path, stack, info: dict | None = None,
                        disturbance: np.ndarray | None = None) -> Path:
    """Write a bag of a flight flown without ROS (batch simulator): internals, disturbance.

    ``stack`` is the (N, INTERNALS_SIZE) internals stack (``stamp_s`` first) or a
    ``FlightLog``; each message is logged at its own stamp, as the recorder would under sim
    time. ``disturbance`` (optional) is (N, 6). The result reads back with :func:`read_flight` and
    reports like a recorded flight.
    """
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
    writer = open_writer(bag_dir)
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


# --- rosbag2 (Jazzy) fidelity -------------------------------------------------------------

#: What rosbag2 writes as ``ros_distro`` in metadata.yaml (the ROS distribution of the wheels).
ROS_DISTRO = 'jazzy'
#: MCAP channel metadata key of the RIHS01 type hash, as rosbag2 Jazzy's MCAP storage writes it.
TYPE_HASH_KEY = 'topic_type_hash'


def _share_prefixes() -> list[Path]:
    """Install prefixes whose ``share/`` may hold message packages (ament's, then the venv)."""
    prefixes = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return prefixes + [Path(sys.prefix)]


def _rihs01(description: dict) -> str:
    """RIHS01 of a ``type_description_msg`` mapping, computed the way rosidl does.

    SHA-256 of the type and its referenced types as compact-but-spaced JSON, with the fields'
    default values left out (they do not change the wire format).
    """
    def strip(type_description: dict) -> dict:
        return {'type_name': type_description['type_name'],
                'fields': [{k: v for k, v in f.items() if k != 'default_value'}
                           for f in type_description['fields']]}
    hashable = {'type_description': strip(description['type_description']),
                'referenced_type_descriptions': [
                    strip(t) for t in description['referenced_type_descriptions']]}
    text = json.dumps(hashable, ensure_ascii=True, allow_nan=False, separators=(', ', ': '))
    return 'RIHS01_' + hashlib.sha256(text.encode('utf-8')).hexdigest()


@functools.lru_cache(maxsize=None)
def type_hash(msgtype: str) -> str:
    """Return the RIHS01 type hash of ``'package/msg/Name'``, as rosbag2 stores it.

    Read from the type description the message package ships
    (``share/<package>/msg/<Name>.json``), recomputed from that description and checked
    against the hash stored beside it.

    Raises
    ------
    BagError
        No description file in any install prefix, or its hash does not match its content.
    """
    package, kind, name = msgtype.split('/')
    searched = [prefix / 'share' / package / kind / f'{name}.json'
                for prefix in _share_prefixes()]
    path = next((p for p in searched if p.is_file()), None)
    if path is None:
        raise BagError(f'{msgtype}: no type description to take its RIHS01 hash from (looked '
                       f'for {", ".join(str(p) for p in searched)}); install its message '
                       f'package')
    data = json.loads(path.read_text(encoding='utf-8'))
    stored = next((h['hash_string'] for h in data.get('type_hashes', [])
                   if h.get('type_name') == msgtype), None)
    computed = _rihs01(data['type_description_msg'])
    if stored != computed:
        raise BagError(f'{path}: stored type hash {stored} does not match its description '
                       f'({computed})')
    return computed


def _bag_writer_class():
    """Build rosbags' Writer with what rosbag2 Jazzy adds: ``topic_type_hash``, ``ros_distro``."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string

    class Rosbag2McapWriter(McapWriter):
        def add_connection(self, connection, offered_qos_profiles: str) -> None:
            # rosbag2's MCAP storage: both keys on every channel (a map, sorted by key).
            metadata = io.BytesIO()
            for key, value in (('offered_qos_profiles', offered_qos_profiles),
                               (TYPE_HASH_KEY, connection.digest)):
                write_string(metadata, key)
                write_string(metadata, value)
            self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                         connection.ext.serialization_format,
                                         metadata.getvalue()))
            self.channel_stats[connection.id] = 0
            write_channel(self.chunk.bio, self.channels[-1], self.schemas)

        def close(self, version: int, metadata: str) -> None:
            super().close(version, _with_distro(metadata))

    class BagWriter(Writer):
        STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: Rosbag2McapWriter}

        def __init__(self, path) -> None:
            super().__init__(path, version=9, storage_plugin=StoragePlugin.MCAP)

        def add_connection(self, topic: str, msgtype: str, **kwargs):
            kwargs['rihs01'] = type_hash(msgtype)
            if 'msgdef' not in kwargs:
                kwargs['msgdef'] = kwargs['typestore'].generate_msgdef(msgtype, ros_version=2)[0]
            return super().add_connection(topic, msgtype, **kwargs)

        def close(self) -> None:
            super().close()
            text = self.metapath.read_text(encoding='utf-8')
            tmp = self.metapath.with_suffix('.yaml.tmp')
            tmp.write_text(_with_distro(text), encoding='utf-8')
            tmp.replace(self.metapath)

    return BagWriter


def _with_distro(metadata_text: str) -> str:
    """Set ``ros_distro`` to :data:`ROS_DISTRO` in rosbags' metadata YAML, else leave it as is."""
    lines = metadata_text.split('\n')
    for i, line in enumerate(lines):
        if line.strip() == 'ros_distro: rosbags':
            lines[i] = line.replace('rosbags', ROS_DISTRO)
    return '\n'.join(lines)


def open_writer(bag_dir: str | Path):
    """Open a rosbag2 version 9 MCAP writer (rosbags) for a new ``bag_dir``.

    It writes what rosbag2 Jazzy writes beyond rosbags' defaults: every channel carries the
    ``topic_type_hash`` (see :func:`type_hash`; ``add_connection`` takes it from there, which
    fails loudly for a type without an installed description) and metadata.yaml says
    ``ros_distro: jazzy``. Close it with ``close()``.
    """
    writer = _bag_writer_class()(Path(bag_dir))
    writer.open()
    return writer


def open_chunk_bytes(writer) -> int:
    """Bytes of messages waiting in ``writer``'s open MCAP chunk (in memory, not on disk)."""
    return writer.storage.chunk.bio.tell() if writer.storage is not None else 0


def flush_writer(writer, fsync: bool = True) -> bool:
    """Put everything ``writer`` holds in memory on disk: close the open chunk, flush, fsync.

    Closing a chunk early is valid MCAP (many small chunks, each with its message index).
    ``fsync`` also survives an operating-system crash; a SIGKILL only needs the flush.
    Returns whether there was anything to write.
    """
    storage = writer.storage
    if storage is None or not storage.chunk.bio.tell():
        return False
    storage.close_chunk()
    storage.bio.flush()
    if fsync:
        os.fsync(storage.bio.fileno())
    return True


# --- repair -------------------------------------------------------------------------------

#: Key in custom_data of what ``--reindex`` found: YAML mapping (see :func:`reindex`).
REINDEX_KEY = 'anfitsmc_ros.reindex'
MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_FOOTER = 0x03, 0x04, 0x05, 0x06, 0x02


@dataclass
class McapSchema:
    """An MCAP Schema record."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class McapChannel:
    """An MCAP Channel record (``metadata`` decoded into a dict)."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass
class McapScan:
    """What :func:`scan_mcap` found, record by record."""

    schemas: dict[int, McapSchema]
    channels: dict[int, McapChannel]
    messages: list[tuple[int, int, bytes]]      # (channel id, log time ns, data), file order
    complete: bool                              # the footer was reached
    size_bytes: int                             # of the file
    intact_bytes: int                           # up to the end of the last complete record
    unreadable_chunks: int = 0                  # torn compressed chunks (cannot be decoded)


class _Cut(Exception):
    """The bytes end inside a record."""


class _Cursor:
    def __init__(self, data, pos: int = 0, end: int | None = None):
        self.data, self.pos = data, pos
        self.end = len(data) if end is None else end

    def take(self, size: int):
        if size < 0 or self.pos + size > self.end:
            raise _Cut
        start = self.pos
        self.pos += size
        return self.data[start:self.pos]

    def u16(self) -> int:
        return int.from_bytes(self.take(2), 'little')

    def u32(self) -> int:
        return int.from_bytes(self.take(4), 'little')

    def u64(self) -> int:
        return int.from_bytes(self.take(8), 'little')

    def string(self) -> str:
        return bytes(self.take(self.u32())).decode('utf-8')


def _parse_records(cursor: _Cursor, scan: McapScan, top_level: bool) -> int:
    """Parse records until the cursor's end or a cut; returns the end of the last whole one."""
    intact = cursor.pos
    while cursor.pos < cursor.end:
        opcode = cursor.take(1)[0] if cursor.pos + 9 <= cursor.end else None
        if opcode is None:
            break
        length = cursor.u64()
        if cursor.pos + length > cursor.end:
            if top_level and opcode == _OP_CHUNK:
                intact = _parse_torn_chunk(_Cursor(cursor.data, cursor.pos, cursor.end),
                                           scan) or intact
            break
        body = _Cursor(cursor.data, cursor.pos, cursor.pos + length)
        cursor.pos += length
        try:
            if opcode == _OP_SCHEMA:
                schema = McapSchema(body.u16(), body.string(), body.string(),
                                    bytes(body.take(body.u32())))
                scan.schemas[schema.id] = schema
            elif opcode == _OP_CHANNEL:
                channel_id, schema_id = body.u16(), body.u16()
                topic, encoding = body.string(), body.string()
                meta, meta_end = {}, body.u32()
                items = _Cursor(body.take(meta_end))
                while items.pos < items.end:
                    key = items.string()
                    meta[key] = items.string()
                scan.channels[channel_id] = McapChannel(channel_id, schema_id, topic,
                                                        encoding, meta)
            elif opcode == _OP_MESSAGE:
                channel_id, _sequence, log_time = body.u16(), body.u32(), body.u64()
                body.u64()      # publish time
                scan.messages.append((channel_id, log_time, bytes(body.take(body.end
                                                                            - body.pos))))
            elif opcode == _OP_CHUNK and top_level:
                _parse_chunk(body, scan)
            elif opcode == _OP_FOOTER and top_level:
                scan.complete = True
        except _Cut:
            break       # a record shorter than its own fields: what follows is not trusted
        intact = cursor.pos
    return intact


def _chunk_records(body: _Cursor) -> tuple[str, _Cursor]:
    body.u64(), body.u64(), body.u64(), body.u32()      # times, uncompressed size and CRC
    compression = body.string()
    length = body.u64()
    return compression, _Cursor(body.data, body.pos, min(body.pos + length, body.end))


def _parse_chunk(body: _Cursor, scan: McapScan) -> None:
    compression, records = _chunk_records(body)
    if compression == '':
        _parse_records(records, scan, top_level=False)
        return
    if compression != 'zstd':
        raise BagError(f'MCAP chunk compression {compression!r} is not supported')
    import zstandard
    inner = zstandard.ZstdDecompressor().decompress(bytes(records.take(records.end
                                                                       - records.pos)))
    _parse_records(_Cursor(inner), scan, top_level=False)


def _parse_torn_chunk(body: _Cursor, scan: McapScan) -> int | None:
    """Parse the whole records at the start of a chunk the file ends in (uncompressed ones only).

    Returns the file offset just past the last whole record in it (None: none readable).
    """
    try:
        compression, records = _chunk_records(body)
    except _Cut:
        return None
    if compression:
        scan.unreadable_chunks += 1
        return None
    start = records.pos
    end = _parse_records(records, scan, top_level=False)
    return end if end > start else None


def scan_mcap(path: str | Path) -> McapScan:
    """Read an MCAP file record by record as far as it is intact; never fails on a cut.

    Every complete Message record before the end of the file counts, those inside a torn last
    chunk included (chunks the recorder writes are uncompressed; a torn compressed chunk
    cannot be decoded and is counted in ``unreadable_chunks``). A record cut short ends the
    scan. ``complete`` is True when the footer was reached.

    Raises
    ------
    BagError
        The file does not start like an MCAP file.
    """
    data = Path(path).read_bytes()
    scan = McapScan({}, {}, [], False, len(data), 0)
    if data[:len(MCAP_MAGIC)] != MCAP_MAGIC[:len(data)]:
        raise BagError(f'{path}: not an MCAP file (bad magic)')
    if len(data) < len(MCAP_MAGIC):
        return scan
    intact = _parse_records(_Cursor(memoryview(data), len(MCAP_MAGIC)), scan, top_level=True)
    # Complete = the footer and the closing magic after it: the file as its writer ended it.
    scan.complete = scan.complete and data[intact:] == MCAP_MAGIC
    if scan.complete:
        intact += len(MCAP_MAGIC)
    scan.intact_bytes = intact
    return scan


def reindex(bag_dir: str | Path) -> dict[str, int]:
    """Rebuild a bag from whatever of its MCAP reached the disk; the bag says what it lost.

    Every complete message record before the point where the file ends (see
    :func:`scan_mcap`) is kept, with its schema, channel, offered QoS, type hash and log time;
    a complete MCAP (summary, footer) replaces the old one and ``metadata.yaml`` is written
    last, so a directory with ``metadata.yaml`` is always a complete bag. custom_data keeps
    what the old metadata.yaml had (else the sidecar's flight description) and, for a file
    that did not end in a footer, gets :data:`REINDEX_KEY`: ``{'source_bytes',
    'bytes_discarded', 'footer_found', 'messages_recovered' {topic: n},
    'last_log_time_ns', 'messages_lost' ({topic: n} or 'unknown'),
    'unreadable_chunks'}``. Messages lost are known when the old metadata.yaml gave the
    counts (the file was cut later); they are then added to :data:`LOST_KEY`, and
    :func:`lost_messages` is None when they are unknown (a killed recorder). A complete bag is
    rewritten unchanged (idempotent). Returns the messages per topic now in the bag.
    """
    from rosbags.rosbag2.metadata import parse_qos

    bag_dir = Path(bag_dir)
    mcaps = sorted(bag_dir.glob('*.mcap'))
    if len(mcaps) != 1:
        raise BagError(f'{bag_dir}: expected one .mcap file to reindex, found {len(mcaps)}')
    source = mcaps[0]
    scan = scan_mcap(source)
    old_meta = None
    if (bag_dir / 'metadata.yaml').is_file():
        try:
            old_meta = read_metadata(bag_dir)
        except (BagError, yaml.YAMLError):
            old_meta = None     # a torn metadata.yaml says nothing to rely on
    custom = {str(k): str(v) for k, v in ((old_meta or {}).get('custom_data') or {}).items()}
    info_file = bag_dir / FLIGHT_INFO_FILE
    if FLIGHT_INFO_KEY not in custom and info_file.is_file():
        custom[FLIGHT_INFO_KEY] = info_file.read_text(encoding='utf-8')

    counts = {channel.topic: 0 for _, channel in sorted(scan.channels.items())}
    for channel_id, _, _ in scan.messages:
        counts[scan.channels[channel_id].topic] += 1
    if not scan.complete:
        before = None
        if old_meta is not None:
            before = {e['topic_metadata']['name']: int(e['message_count'])
                      for e in old_meta.get('topics_with_message_count') or []}
        lost: dict | str = 'unknown'
        if before is not None:
            lost = {t: n - counts.get(t, 0) for t, n in before.items() if n > counts.get(t, 0)}
            earlier = yaml.safe_load(custom.get(LOST_KEY, '{}') or '{}') or {}
            total = {t: int(earlier.get(t, 0)) + lost.get(t, 0) for t in {*earlier, *lost}}
            custom[LOST_KEY] = yaml.safe_dump({t: n for t, n in sorted(total.items()) if n}
                                              ) if any(total.values()) else '{}'
        else:
            custom.pop(LOST_KEY, None)
        record = {
            'source_bytes': scan.size_bytes,
            'bytes_discarded': scan.size_bytes - scan.intact_bytes,
            'footer_found': False,
            'messages_recovered': counts,
            'last_log_time_ns': max((t for _, t, _ in scan.messages), default=None),
            'messages_lost': lost,
            'unreadable_chunks': scan.unreadable_chunks,
        }
        custom[REINDEX_KEY] = yaml.safe_dump(record, sort_keys=False)

    # Written under the bag's own name (the MCAP embeds its file name) in a scratch folder.
    scratch = bag_dir.parent / f'.{bag_dir.name}.reindex'
    if scratch.exists():
        shutil.rmtree(scratch)
    scratch.mkdir()
    work = scratch / source.stem
    writer = open_writer(work)
    for key, value in custom.items():
        writer.set_custom_data(key, value)
    connections = {}
    for channel_id, channel in sorted(scan.channels.items()):
        schema = scan.schemas.get(channel.schema_id)
        if schema is None:
            raise BagError(f'{source}: channel {channel.topic!r} has no schema record')
        hash_text = channel.metadata.get(TYPE_HASH_KEY) or type_hash(schema.name)
        connections[channel_id] = writer.add_connection(
            channel.topic, schema.name, msgdef=schema.data.decode('utf-8'),
            serialization_format=channel.message_encoding,
            offered_qos_profiles=parse_qos(channel.metadata.get('offered_qos_profiles', '')))
        if hash_text != connections[channel_id].digest:
            raise BagError(f'{source}: channel {channel.topic!r} has type hash {hash_text}, '
                           f'the installed {schema.name} has {connections[channel_id].digest}')
    for channel_id, log_time, data in scan.messages:
        writer.write(connections[channel_id], log_time, data)
    writer.close()
    rebuilt = work / source.name
    # The MCAP first, then metadata.yaml: a bag with metadata.yaml is always a complete one.
    rebuilt.replace(source)
    (work / 'metadata.yaml').replace(bag_dir / 'metadata.yaml')
    shutil.rmtree(scratch)
    return counts


def reindex_record(bag_dir: str | Path) -> dict | None:
    """Return what ``--reindex`` recorded about a torn bag (see :func:`reindex`), or None."""
    text = (read_metadata(bag_dir).get('custom_data') or {}).get(REINDEX_KEY)
    return yaml.safe_load(text) if text else None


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
            print('  lost: ' + ('unknown' if lost is None else str(lost or 'none')))
            record = reindex_record(bag_dir)
            if record:
                print(f"  repaired: {record['bytes_discarded']} of {record['source_bytes']} "
                      f"bytes discarded, last complete message at "
                      f"{record['last_log_time_ns']} ns")
    except BagError as err:
        print(f'error: {err}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
