# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""What one forged or stray packet can do to a link: signing, datagrams, peers.

Real MAVLink 2 bytes from pymavlink encoders, over pseudo-terminals (a radio link, where anyone
in range can inject a frame) and UDP sockets on 127.0.0.1. The link and the simulated vehicle
run in this process, each with its own thread and endpoint.
"""
from __future__ import annotations

import os
import socket
import time
import tty

import numpy as np
import pytest

import anfitsmc_ros.mavlink  # noqa: F401
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError, config_dir, load_param_file
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.config import LinkConfig
from anfitsmc_ros.mavlink.endpoint import signature_ok, split_frames
from anfitsmc_ros.mavlink.link import MavlinkLink
from anfitsmc_ros.mavlink.sim.telemetry import heartbeat, telemetry_message
from anfitsmc_ros.mavlink.wire import read_signing_key

from test_mavlink_link import DEADLINE_S, make_link, make_sim, wait_for

STATE = VehicleState(np.array([1.0, 2.0, 3.0]), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]),
                     np.zeros(3))
FUTURE_TIMESTAMP = 2 ** 48 - 100          # the largest a signing timestamp gets
OFFBOARD = modes.px4_custom_mode(modes.PX4_MAIN_OFFBOARD)
POSCTL = modes.px4_custom_mode(modes.PX4_MAIN_POSCTL)
LAND = modes.land_mode(modes.PX4)


def signing_timestamp_now() -> int:
    """MAVLink 2 signing time: 10 us units since 2015-01-01."""
    return int((time.time() - 1420070400) * 100_000)


def encoder(system: int, component: int, key: bytes | None = None, link_id: int = 0,
            timestamp: int | None = None) -> mavlink.MAVLink:
    """Make a pymavlink encoder with this identity; signing when ``key`` is given."""
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = link_id
        mav.signing.timestamp = timestamp or signing_timestamp_now()
    return mav


@pytest.fixture
def key_file(tmp_path):
    path = tmp_path / 'signing.key'
    path.write_bytes(os.urandom(32))
    path.chmod(0o600)
    return path


@pytest.fixture
def pty_pair():
    """(master fd, slave device name) of a raw pseudo-terminal; the master is non-blocking."""
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    os.set_blocking(master, False)
    yield master, os.ttyname(slave)
    os.close(master)
    os.close(slave)


class PtyPeer:
    """The far end of a serial link: writes frames, parses what comes back."""

    def __init__(self, master: int):
        self.master = master
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.seen: list = []

    def write(self, frame: bytes) -> None:
        os.write(self.master, frame)

    def read(self) -> None:
        try:
            self.seen.extend(self.parser.parse_buffer(os.read(self.master, 65536)) or [])
        except BlockingIOError:
            pass

    def acks(self, command: int) -> list:
        return [m for m in self.seen if m.get_type() == 'COMMAND_ACK' and m.command == command]


def test_signature_is_sha256_over_the_frame():
    key = os.urandom(32)
    frame = heartbeat('px4', False, POSCTL).pack(encoder(1, 1, key, 3))
    assert signature_ok(frame, key)
    assert not signature_ok(frame, os.urandom(32))
    tampered = bytearray(frame)
    tampered[-8] ^= 1                     # the timestamp is covered too
    assert not signature_ok(bytes(tampered), key)


def test_forged_future_timestamp_does_not_lock_the_companion_out(pty_pair, closing, key_file):
    """The vehicle sim on a serial link: one forged frame must not lock out the real sender."""
    master, device = pty_pair
    key = key_file.read_bytes()
    sim = make_sim(connection=device, signing_key_file=str(key_file))
    closing(sim)
    peer = PtyPeer(master)
    companion = encoder(1, 191, key, link_id=1)
    # Someone without the key sends a frame of the companion's stream (same link id, system,
    # component) with a timestamp far in the future: pymavlink alone would make it the stream's
    # latest and reject every real frame after it as a replay.
    forged = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_NAV_LAND, 0,
                                                  *[0.0] * 7).pack(
        encoder(1, 191, os.urandom(32), link_id=1, timestamp=FUTURE_TIMESTAMP))
    peer.write(forged)
    peer.write(mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, *[0.0] * 6).pack(companion))
    assert wait_for(lambda: peer.acks(mavlink.MAV_CMD_COMPONENT_ARM_DISARM), DEADLINE_S, peer.read)
    ack = peer.acks(mavlink.MAV_CMD_COMPONENT_ARM_DISARM)[0]
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED and sim.armed
    assert sim.counters['bad_signature'] == 1 and sim.mode_name() == 'POSCTL'


def test_forged_frame_does_not_stop_the_bridge_odometry(pty_pair, closing, key_file):
    """The bridge on a serial link: its telemetry keeps flowing after a forged frame."""
    master, device = pty_pair
    key = key_file.read_bytes()
    states: list = []
    params = load_param_file(config_dir() / 'mavlink_bridge.yaml', 'mavlink_bridge')
    params.update(connection=device, signing={'key_file': str(key_file), 'link_id': 1})
    link = MavlinkLink(LinkConfig.from_params(params, 2.0, 9.81), on_state=states.append)
    link.open()
    closing(link)
    autopilot = encoder(1, 1, key, link_id=0)
    peer = PtyPeer(master)

    def telemetry():
        for msg_id in (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                       mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION):
            peer.write(telemetry_message(msg_id, STATE, 0, 'body_frd').pack(autopilot))
        peer.read()
    peer.write(heartbeat('px4', False, POSCTL).pack(autopilot))
    assert wait_for(lambda: link.flavour == 'px4' and len(states) > 5, DEADLINE_S, telemetry)
    peer.write(telemetry_message(mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, STATE, 0,
                                 'body_frd').pack(encoder(1, 1, os.urandom(32), link_id=0,
                                                          timestamp=FUTURE_TIMESTAMP)))
    before = len(states)
    assert wait_for(lambda: len(states) > before + 20, DEADLINE_S, telemetry)
    assert link.counters['bad_signature'] == 1 and link.state_name() == 'connected'


def test_unsigned_heartbeats_do_not_keep_a_dead_signed_vehicle_alive(closing, key_file):
    sim = make_sim(signing_key_file=str(key_file))
    closing(sim)
    link, events = make_link(sim.port, heartbeat_timeout_s=1.0,
                             signing={'key_file': str(key_file), 'link_id': 2})
    closing(link)
    assert wait_for(lambda: link.flavour == 'px4', DEADLINE_S)
    assert link.arm(True).wait(DEADLINE_S)
    assert wait_for(lambda: link.armed, DEADLINE_S)
    port = sim.port
    sim.stop()
    # Someone takes the dead vehicle's address and claims it is alive, armed, in OFFBOARD.
    spoofer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    spoofer.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    spoofer.bind(('127.0.0.1', port))
    spoofer.settimeout(0.05)
    lie = heartbeat('px4', True, OFFBOARD).pack(encoder(1, 1))

    def spoof():
        try:
            _, address = spoofer.recvfrom(4096)
            spoofer.sendto(lie, address)
        except socket.timeout:
            pass
    assert wait_for(lambda: link.link_lost, DEADLINE_S, spoof)
    assert link.vehicle_mode == 'POSCTL' and link.counters['unsigned_ignored'] > 0
    spoofer.close()


def test_signing_mismatch_is_its_own_state(pty_pair, closing, key_file):
    master, device = pty_pair
    link, _ = make_link(0, connection=device, heartbeat_timeout_s=1.0,
                        signing={'key_file': str(key_file), 'link_id': 1})
    closing(link)
    peer = PtyPeer(master)
    other_key = encoder(1, 1, os.urandom(32))
    assert link.state_name() == 'waiting_heartbeat'
    peer.write(heartbeat('px4', False, POSCTL).pack(other_key))
    assert wait_for(lambda: link.counters['bad_signature'] == 1, DEADLINE_S, peer.read)
    # One frame is not a mismatch: the autopilot's frames must fail the key for the grace
    # of a whole heartbeat_timeout_s.
    assert link.state_name() == 'waiting_heartbeat'

    def beat():
        peer.write(heartbeat('px4', False, POSCTL).pack(other_key))
        peer.read()
        time.sleep(0.05)
    assert wait_for(lambda: link.state_name() == 'signing_mismatch', 10.0, beat)
    assert link.flavour is None and link.status()['state'] == 'signing_mismatch'


def test_a_stranger_signing_with_another_key_is_no_mismatch(closing, key_file):
    """Wrong-key frames of another system or component never make the state, whatever long."""
    link, _ = make_link(0, connection='udpin:127.0.0.1:0', heartbeat_timeout_s=0.5,
                        system_id=1, offboard_on_start=True, signing={'key_file': str(key_file),
                                                                      'link_id': 1})
    closing(link)
    address = ('127.0.0.1', link.conn.local_port)
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for ids in ((7, 1), (1, 191)):
        forged = encoder(*ids, os.urandom(32))
        for _ in range(30):
            stranger.sendto(heartbeat('px4', False, POSCTL).pack(forged), address)
            time.sleep(0.05)
    assert wait_for(lambda: link.counters['bad_signature'] == 60, DEADLINE_S)
    assert link.state_name() == 'waiting_heartbeat'
    stranger.close()


def test_a_forged_frame_before_the_first_heartbeat_is_no_mismatch(closing, key_file):
    """From any port, before the autopilot's first heartbeat: a signed bridge still waits."""
    link, _ = make_link(0, connection='udpin:127.0.0.1:0', offboard_on_start=True,
                        signing={'key_file': str(key_file), 'link_id': 1})
    closing(link)
    address = ('127.0.0.1', link.conn.local_port)
    stranger, autopilot = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    stranger.sendto(heartbeat('px4', False, POSCTL).pack(encoder(1, 1, os.urandom(32))),
                    address)
    assert wait_for(lambda: link.counters['bad_signature'] == 1, DEADLINE_S)
    assert link.state_name() == 'waiting_heartbeat'
    autopilot.sendto(heartbeat('px4', False, POSCTL).pack(
        encoder(1, 1, key_file.read_bytes())), address)
    assert wait_for(lambda: link.flavour == 'px4', DEADLINE_S)
    assert link.state_name() != 'signing_mismatch' and not link.offboard.gave_up
    stranger.close()
    autopilot.close()


