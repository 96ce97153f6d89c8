# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The recorder against real publishers over DDS: complete bags, signals, what SIGKILL leaves."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from numpy.testing import assert_allclose
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from anfitsmc_ros import bag
from anfitsmc_ros.core.internals import INTERNALS_SIZE
from anfitsmc_ros.nodes.recorder import TAKE_BURST

from flight_publisher import PHASES_S, synthetic_internals

REPO = Path(__file__).resolve().parents[1]
PUBLISHER = Path(__file__).resolve().parent / 'flight_publisher.py'
PERIOD_S = 0.004
FLIGHT_INFO = {'scenario': 'synthetic', 'controller': 'anfitsmc', 'phases_s': PHASES_S,
               'events': [{'t_s': 0.8, 'label': 'disturbance'}]}
TYPES = {
    'odom': 'nav_msgs/msg/Odometry', 'reference': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    'cmd_wrench': 'geometry_msgs/msg/WrenchStamped',
    'cmd_attitude': 'geometry_msgs/msg/QuaternionStamped',
    'controller/internals': 'std_msgs/msg/Float64MultiArray',
    'plant/disturbance': 'geometry_msgs/msg/AccelStamped',
    'plant/motor_speeds': 'std_msgs/msg/Float64MultiArray',
    'plant/motor_faults': 'std_msgs/msg/Float64MultiArray',
    '/clock': 'rosgraph_msgs/msg/Clock', '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    'bridge/state': 'std_msgs/msg/String',
}


def start_recorder(env, bag_dir: Path, *ros_args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, '-m', 'anfitsmc_ros.nodes.recorder', '--ros-args',
         '--params-file', str(REPO / 'config' / 'recorder.yaml'),
         '-p', f'output_dir:={bag_dir}', '-p', 'use_sim_time:=true',
         '-p', 'flush_period_s:=0.2', *bag.recorder_parameters(FLIGHT_INFO), *ros_args],
        env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def start_publisher(env, steps: int, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(PUBLISHER), '--steps', str(steps), *args],
                            env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def publisher_counts(proc: subprocess.Popen) -> dict[str, int]:
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])['counts']


def stop(proc: subprocess.Popen, signum=signal.SIGINT) -> str:
    proc.send_signal(signum)
    out, _ = proc.communicate(timeout=60)
    return out


def flushed_internals(mcap_path: Path) -> int:
    """Internals messages already on disk, read the way a crash survivor would be read."""
    if not mcap_path.exists():
        return 0
    scan = bag.scan_mcap(mcap_path)
    ids = {cid for cid, ch in scan.channels.items() if ch.topic.endswith('controller/internals')}
    return sum(1 for cid, _, _ in scan.messages if cid in ids)


def wait_flushed(mcap_path: Path, count: int, proc: subprocess.Popen) -> None:
    while flushed_internals(mcap_path) < count:
        assert proc.poll() is None, proc.stdout.read()
        time.sleep(0.1)


def anyreader_messages(bag_dir: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    with AnyReader([bag_dir], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t_ns, reader.deserialize(raw, conn.msgtype)))
    return out


def mcap_messages(bag_dir: Path) -> dict[str, list]:
    """Read a bag independently: with mcap's own indexed reader and its ROS 2 CDR decoder."""
    out: dict[str, list] = {}
    (path,) = bag_dir.glob('*.mcap')
    with path.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary is not None, 'MCAP has no summary section'
        for schema in summary.schemas.values():
            assert schema.encoding == 'ros2msg' and schema.data, schema.name
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert channel.message_encoding == 'cdr'
            out.setdefault(channel.topic, []).append((message.log_time, decoded, schema.name))
    return out


#: RMW_DURATION_INFINITE as rmw_time_t, which rosbag2 writes for an infinite duration.
INFINITE = {'sec': 9223372036, 'nsec': 854775807}


def shipped_type_hash(msgtype: str) -> str:
    """Read the RIHS01 hash the message package ships in ``share/<pkg>/msg/<Name>.json``."""
    package, kind, name = msgtype.split('/')
    data = json.loads((Path(sys.prefix) / 'share' / package / kind / f'{name}.json').read_text())
    (hash_string,) = [h['hash_string'] for h in data['type_hashes']
                      if h['type_name'] == msgtype]
    return hash_string


def mcap_channels_and_metadata(bag_dir: Path) -> tuple[dict, dict]:
    """Channel metadata per topic and the MCAP metadata records, read by the mcap library."""
    (path,) = bag_dir.glob('*.mcap')
    with path.open('rb') as stream:
        reader = make_reader(stream)
        channels = {ch.topic: dict(ch.metadata) for ch in reader.get_summary().channels.values()}
        records = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return channels, records


