# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``python -m anfitsmc_ros.bag`` on damaged bags: one line naming the problem, exit 2, no trace.

The MCAP files are built record by record here, so each damage is exactly one defect in an
otherwise valid file (a control case checks the builder itself gives a bag that reindexes).
"""
from __future__ import annotations

import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MAGIC = b'\x89MCAP0\r\n'
STRING_TYPE = 'std_msgs/msg/String'
#: CDR of std_msgs/String 'hi': encapsulation header, length 3, 'hi\0'.
HI_CDR = b'\x00\x01\x00\x00' + struct.pack('<I', 3) + b'hi\x00'


def _text(value: bytes) -> bytes:
    return struct.pack('<I', len(value)) + value


def _record(opcode: int, body: bytes) -> bytes:
    return bytes([opcode]) + struct.pack('<Q', len(body)) + body


def schema(schema_id: int = 1, name: bytes = STRING_TYPE.encode(),
           data: bytes = b'string data') -> bytes:
    return _record(0x03, struct.pack('<H', schema_id) + _text(name) + _text(b'ros2msg')
                   + _text(data))


def channel(channel_id: int = 1, topic: bytes = b'/chatter', qos: bytes = b'') -> bytes:
    meta = _text(b'offered_qos_profiles') + _text(qos) if qos else b''
    return _record(0x04, struct.pack('<HH', channel_id, 1) + _text(topic) + _text(b'cdr')
                   + _text(meta))


def message(channel_id: int = 1, log_time_ns: int = 1000) -> bytes:
    return _record(0x05, struct.pack('<HIQQ', channel_id, 0, log_time_ns, log_time_ns)
                   + HI_CDR)


def chunk(records: bytes, compression: bytes = b'') -> bytes:
    return _record(0x06, struct.pack('<QQQI', 0, 0, len(records), 0) + _text(compression)
                   + struct.pack('<Q', len(records)) + records)


def footer() -> bytes:
    return _record(0x02, struct.pack('<QQI', 0, 0, 0)) + MAGIC


def write_bag(bag_dir: Path, records: bytes) -> Path:
    bag_dir.mkdir(parents=True)
    path = bag_dir / 'flight.mcap'
    path.write_bytes(MAGIC + records + footer())
    return path


def bag_cli(*args: str, user: int | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, '-m', 'anfitsmc_ros.bag', *args], env=env,
                          capture_output=True, text=True, timeout=120,
                          user=user)


def assert_refused(result: subprocess.CompletedProcess, *named: str) -> None:
    assert result.returncode == 2, result.stdout + result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith('python -m anfitsmc_ros.bag: error: '), lines[0]
    for text in named:
        assert text in lines[0], lines[0]


def test_the_builder_makes_a_bag_that_reindexes(tmp_path):
    # Control: the same records without the damage are a bag --reindex rebuilds.
    write_bag(tmp_path / 'ok', chunk(schema() + channel() + message() + message(log_time_ns=2)))
    result = bag_cli('--reindex', str(tmp_path / 'ok'))
    assert result.returncode == 0, result.stderr
    assert '/chatter: 2' in result.stdout
    assert not list(tmp_path.glob('.*.reindex'))


@pytest.mark.parametrize('what, records, named', [
    ('non-UTF-8 topic', chunk(schema() + channel(topic=b'/ch\xffter') + message()),
     'not UTF-8'),
    ('message on an undeclared channel', chunk(schema() + channel() + message(channel_id=7)),
     'channel ids [7]'),
    ('garbage zstd chunk', chunk(b'\x28\xb5\x2f\xfd garbage, not zstd', b'zstd'),
     'cannot be decompressed'),
    ('garbage offered_qos_profiles',
     chunk(schema() + channel(qos=b'- {history: [unclosed') + message()),
     "channel '/chatter'"),
    ('non-UTF-8 schema', chunk(schema(data=b'string \xff') + channel() + message()),
     "channel '/chatter'"),
], ids=lambda value: value if isinstance(value, str) and ' ' in value else '')
def test_reindex_of_a_damaged_mcap_names_the_damage(tmp_path, what, records, named):
    path = write_bag(tmp_path / 'bag', records)
    assert_refused(bag_cli('--reindex', str(path.parent)), str(path), named)
    # Nothing written beside the bag, and the bag itself untouched.
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']
    assert sorted(p.name for p in path.parent.iterdir()) == ['flight.mcap']


def test_an_mcap_that_is_a_folder_is_named(tmp_path):
    (tmp_path / 'bag' / 'flight.mcap').mkdir(parents=True)
    assert_refused(bag_cli('--reindex', str(tmp_path / 'bag')), 'flight.mcap', 'not a file')


def test_junk_metadata_is_named_and_reindex_rebuilds_it(tmp_path):
    path = write_bag(tmp_path / 'bag', chunk(schema() + channel() + message()))
    for junk in (b'{unclosed: [', b'\xff\xfe not text', b'- just\n- a list\n',
                 b'rosbag2_bagfile_information: {topics_with_message_count: 3}'):
        (path.parent / 'metadata.yaml').write_bytes(junk)
        assert_refused(bag_cli(str(path.parent)), 'metadata.yaml')
        # The MCAP is whole: --reindex writes a good metadata.yaml over the junk one.
        result = bag_cli('--reindex', str(path.parent))
        assert result.returncode == 0, result.stderr
        assert '/chatter: 1' in result.stdout


def test_a_reindex_that_cannot_put_its_files_in_place_leaves_no_scratch_folder(tmp_path):
    # A metadata.yaml that is a folder with files in it: the rebuilt one cannot be renamed over
    # it (as with a read-only bag folder). The failure is named, and the scratch folder gone.
    path = write_bag(tmp_path / 'bag', chunk(schema() + channel() + message()))
    (path.parent / 'metadata.yaml').mkdir()
    (path.parent / 'metadata.yaml' / 'x').write_text('x')
    assert_refused(bag_cli('--reindex', str(path.parent)), 'metadata.yaml')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']
