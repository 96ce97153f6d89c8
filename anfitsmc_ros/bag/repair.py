# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Repair of a bag whose recorder was killed: a record-by-record MCAP scan and ``--reindex``."""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import yaml

from anfitsmc_ros.bag.info import FLIGHT_INFO_FILE, FLIGHT_INFO_KEY, LOST_KEY, BagError
from anfitsmc_ros.bag.read import parse_bag_yaml, read_metadata, topic_counts
from anfitsmc_ros.bag.write import TYPE_HASH_KEY, open_writer, type_hash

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


class _Damaged(Exception):
    """A whole record whose content is not MCAP (scan_mcap names the file)."""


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
        start = self.pos
        try:
            return bytes(self.take(self.u32())).decode('utf-8')
        except UnicodeDecodeError:
            raise _Damaged(f'a string at byte {start} is not UTF-8') from None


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
                channel_id = body.u16()
                body.u32()      # sequence
                log_time = body.u64()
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
    try:
        inner = zstandard.ZstdDecompressor().decompress(bytes(records.take(records.end
                                                                           - records.pos)))
    except zstandard.ZstdError as err:
        raise _Damaged(f'a zstd chunk at byte {body.pos} cannot be decompressed ({err})') \
            from None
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
    if not Path(path).is_file():
        raise BagError(f'{path}: not a file')
    data = Path(path).read_bytes()
    scan = McapScan({}, {}, [], False, len(data), 0)
    if data[:len(MCAP_MAGIC)] != MCAP_MAGIC[:len(data)]:
        raise BagError(f'{path}: not an MCAP file (bad magic)')
    if len(data) < len(MCAP_MAGIC):
        return scan
    try:
        intact = _parse_records(_Cursor(memoryview(data), len(MCAP_MAGIC)), scan,
                                top_level=True)
    except _Damaged as err:
        raise BagError(f'{path}: damaged MCAP: {err}') from None
    undeclared = sorted({c for c, _, _ in scan.messages} - set(scan.channels))
    if undeclared:
        raise BagError(f'{path}: damaged MCAP: messages on channel ids {undeclared} that no '
                       'Channel record declares')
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
    old_custom = (old_meta or {}).get('custom_data') or {}
    custom = {str(k): str(v) for k, v in old_custom.items()} \
        if isinstance(old_custom, dict) else {}
    info_file = bag_dir / FLIGHT_INFO_FILE
    if FLIGHT_INFO_KEY not in custom and info_file.is_file():
        try:
            custom[FLIGHT_INFO_KEY] = info_file.read_text(encoding='utf-8')
        except UnicodeDecodeError:
            pass        # a damaged sidecar: the bag is rebuilt without a flight description

    counts = {channel.topic: 0 for _, channel in sorted(scan.channels.items())}
    for channel_id, _, _ in scan.messages:
        counts[scan.channels[channel_id].topic] += 1
    if not scan.complete:
        before = None
        if old_meta is not None:
            try:
                before = topic_counts(bag_dir)
            except BagError:
                before = None   # counts that cannot be read say nothing of what was lost
        lost: dict | str = 'unknown'
        if before is not None:
            lost = {t: n - counts.get(t, 0) for t, n in before.items() if n > counts.get(t, 0)}
            try:
                earlier = parse_bag_yaml(custom.get(LOST_KEY, '{}') or '{}') or {}
                earlier = {str(t): int(n) for t, n in earlier.items()}
            except (yaml.YAMLError, AttributeError, TypeError, ValueError):
                earlier = {}    # a junk count is no count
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

    # The bag's own files are replaced: refuse before writing anything when they cannot be.
    if not os.access(bag_dir, os.W_OK | os.X_OK) or not os.access(source, os.W_OK):
        raise BagError(f'{bag_dir}: cannot rewrite the bag there (read-only); copy it to a '
                       'writable folder and reindex the copy')
    profiles = {}
    for channel_id, channel in sorted(scan.channels.items()):
        schema = scan.schemas.get(channel.schema_id)
        if schema is None:
            raise BagError(f'{source}: channel {channel.topic!r} has no schema record')
        try:
            schema.data.decode('utf-8')
            profiles[channel_id] = parse_qos(channel.metadata.get('offered_qos_profiles', ''))
        except Exception as err:    # rosbags' parser: YAML, key and type errors alike
            raise BagError(f'{source}: channel {channel.topic!r}: unreadable schema or '
                           f'offered_qos_profiles ({type(err).__name__}: {err})') from None
    # Written under the bag's own name (the MCAP embeds its file name) in a scratch folder,
    # which is gone afterwards whatever happens.
    scratch = bag_dir.parent / f'.{bag_dir.name}.reindex'
    if scratch.exists():
        shutil.rmtree(scratch)
    scratch.mkdir()
    try:
        _rewrite(scan, source, scratch / source.stem, custom, profiles, bag_dir)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return counts


def _rewrite(scan: McapScan, source: Path, work: Path, custom: dict, profiles: dict,
             bag_dir: Path) -> None:
    """Write the scanned records as a complete bag in ``work``, then move it over the old one."""
    writer = open_writer(work)
    for key, value in custom.items():
        writer.set_custom_data(key, value)
    connections = {}
    for channel_id, channel in sorted(scan.channels.items()):
        schema = scan.schemas[channel.schema_id]
        hash_text = channel.metadata.get(TYPE_HASH_KEY) or type_hash(schema.name)
        connections[channel_id] = writer.add_connection(
            channel.topic, schema.name, msgdef=schema.data.decode('utf-8'),
            serialization_format=channel.message_encoding,
            offered_qos_profiles=profiles[channel_id])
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


def reindex_record(bag_dir: str | Path) -> dict | None:
    """Return what ``--reindex`` recorded about a torn bag (see :func:`reindex`), or None."""
    text = (read_metadata(bag_dir).get('custom_data') or {}).get(REINDEX_KEY)
    return parse_bag_yaml(text) if text else None