def check_internals_prefix(stack: np.ndarray) -> None:
    """``stack`` is the publisher's first len(stack) steps: in order, nothing missing."""
    assert stack.shape[1] == INTERNALS_SIZE
    times = np.arange(len(stack)) * PERIOD_S
    assert_allclose(stack, synthetic_internals(times), rtol=0, atol=1e-12)


def test_flight_is_recorded_in_full_and_read_back_by_two_readers(ros_env, tmp_path):
    bag_dir = tmp_path / 'flight'
    recorder = start_recorder(ros_env, bag_dir, '-r', '__ns:=/uav1')
    publisher = start_publisher(ros_env, 500, '--namespace', 'uav1', '--bridge-state')
    published = publisher_counts(publisher)
    log = stop(recorder)
    assert recorder.returncode == 0, log
    assert set(published) == {'/uav1/' + t if not t.startswith('/') else t for t in TYPES}

    meta = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'mcap'
    assert meta['version'] == 9
    assert meta['relative_file_paths'] == ['flight.mcap']
    assert (bag_dir / 'flight.mcap').stat().st_size > 0
    topics = {e['topic_metadata']['name']: e for e in meta['topics_with_message_count']}
    assert {name: e['message_count'] for name, e in topics.items()} == published
    assert meta['message_count'] == sum(published.values())
    typestore = get_typestore(Stores.ROS2_JAZZY)
    for name, entry in topics.items():
        relative = name.removeprefix('/uav1/')
        metadata = entry['topic_metadata']
        assert metadata['type'] == TYPES[relative if relative in TYPES else name]
        assert metadata['serialization_format'] == 'cdr'
        assert metadata['type_description_hash'] == typestore.hash_rihs01(metadata['type'])
        (qos,) = metadata['offered_qos_profiles']
        assert qos['reliability'] == 'reliable'
        assert qos['durability'] == ('transient_local' if relative in ('reference', 'bridge/state')
                                     else 'volatile')
        # What the publishers offer (DDS resolves the defaults), as rosbag2 Jazzy writes it.
        assert qos['liveliness'] == 'automatic'
        for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            assert qos[key] == INFINITE, (name, key)
        assert metadata['type_description_hash'] == shipped_type_hash(metadata['type'])
    assert meta['ros_distro'] == 'jazzy'
    assert yaml.safe_load(meta['custom_data'][bag.FLIGHT_INFO_KEY]) == FLIGHT_INFO
    assert bag.lost_messages(bag_dir) == {}
    assert bag.read_flight_info(bag_dir) == FLIGHT_INFO

    channels, records = mcap_channels_and_metadata(bag_dir)
    for name, entry in topics.items():
        metadata = entry['topic_metadata']
        assert channels[name]['topic_type_hash'] == metadata['type_description_hash']
        assert yaml.safe_load(channels[name]['offered_qos_profiles']) == metadata[
            'offered_qos_profiles']
    assert yaml.safe_load(records['rosbag2']['serialized_metadata'])['ros_distro'] == 'jazzy'

    first = anyreader_messages(bag_dir)
    second = mcap_messages(bag_dir)
    assert {t: len(m) for t, m in first.items()} == published
    assert {t: len(m) for t, m in second.items()} == published

    stack_a = np.array([m.data for _, m in first['/uav1/controller/internals']])
    stack_b = np.array([list(m.data) for _, m, _ in second['/uav1/controller/internals']])
    check_internals_prefix(stack_a)
    assert_allclose(stack_b, stack_a, rtol=0, atol=0)
    labels = [d.label for d in second['/uav1/controller/internals'][0][1].layout.dim]
    assert labels[:2] == ['stamp_s', 'position_desired_m']
    # bridge/state was discovered (type and QoS from its publisher), its first message came
    # from before the recorder subscribed.
    states = [m.data for _, m, _ in second['/uav1/bridge/state']]
    assert states == ['connecting'] + [f'offboard {k}' for k in range(99, 500, 100)]
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
              for _, m, _ in second['/uav1/cmd_wrench']]
    assert stamps == [k * 4_000_000 for k in range(500)]
    # Receive times are the node's sim-time clock: they follow the published /clock.
    log_times = np.array([t for t, _ in first['/uav1/odom']])
    assert np.all(np.diff(log_times) >= 0) and log_times[-1] <= 499 * 4_000_000
    assert log_times[-1] >= 400 * 4_000_000
    assert_allclose(bag.read_internals(bag_dir), stack_a, rtol=0, atol=0)


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_mid_flight_leaves_a_complete_bag(ros_env, tmp_path, signum):
    bag_dir = tmp_path / 'flight'
    # The publisher goes on publishing: the drain would run its whole timeout.
    recorder = start_recorder(ros_env, bag_dir, '-p', 'drain_timeout_s:=1.0')
    publisher = start_publisher(ros_env, 5000)
    try:
        wait_flushed(bag_dir / 'flight.mcap', 100, recorder)
        log = stop(recorder, signum)
    finally:
        publisher.kill()
        publisher.communicate()
    assert recorder.returncode == 0, log
    assert 'bag closed' in log
    counts = bag.topic_counts(bag_dir)
    internals_count = counts['/controller/internals']
    assert 100 <= internals_count < 5000
    assert {t: len(m) for t, m in anyreader_messages(bag_dir).items()} == counts
    assert {t: len(m) for t, m in mcap_messages(bag_dir).items()} == counts
    check_internals_prefix(bag.read_internals(bag_dir))


