# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Writing bags as rosbag2 (Jazzy) writes them: MCAP writer, type hashes, flushing, distro."""
from __future__ import annotations

import functools
import hashlib
import io
import json
import os
import sys
from pathlib import Path

import numpy as np
import yaml

from anfitsmc_ros.bag.info import (
    DISTURBANCE_TOPIC,
    FLIGHT_INFO_FILE,
    FLIGHT_INFO_KEY,
    INTERNALS_TOPIC,
    BagError,
)
from anfitsmc_ros.bag.read import _typestore, log_to_internals
from anfitsmc_ros.core.internals import INTERNALS_LAYOUT
from anfitsmc_ros.core.timebase import NS_PER_S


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
