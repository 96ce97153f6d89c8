# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Reading flights back from bag files, the flight description, and repairing torn bags."""
from __future__ import annotations

import io
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from anfitsmc_ros import bag
from anfitsmc_ros.core.internals import INTERNALS_LAYOUT
from anfitsmc_ros.core.scenario import load_scenario

from flight_publisher import synthetic_fields, synthetic_internals

REPO = Path(__file__).resolve().parents[1]
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
ARRAY = 'std_msgs/msg/Float64MultiArray'


def write_arrays(bag_dir: Path, topics: dict[str, list[tuple[list, np.ndarray]]]) -> None:
    """Write a bag of Float64MultiArray messages: ``{topic: [(layout [(label, size)], data)]}``."""
    types = TYPESTORE.types
    with Writer(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for topic, messages in topics.items():
            conn = writer.add_connection(topic, ARRAY, typestore=TYPESTORE)
            for k, (layout, data) in enumerate(messages):
                dims = [types['std_msgs/msg/MultiArrayDimension'](label=n, size=s, stride=s)
                        for n, s in layout]
                msg = types[ARRAY](layout=types['std_msgs/msg/MultiArrayLayout'](
                    dim=dims, data_offset=0), data=np.asarray(data, dtype=float))
                writer.write(conn, k * 4_000_000, TYPESTORE.serialize_cdr(msg, ARRAY))


def test_flight_info_of_the_paper_scenario_round_trips_through_recorder_parameters():
    scenario = load_scenario(REPO / 'config' / 'scenarios' / 'paper.yaml')
    info = bag.flight_info(scenario, 'anfitsmc')
    assert info['phases_s'] == [[0.0, 5.0], [5.0, 10.0], [10.0, 20.0]]
    assert info['events'] == [{'t_s': 5.0, 'label': 'disturbance'},
                              {'t_s': 10.0, 'label': 'disturbance'}]
    assert info['control_rate_hz'] == 250.0 and info['duration_s'] == 20.0
    args = bag.recorder_parameters(info)
    # ROS reads each -p value as YAML: do the same and rebuild the description.
    values = {}
    for flag, assignment in zip(args[::2], args[1::2]):
        assert flag == '-p'
        name, value = assignment.split(':=', 1)
        values[name.removeprefix('flight.')] = yaml.safe_load(value)
    assert isinstance(values['phases_s'][0], float)
    assert bag.make_flight_info(**values) == info


def test_make_flight_info_refuses_unpaired_values():
    with pytest.raises(ValueError, match='phases_s'):
        bag.make_flight_info(phases_s=[0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match='event_labels'):
        bag.make_flight_info(event_times_s=[1.0, 2.0], event_labels=['a'])
    with pytest.raises(ValueError, match='finite'):
        bag.make_flight_info(phases_s=[0.0, float('nan')])


def test_internals_are_read_by_label_whatever_the_wire_order(tmp_path):
    times = np.arange(50) * 0.004
    fields = synthetic_fields(times)
    shuffled = list(reversed(INTERNALS_LAYOUT)) + [('extra_field', 2)]
    messages = []
    for k in range(len(times)):
        data = np.concatenate([fields[n][k].reshape(s) for n, s in shuffled[:-1]] + [[7.0, 8.0]])
        messages.append((shuffled, data))
    write_arrays(tmp_path / 'shuffled', {'/uav1/controller/internals': messages})
    assert_allclose(bag.read_internals(tmp_path / 'shuffled'), synthetic_internals(times),
                    rtol=0, atol=0)
    log = bag.read_flight_log(tmp_path / 'shuffled')
    assert_allclose(log.stamp_s, times, rtol=0, atol=0)
    assert_allclose(log.k_hat, fields['k_hat'], rtol=0, atol=0)


def test_missing_field_and_ambiguous_topic_are_named(tmp_path):
    layout = [(n, s) for n, s in INTERNALS_LAYOUT if n != 'sigma_hat']
    size = sum(s for _, s in layout)
    write_arrays(tmp_path / 'missing', {'/controller/internals': [(layout, np.zeros(size))]})
    with pytest.raises(bag.BagError, match="'sigma_hat'"):
        bag.read_internals(tmp_path / 'missing')
    full = synthetic_internals(np.zeros(1))[0]
    write_arrays(tmp_path / 'two', {'/a/controller/internals': [(INTERNALS_LAYOUT, full)],
                                    '/b/controller/internals': [(INTERNALS_LAYOUT, full)]})
    with pytest.raises(bag.BagError, match='ambiguous'):
        bag.read_internals(tmp_path / 'two')
    assert_allclose(bag.read_internals(tmp_path / 'two', '/b/controller/internals'), [full])
    with pytest.raises(bag.BagError, match='no topic'):
        bag.read_messages(tmp_path / 'two', 'odom')
    with pytest.raises(bag.BagError, match='not a bag directory'):
        bag.read_internals(tmp_path / 'nowhere')


def test_motor_faults_are_read_by_their_labels_and_absent_ones_are_none(tmp_path):
    # Written in another order than plant_sim's: the labels, not the order, place the fields.
    layout = [('stuck_speed_radps', 4), ('stamp_s', 1), ('motor_effectiveness', 4)]
    rows = [[np.nan, np.nan, 350.0, np.nan, 0.0, 1.0, 0.5, 1.0, 1.0],
            [np.nan, np.nan, np.nan, np.nan, 0.004, 1.0, 1.0, 1.0, 0.25]]
    write_arrays(tmp_path / 'faults', {'/uav1/plant/motor_faults': [(layout, r) for r in rows]})
    truth = bag.read_motor_faults(tmp_path / 'faults')
    assert_allclose(truth.t_s, [0.0, 0.004], rtol=0, atol=0)
    assert_allclose(truth.effectiveness, [[1.0, 0.5, 1.0, 1.0], [1.0, 1.0, 1.0, 0.25]])
    assert truth.stuck_speed_radps[0, 2] == 350.0
    assert np.isnan(truth.stuck_speed_radps[1]).all()
    assert truth.faulty().tolist() == [[False, True, True, False], [False, False, False, True]]

    write_arrays(tmp_path / 'short', {'/plant/motor_faults': [(layout[1:], rows[0][4:])]})
    with pytest.raises(bag.BagError, match="'stuck_speed_radps' .* is missing"):
        bag.read_motor_faults(tmp_path / 'short')
    write_arrays(tmp_path / 'none', {'/controller/internals': []})
    assert bag.read_motor_faults(tmp_path / 'none') is None


def test_reindex_recovers_the_whole_chunks_of_a_torn_file(tmp_path):
    times = np.arange(6000) * 0.004
    info = {'scenario': 'synthetic', 'controller': 'tsmc', 'phases_s': [[0.0, 24.0]]}
    bag_dir = bag.write_internals_bag(tmp_path / 'flight', synthetic_internals(times), info,
                                      disturbance=np.ones((len(times), 6)))
    mcap_path = bag_dir / 'flight.mcap'
    complete = mcap_path.read_bytes()
    scan = bag.scan_mcap(mcap_path)
    assert scan.complete and len(scan.messages) == 12000
    assert scan.intact_bytes == scan.size_bytes == len(complete)

    # Idempotent on a complete bag, custom_data included.
    before = bag.read_metadata(bag_dir)
    assert bag.reindex(bag_dir) == {'/controller/internals': 6000, '/plant/disturbance': 6000}
    after = bag.read_metadata(bag_dir)
    assert after['custom_data'] == before['custom_data']
    assert after['topics_with_message_count'] == before['topics_with_message_count']
    assert_allclose(bag.read_internals(bag_dir), synthetic_internals(times), rtol=0, atol=0)

    # A writer killed mid-chunk: the file stops part-way and metadata.yaml was never written.
    torn = tmp_path / 'torn'
    torn.mkdir()
    (torn / 'torn.mcap').write_bytes(complete[:int(len(complete) * 0.6)])
    shutil.copy(bag_dir / bag.FLIGHT_INFO_FILE, torn / bag.FLIGHT_INFO_FILE)
    scan = bag.scan_mcap(torn / 'torn.mcap')
    survived = scan.messages
    assert not scan.complete and 0 < len(survived) < 12000
    with pytest.raises(bag.BagError, match='--reindex'):
        bag.read_flight(torn)
    counts = bag.reindex(torn)
    assert sum(counts.values()) == len(survived)
    stack = bag.read_internals(torn)
    assert len(stack) == counts['/controller/internals']
    assert_allclose(stack, synthetic_internals(times[:len(stack)]), rtol=0, atol=0)
    assert bag.read_flight_info(torn) == info
    assert bag.lost_messages(torn) is None
    assert bag.read_metadata(torn)['relative_file_paths'] == ['torn.mcap']
    assert sorted(p.name for p in tmp_path.iterdir()) == ['flight', 'torn']


def test_reindex_refuses_what_is_not_an_mcap_and_empties_what_holds_nothing(tmp_path):
    with pytest.raises(bag.BagError, match='one .mcap'):
        bag.reindex(tmp_path)
    (tmp_path / 'x.mcap').write_bytes(b'PK\x03\x04 a zip file')
    with pytest.raises(bag.BagError, match='not an MCAP file'):
        bag.reindex(tmp_path)
    # Only the magic reached the disk: an empty, valid bag that says so.
    (tmp_path / 'x.mcap').write_bytes(b'\x89MCAP0\r\n')
    assert bag.reindex(tmp_path) == {}
    assert bag.topic_counts(tmp_path) == {}
    record = bag.reindex_record(tmp_path)
    assert record['messages_recovered'] == {} and record['messages_lost'] == 'unknown'
    assert record['bytes_discarded'] == 0 and record['last_log_time_ns'] is None


# --- every cut point -------------------------------------------------------------------------

def _write_chunked_bag(bag_dir: Path, steps: int, chunk_messages: int) -> None:
    """Write a short two-topic flight in many small chunks, as the recorder flushes them."""
    types = TYPESTORE.types
    writer = bag.open_writer(bag_dir)
    internals = writer.add_connection('/controller/internals', ARRAY, typestore=TYPESTORE)
    clock = writer.add_connection('/clock', 'rosgraph_msgs/msg/Clock', typestore=TYPESTORE)
    stack = synthetic_internals(np.arange(steps) * 0.004)
    dims = [types['std_msgs/msg/MultiArrayDimension'](label=n, size=s, stride=s)
            for n, s in INTERNALS_LAYOUT]
    layout = types['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=0)
    written = 0
    for k, row in enumerate(stack):
        t_ns = k * 4_000_000
        stamp = types['builtin_interfaces/msg/Time'](sec=0, nanosec=t_ns)
        writer.write(clock, t_ns, TYPESTORE.serialize_cdr(
            types['rosgraph_msgs/msg/Clock'](clock=stamp), 'rosgraph_msgs/msg/Clock'))
        writer.write(internals, t_ns, TYPESTORE.serialize_cdr(
            types[ARRAY](layout=layout, data=row.copy()), ARRAY))
        written += 2
        if written % chunk_messages == 0:
            bag.flush_writer(writer, fsync=False)
    writer.close()


def _message_ends(mcap_path: Path) -> list[tuple[int, str, bytes]]:
    """``(file offset just past the record, topic, data)`` of every message, from the index.

    Independent of ``bag.scan_mcap``: the mcap library's summary (chunk indexes) and each
    chunk's message index, as the writer recorded them, place every message record.
    """
    from mcap.reader import make_reader
    from mcap.records import MessageIndex
    raw = mcap_path.read_bytes()
    with mcap_path.open('rb') as stream:
        summary = make_reader(stream).get_summary()
    topics = {cid: ch.topic for cid, ch in summary.channels.items()}
    ends = []
    for chunk in summary.chunk_indexes:
        # opcode, length, 3 x u64 times/size, u32 crc, compression string, u64 records length
        records_start = (chunk.chunk_start_offset + 1 + 8 + 3 * 8 + 4 + 4
                         + len(chunk.compression) + 8)
        index_bytes = raw[chunk.chunk_start_offset + chunk.chunk_length:][
            :chunk.message_index_length]
        for index in _records(index_bytes):
            assert isinstance(index, MessageIndex)
            for _, offset in index.records:
                start = records_start + offset
                length = int.from_bytes(raw[start + 1:start + 9], 'little')
                data = raw[start + 9 + 2 + 4 + 8 + 8:start + 9 + length]
                ends.append((start + 9 + length, topics[index.channel_id], data))
    return sorted(ends)


def _records(data: bytes) -> list:
    """Parse a run of MCAP records (no magic, no footer) into records, by the mcap library."""
    from mcap.exceptions import EndOfFile
    from mcap.stream_reader import StreamReader
    records = []
    try:
        for record in StreamReader(io.BytesIO(data), skip_magic=True).records:
            records.append(record)
    except EndOfFile:
        pass
    return records


def test_reindex_of_every_cut_point_recovers_exactly_the_complete_messages(tmp_path):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    original = tmp_path / 'original'
    _write_chunked_bag(original, steps=24, chunk_messages=10)
    mcap_bytes = (original / 'original.mcap').read_bytes()
    metadata = (original / 'metadata.yaml').read_text()
    ends = _message_ends(original / 'original.mcap')
    assert len(ends) == 48
    size = len(mcap_bytes)
    # Every offset of the header and schemas and of the last 200 bytes (summary, footer), a
    # stride through the chunks in between (a prime, so it lands everywhere in a record).
    cuts = sorted(set(range(0, 64)) | set(range(64, size - 200, 131)) | set(range(size - 200,
                                                                                  size)))
    torn = tmp_path / 'cut'
    for n, cut in enumerate(cuts):
        if torn.exists():
            shutil.rmtree(torn)
        torn.mkdir()
        (torn / 'cut.mcap').write_bytes(mcap_bytes[:cut])
        (torn / 'metadata.yaml').write_text(metadata)    # the bag was complete, then cut
        expected = [(topic, data) for end, topic, data in ends if end <= cut]
        counts = bag.reindex(torn)
        want = {t: sum(1 for topic, _ in expected if topic == t)
                for t in ('/controller/internals', '/clock')}
        assert {t: n for t, n in counts.items() if n} == {t: n for t, n in want.items() if n}, cut
        assert bag.topic_counts(torn) == counts, cut
        record = bag.reindex_record(torn)
        assert record['messages_recovered'] == counts, cut
        assert record['source_bytes'] == cut
        last_end = max((end for end, _, _ in ends if end <= cut), default=0)
        assert 0 <= record['bytes_discarded'] <= cut - last_end, cut
        lost = {t: 24 - want[t] for t in want if want[t] < 24}
        assert record['messages_lost'] == lost, cut
        assert bag.lost_messages(torn) == lost, cut
        if n % 25 == 0 or cut > size - 40:
            with (torn / 'cut.mcap').open('rb') as stream:
                rebuilt = [(ch.topic, bytes(m.data))
                           for _, ch, m in make_reader(stream).iter_messages(log_time_order=False)]
            assert sorted(rebuilt) == sorted(expected), cut
            with AnyReader([torn], default_typestore=TYPESTORE) as reader:
                assert sum(1 for _ in reader.messages()) == len(expected), cut