def test_messages_lost_on_the_way_are_counted_in_the_bag(ros_env, tmp_path):
    # Unpaced, the publishers' shallow KEEP_LAST history overwrites samples the recorder has
    # not received yet (docs/REPORTS.md section 6): DDS reports them lost, and so must the bag.
    bag_dir = tmp_path / 'flight'
    recorder = start_recorder(ros_env, bag_dir)
    published = publisher_counts(start_publisher(ros_env, 3000, '--rate-hz', '0'))
    stop(recorder)
    assert recorder.returncode == 0
    recorded = bag.topic_counts(bag_dir)
    missing = {t: n - recorded[t] for t, n in published.items() if n != recorded[t]}
    assert bag.lost_messages(bag_dir) == missing
    assert all(n > 0 for n in missing.values())


def test_sigkill_keeps_the_flushed_chunks_and_reindex_rebuilds_the_bag(ros_env, tmp_path):
    bag_dir = tmp_path / 'flight'
    mcap_path = bag_dir / 'flight.mcap'
    recorder = start_recorder(ros_env, bag_dir)
    publisher = start_publisher(ros_env, 5000)
    try:
        wait_flushed(mcap_path, 150, recorder)
        recorder.kill()
        recorder.communicate()
    finally:
        publisher.kill()
        publisher.communicate()

    # What a SIGKILL leaves: the MCAP up to the last flushed chunk (no summary, no footer), the
    # sidecar flight.yaml, and no metadata.yaml.
    assert not (bag_dir / 'metadata.yaml').exists()
    assert yaml.safe_load((bag_dir / bag.FLIGHT_INFO_FILE).read_text()) == FLIGHT_INFO
    scan = bag.scan_mcap(mcap_path)
    channels, messages = scan.channels, scan.messages
    assert not scan.complete
    survived = Counter(channels[cid].topic for cid, _, _ in messages)
    assert survived['/controller/internals'] >= 150
    with pytest.raises(bag.BagError, match='--reindex'):
        bag.read_internals(bag_dir)
    with mcap_path.open('rb') as stream:
        kinds = Counter(type(r).__name__ for r in _records_until_truncated(stream))
    assert kinds['Header'] == 1 and kinds['Footer'] == 0 and kinds['Message'] == len(messages)

    repaired = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.bag', '--reindex',
                               str(bag_dir)], env=ros_env, cwd=REPO, capture_output=True,
                              text=True, timeout=60)
    assert repaired.returncode == 0, repaired.stderr
    counts = bag.topic_counts(bag_dir)
    assert counts == dict(survived) | {t: 0 for t in
                                       {ch.topic for ch in channels.values()} - set(survived)}
    assert {t: len(m) for t, m in mcap_messages(bag_dir).items()} == dict(survived)
    assert {t: len(m) for t, m in anyreader_messages(bag_dir).items()} == dict(survived)
    check_internals_prefix(bag.read_internals(bag_dir))
    assert bag.read_flight_info(bag_dir) == FLIGHT_INFO
    meta = bag.read_metadata(bag_dir)
    assert meta['storage_identifier'] == 'mcap' and meta['relative_file_paths'] == ['flight.mcap']
    assert not list(tmp_path.glob('.*reindex*'))