def test_a_replayed_signed_heartbeat_is_counted_rejected(pty_pair, closing, key_file):
    """docs/HARDWARE.md: replays are rejected_unsigned (never unsigned_ignored)."""
    master, device = pty_pair
    link, _ = make_link(0, connection=device, signing={'key_file': str(key_file), 'link_id': 1})
    closing(link)
    peer = PtyPeer(master)
    frame = heartbeat('px4', False, POSCTL).pack(encoder(1, 1, key_file.read_bytes()))
    peer.write(frame)
    assert wait_for(lambda: link.flavour == 'px4', DEADLINE_S, peer.read)
    peer.write(frame)                      # the same bytes again: a replay
    assert wait_for(lambda: link.counters['rejected_unsigned'] == 1, DEADLINE_S, peer.read)
    assert link.counters['unsigned_ignored'] == 0


def test_key_file_readable_by_others_is_refused(key_file):
    assert read_signing_key(key_file) == key_file.read_bytes()
    for mode in (0o640, 0o604):
        key_file.chmod(mode)
        with pytest.raises(ConfigError, match='chmod 600'):
            read_signing_key(key_file)


def test_partial_frame_is_not_joined_to_the_next_datagram(closing):
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(('127.0.0.1', 0))
    peer.settimeout(2.0)
    link, _ = make_link(peer.getsockname()[1])
    closing(link)
    _, address = peer.recvfrom(4096)
    mav = encoder(1, 1)
    peer.sendto(heartbeat('px4', True, OFFBOARD).pack(mav), address)
    assert wait_for(lambda: link.vehicle_mode == 'OFFBOARD', DEADLINE_S)
    # A datagram that ends in half a HEARTBEAT, and one that starts with its other half: the
    # two halves are one frame only to a parser that carries bytes across datagrams.
    landing = heartbeat('px4', True, LAND).pack(mav)
    peer.sendto(heartbeat('px4', True, OFFBOARD).pack(mav) + landing[:7], address)
    peer.sendto(landing[7:], address)
    peer.sendto(heartbeat('px4', True, OFFBOARD).pack(mav), address)
    # the last HEARTBEAT says POSCTL: once it is seen, every datagram before it was handled
    peer.sendto(heartbeat('px4', True, POSCTL).pack(mav), address)
    assert wait_for(lambda: link.vehicle_mode == 'POSCTL', DEADLINE_S)
    assert link.counters['packets_received'] == 4           # no reassembled AUTO.LAND among them
    assert link.counters['partial_frames'] == 1
    peer.close()