def flushed_counts(recorder: subprocess.Popen, lines: list) -> None:
    """Collect the recorder's ``flushed: N messages on disk`` debug lines (a reader thread).

    Only those after its ``recording`` event: before it, a topic may not have matched yet.
    """
    from anfitsmc_ros.core.events import RECORDING, parse_event
    recording = False
    for line in recorder.stdout:
        event = parse_event(line)
        recording = recording or (event is not None and event['event'] == RECORDING)
        if recording and 'flushed: ' in line:
            lines.append(int(line.split('flushed: ')[1].split()[0]))


@pytest.mark.parametrize('policy', ['age', 'size'])
def test_sigkill_keeps_every_message_taken_before_the_last_flush(ros_env, tmp_path, policy):
    # The bound that docs/REPORTS.md documents, asserted on structure, not on timing: the
    # recorder reports each flush with the number of messages it has written so far; after a
    # SIGKILL the repaired bag holds at least the last number reported, in publishing order.
    import threading
    bag_dir = tmp_path / 'flight'
    flush = (['-p', 'flush_period_s:=0.25'] if policy == 'age' else
             ['-p', 'flush_period_s:=60.0', '-p', 'flush_chunk_bytes:=16384'])
    # Flushes counted from the moment every topic the publisher sends has matched: before
    # that, on a loaded machine, a flush may hold none of a topic's messages yet.
    ready = "ready_topics:=['/clock','odom','controller/internals','cmd_wrench']"
    recorder = start_recorder(ros_env, bag_dir, *flush, '-p', ready,
                              '--log-level', 'recorder:=debug')
    lines: list[int] = []
    reader = threading.Thread(target=flushed_counts, args=(recorder, lines), daemon=True)
    reader.start()
    publisher = start_publisher(ros_env, 5000)
    try:
        # Several flushes that each wrote more, while messages keep coming. The age policy
        # may flush before the first message arrives (0 on disk): that is no flush of data.
        # A recorder behind takes up to TAKE_BURST queued messages of one topic per callback,
        # every ready topic in turn: on a loaded machine the first flushes may hold a single
        # topic. Two rounds of bursts on every topic bound when each is on disk.
        enough = 2 * TAKE_BURST * len(TYPES)
        while len(set(lines) - {0}) < 3 or not lines or lines[-1] < enough:
            assert recorder.poll() is None and publisher.poll() is None
            time.sleep(0.05)
        recorder.kill()
        recorder.wait()
        reader.join(timeout=10)
    finally:
        publisher.kill()
        publisher.communicate()
    assert lines == sorted(lines) and len(set(lines) - {0}) >= 3
    subprocess.run([sys.executable, '-m', 'anfitsmc_ros.bag', '--reindex', str(bag_dir)],
                   env=ros_env, cwd=REPO, check=True, capture_output=True, timeout=60)
    counts = bag.topic_counts(bag_dir)
    assert sum(counts.values()) >= lines[-1]
    check_internals_prefix(bag.read_internals(bag_dir))
    record = bag.reindex_record(bag_dir)
    assert record['messages_recovered'] == counts and record['messages_lost'] == 'unknown'
    assert bag.lost_messages(bag_dir) is None


def _records_until_truncated(stream):
    from mcap.exceptions import EndOfFile
    reader = StreamReader(stream)
    try:
        yield from reader.records
    except EndOfFile:
        return


def test_existing_output_dir_is_refused(ros_env, tmp_path):
    bag_dir = tmp_path / 'taken'
    bag_dir.mkdir()
    proc = start_recorder(ros_env, bag_dir)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode != 0
    assert 'output_dir' in out and 'exists already' in out
    assert list(bag_dir.iterdir()) == []


def test_malformed_topic_and_flight_parameters_are_refused(ros_env, tmp_path):
    proc = start_recorder(ros_env, tmp_path / 'a', '-p', "topics:=['odom:Odometry']")
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode != 0 and "'package/msg/Name'" in out
    proc = start_recorder(ros_env, tmp_path / 'b', '-p', 'flight.phases_s:=[0.0,1.0,2.0]')
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode != 0 and 'flight.phases_s' in out
    proc = start_recorder(ros_env, tmp_path / 'c', '-p', "topics:=['odom:no_such_msgs/msg/Odom']")
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "'no_such_msgs/msg/Odom' is not installed" in out
    twice = "topics:=['odom:nav_msgs/msg/Odometry', '/odom:nav_msgs/msg/Odometry']"
    proc = start_recorder(ros_env, tmp_path / 'd', '-p', twice)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "['/odom'] listed more than once" in out
    assert not any((tmp_path / name).exists() for name in 'abcd')