def test_split_frames_counts_garbage_and_keeps_the_rest():
    counters = {'garbage_bytes': 0}
    frame = heartbeat('px4', False, POSCTL).pack(encoder(1, 1))
    frames, rest = split_frames(b'\x01\x02' + frame + frame[:5], counters)
    assert frames == [frame] and rest == frame[:5] and counters['garbage_bytes'] == 2


def test_vehicle_sim_streams_to_its_one_peer(closing):
    sim, link = make_sim(), None
    closing(sim)
    link, _ = make_link(sim.port)
    closing(link)
    assert wait_for(lambda: link.flavour == 'px4' and link.telemetry.state is not None, DEADLINE_S)
    # Other hosts send one valid frame each from fresh ports: none of them gets telemetry.
    strangers = []
    for _ in range(5):
        stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        stranger.settimeout(0.3)
        stranger.sendto(heartbeat('px4', False, POSCTL).pack(encoder(7, 191)),
                        ('127.0.0.1', sim.port))
        strangers.append(stranger)
    for stranger in strangers:
        with pytest.raises(socket.timeout):
            stranger.recvfrom(4096)
        stranger.close()
    assert sim.counters['foreign_datagrams'] == 5
    assert link.arm(True).wait(DEADLINE_S)        # the peer is still served


def test_bridge_udpin_accepts_one_peer(closing):
    link, _ = make_link(0, connection='udpin:127.0.0.1:0')
    closing(link)
    address = ('127.0.0.1', link.conn.local_port)
    first, second = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    for sock in (first, second):
        sock.settimeout(0.5)
    first.sendto(heartbeat('px4', False, POSCTL).pack(encoder(1, 1)), address)
    assert wait_for(lambda: link.flavour == 'px4', DEADLINE_S)
    first.recvfrom(4096)                   # the link answers its peer ...
    second.sendto(heartbeat('px4', True, OFFBOARD).pack(encoder(1, 1)), address)
    assert wait_for(lambda: link.counters['foreign_datagrams'] == 1, DEADLINE_S)
    assert link.vehicle_mode == 'POSCTL' and not link.armed
    with pytest.raises(socket.timeout):    # ... and no one else
        second.recvfrom(4096)
    first.close()
    second.close()


def test_bridge_udpin_peer_address_is_the_only_peer(closing):
    chosen, other = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    for sock in (chosen, other):
        sock.bind(('127.0.0.1', 0))
    link, _ = make_link(0, connection='udpin:127.0.0.1:0',
                        peer_address=f'127.0.0.1:{chosen.getsockname()[1]}')
    closing(link)
    address = ('127.0.0.1', link.conn.local_port)
    other.sendto(heartbeat('px4', False, POSCTL).pack(encoder(1, 1)), address)
    assert wait_for(lambda: link.counters['foreign_datagrams'] == 1, DEADLINE_S)
    assert link.flavour is None
    chosen.sendto(heartbeat('px4', False, POSCTL).pack(encoder(1, 1)), address)
    assert wait_for(lambda: link.flavour == 'px4', DEADLINE_S)
    with pytest.raises(ConfigError, match='peer_address'):
        make_link(0, connection='udpout:127.0.0.1:9', peer_address='127.0.0.1:1')
    chosen.close()
    other.close()