def _read_until(proc: subprocess.Popen, wanted, lines: list[str]) -> str:
    """Read the recorder's output until a line for which ``wanted(line)``; fail at its end."""
    for line in proc.stdout:
        lines.append(line)
        if wanted(line):
            return line
    pytest.fail('the recorder ended first:\n' + ''.join(lines))


def test_recording_event_comes_once_the_ready_topics_have_publishers(ros_env, tmp_path):
    from anfitsmc_ros.core.events import RECORDING, parse_event
    ready = ['cmd_wrench', 'controller/internals']
    recorder = start_recorder(ros_env, tmp_path / 'flight', '-p', f'ready_topics:={ready}')
    lines: list[str] = []
    publisher = None
    try:
        _read_until(recorder, lambda line: 'topics into' in line, lines)
        # Its subscriptions exist and no publisher does: no event yet (events print first
        # in the order the node runs, so one would be among the lines read so far).
        assert not any(parse_event(line) for line in lines), lines
        publisher = start_publisher(ros_env, 50)
        line = _read_until(recorder, lambda text: parse_event(text) is not None, lines)
        assert parse_event(line) == {'event': RECORDING,
                                     'topics': ['/cmd_wrench', '/controller/internals']}
        published = publisher_counts(publisher)
    finally:
        if publisher is not None and publisher.poll() is None:
            publisher.kill()
        recorder.send_signal(signal.SIGINT)
        recorder.communicate(timeout=60)
    meta = yaml.safe_load((tmp_path / 'flight' / 'metadata.yaml').read_text())
    counts = {e['topic_metadata']['name']: e['message_count']
              for e in meta['rosbag2_bagfile_information']['topics_with_message_count']}
    assert counts['/cmd_wrench'] == published['/cmd_wrench']


def test_unknown_ready_topic_is_refused(ros_env, tmp_path):
    proc = start_recorder(ros_env, tmp_path / 'a', '-p', "ready_topics:=['no_such_topic']")
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "ready_topics: ['/no_such_topic']" in out
    assert not (tmp_path / 'a').exists()


def _file_size_limit(limit_bytes: int):
    """Build a preexec_fn: files of the child and its children stop at ``limit_bytes``.

    The kernel then fails the write that would pass it (EFBIG), as a full disk fails it with
    ENOSPC: the same OSError at the same write, made without mounting a small file system.
    SIGXFSZ, which would kill the process instead, is ignored (inherited across exec).
    """
    import resource

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return limit


def test_a_write_that_fails_mid_flight_ends_in_one_line_and_a_repairable_bag(ros_env, tmp_path):
    bag_dir = tmp_path / 'flight'
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'anfitsmc_ros.nodes.recorder', '--ros-args',
         '--params-file', str(REPO / 'config' / 'recorder.yaml'),
         '-p', f'output_dir:={bag_dir}', '-p', 'use_sim_time:=true',
         '-p', 'flush_period_s:=0.05', *bag.recorder_parameters(FLIGHT_INFO)],
        env=ros_env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_file_size_limit(200_000))
    publisher = start_publisher(ros_env, 3000)
    try:
        _, stderr = recorder.communicate(timeout=180)
    finally:
        for proc in (recorder, publisher):
            if proc.poll() is None:
                proc.kill()
            proc.communicate()
    assert recorder.returncode == 1, stderr
    assert 'Traceback' not in stderr, stderr
    line = next(text for text in stderr.splitlines() if text.startswith('recorder: error:'))
    assert str(bag_dir) in line and 'File too large' in line and '--reindex' in line, line
    # What was flushed before the failed write is a bag once repaired.
    repaired = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.bag', '--reindex',
                               str(bag_dir)], env=ros_env, capture_output=True, text=True,
                              timeout=120)
    assert repaired.returncode == 0, repaired.stderr
    assert bag.topic_counts(bag_dir)['/controller/internals'] > 0


def test_help_lists_the_recorders_parameters_without_starting_it(ros_env):
    done = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.nodes.recorder', '--help'],
                          env=ros_env, capture_output=True, text=True, timeout=60,
                          stdin=subprocess.DEVNULL, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith('usage: recorder [--ros-args'), done.stdout
    for name in ('output_dir:', 'topics:', 'flush_period_s:', 'ready_topics:',
                 'drain_timeout_s:'):
        assert name in done.stdout, done.stdout
    assert '[INFO]' not in done.stdout + done.stderr          # no node was started
