# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Stale telemetry and a companion that cannot keep up: the commands stop, the autopilot holds.

The mechanism is fed sequences (stamps, sequence numbers, gaps) on a fake clock: the
real-time watch alone, then a link whose every message is real MAVLink bytes handled and ticked
by the test. Then real time, with real sockets: the simulated vehicle starves the position
stream (as a router's REQUEST_DATA_STREAM does), and a bridge process behind a relay that drops
datagrams.
"""
from __future__ import annotations

import select
import socket
import sys
import threading

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

import anfitsmc_ros.mavlink  # noqa: F401
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError, config_dir, load_param_file
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.config import LinkConfig
from anfitsmc_ros.mavlink.failsafe import HandbackBounds, RealTimeWatch
from anfitsmc_ros.mavlink.link import MavlinkLink
from anfitsmc_ros.mavlink.sim.telemetry import heartbeat
from anfitsmc_ros.mavlink.telemetry import TelemetryAssembler
from anfitsmc_ros.nodes.qos import DIAGNOSTICS_QOS

from node_harness import RosPeer, node_argv, start, stop
from test_mavlink_bridge_node import StandInController
from test_mavlink_link import DEADLINE_S, HOVER_Q, WEIGHT_N, make_link, make_sim, stream, wait_for

LOCAL_POSITION = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
POSCTL = modes.px4_custom_mode(modes.PX4_MAIN_POSCTL)
OFFBOARD = modes.px4_custom_mode(modes.PX4_MAIN_OFFBOARD)
LOITER = modes.px4_custom_mode(modes.PX4_MAIN_AUTO, modes.PX4_SUB_AUTO_LOITER)


def position(time_ms: int):
    return mavlink.MAVLink_local_position_ned_message(time_ms, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0)


def attitude(time_ms: int):
    return mavlink.MAVLink_attitude_quaternion_message(time_ms, 1.0, 0.0, 0.0, 0.0,
                                                       0.0, 0.0, 0.0, [0.0] * 4)


# --- the parts' ages --------------------------------------------------------------------------

def test_a_state_says_how_old_its_position_is_on_the_autopilot_clock():
    telemetry = TelemetryAssembler()
    telemetry.update(position(1000))
    assert telemetry.update(attitude(1000)) is not None
    assert telemetry.ages.position_s == 0.0 and telemetry.ages.attitude_s == 0.0
    assert telemetry.update(attitude(1250)) is not None       # the same position, 250 ms on
    assert telemetry.ages.position_s == pytest.approx(0.25)
    assert telemetry.ages.oldest()[0].startswith('position')
    telemetry.update(position(1300))
    telemetry.update(attitude(1296))           # a position stamped after it: no older
    assert telemetry.ages.position_s == 0.0


# --- the watch alone --------------------------------------------------------------------------

BOUNDS = HandbackBounds(window_s=1.0, telemetry_gap_s=0.1, telemetry_lag_s=0.1,
                        answer_late_s=0.02, missed_fraction=0.25, lost_fraction=0.2,
                        heartbeat_gap_s=2.5, min_samples=50)


def fed(step_s=0.004, count=250, seq_step=1, late_every=0, stamp_lag_s=0.0):
    """Feed a watch ``count`` periods: one message and one state each, answered."""
    watch = RealTimeWatch(BOUNDS)
    watch.heartbeat(0.0)
    for k in range(count):
        now_s = k * step_s
        watch.message(now_s, (k * seq_step) % 256)
        watch.state(now_s, now_s - 0.003 - (stamp_lag_s if k == count - 1 else 0.0))
        late = late_every and k % late_every == 0
        watch.answer(now_s, 0.05 if late else 0.002)
    return watch, (count - 1) * step_s


def test_a_watch_fed_in_time_finds_nothing():
    watch, now_s = fed()
    assert watch.check(now_s) is None and watch.lost == 0
    # one byte of sequence wraps around without a loss, a duplicate is no loss either
    watch = RealTimeWatch(BOUNDS)
    for seq in (254, 255, 0, 0, 1):
        watch.message(0.0, seq)
    assert watch.lost == 0


def test_lost_messages_are_read_from_the_sequence_numbers():
    watch, now_s = fed(seq_step=2)            # every other message missing
    assert watch.lost == 249
    reason = watch.check(now_s)
    assert reason is not None and 'messages lost' in reason and 'lost_fraction 0.2' in reason
    watch, now_s = fed(seq_step=1)
    watch.message(now_s, 245)                 # a frame overtaken (or repeated): not 251 lost
    assert watch.lost == 0


def test_late_answers_are_missed_periods():
    watch, now_s = fed(late_every=3)           # a third answered late
    assert 'control periods answered later' in watch.check(now_s)
    watch, now_s = fed(late_every=10)          # a tenth: within the bound
    assert watch.check(now_s) is None


def test_a_telemetry_gap_and_a_growing_lag_are_late_odometry():
    watch, now_s = fed()
    assert watch.check(now_s + 0.09) is None
    assert 'no telemetry for 0.150 s' in watch.check(now_s + 0.15)
    watch, now_s = fed(stamp_lag_s=0.15)       # the last state waited 0.15 s somewhere
    assert 'arrives 0.150 s late' in watch.check(now_s)


def test_clocks_drifting_apart_are_no_late_odometry():
    watch = RealTimeWatch(BOUNDS)
    for k in range(50_000):                    # 2000 s at 25 Hz, the clocks 100 ppm apart
        now_s = k * 0.04
        watch.heartbeat(now_s)
        watch.state(now_s, now_s * (1.0 - 100e-6))
    assert watch.lag_s < 0.001 and watch.check(now_s) is None


def test_a_heartbeat_gap_and_too_few_samples():
    watch = RealTimeWatch(BOUNDS)
    watch.heartbeat(0.0)
    for k in range(10):                        # 10 of 20 lost, but too few to judge
        watch.message(k * 0.01, 2 * k)
    assert watch.check(0.1) is None
    assert 'no autopilot heartbeat for 2.60 s' in watch.check(2.6)


def test_handback_bounds_are_checked_and_named():
    assert HandbackBounds.from_params({}) == HandbackBounds()
    with pytest.raises(ConfigError, match='handback.window_s'):
        HandbackBounds.from_params({'window_s': -1.0})
    with pytest.raises(ConfigError, match='handback.lost_fraction'):
        HandbackBounds.from_params({'lost_fraction': 1.5})
    with pytest.raises(ConfigError, match='handback.windows'):
        HandbackBounds.from_params({'windows': 1.0})


# --- the link on a fake clock -----------------------------------------------------------------

class FakeClock:
    def __init__(self):
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


class Autopilot:
    """The autopilot's side as bytes.

    Its encoder (sequence numbers set by the test) and the socket the link writes to.
    """

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.seq = 0
        self.received: list = []

    def frame(self, msg, skip: int = 0):
        """``msg`` as the link parses it off the wire, ``skip`` sequence numbers after the last."""
        self.seq = (self.seq + 1 + skip) % 256
        self.mav.seq = self.seq
        return self.parser.parse_buffer(msg.pack(self.mav))[0]

    def commands(self) -> list:
        while select.select([self.sock], [], [], 0.0)[0]:
            self.received.extend(self.parser.parse_buffer(self.sock.recv(65536)) or [])
        return [m for m in self.received if m.get_type() == 'COMMAND_LONG']

    def close(self):
        self.sock.close()


@pytest.fixture
def ticked(closing):
    """(link, autopilot, clock, events): a link in OFFBOARD, handled and ticked by the test."""
    autopilot = Autopilot()
    closing(autopilot)
    clock = FakeClock()
    params = load_param_file(config_dir() / 'mavlink_bridge.yaml', 'mavlink_bridge')
    params.update(connection=f'udpout:127.0.0.1:{autopilot.sock.getsockname()[1]}',
                  stream_before_mode_s=0.1)
    events: list = []
    link = MavlinkLink(LinkConfig.from_params(params, 2.0, 9.81), clock=clock,
                       on_event=lambda level, text: events.append((level, text)))
    link.open(start_thread=False)
    closing(link)
    link.handle(autopilot.frame(heartbeat('px4', True, POSCTL)))
    assert link.flavour == 'px4'
    link.start_offboard()
    time_ms = 0
    for _ in range(50):                       # 0.2 s of stream at 250 Hz, in time
        clock.now_s += 0.004
        time_ms += 4
        link.handle(autopilot.frame(position(time_ms)))
        link.handle(autopilot.frame(attitude(time_ms)))
        link.submit(WEIGHT_N, np.zeros(3), HOVER_Q)
        link.answered(0.002)
        link.tick()
    mode_request = [m for m in autopilot.commands() if m.command == mavlink.MAV_CMD_DO_SET_MODE]
    assert len(mode_request) == 1
    ack = mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_DO_SET_MODE,
                                              mavlink.MAV_RESULT_ACCEPTED, 0, 0, 1, 191)
    link.handle(autopilot.frame(ack))
    link.handle(autopilot.frame(heartbeat('px4', True, OFFBOARD)))
    assert link.state_name() == 'offboard'
    return link, autopilot, clock, events, time_ms


def fly_on(link, autopilot, clock, time_ms, periods, skip=0, position_every=1):
    for k in range(periods):
        clock.now_s += 0.004
        time_ms += 4
        if k % position_every == 0:
            link.handle(autopilot.frame(position(time_ms), skip))
        link.handle(autopilot.frame(attitude(time_ms), skip))
        link.submit(WEIGHT_N, np.zeros(3), HOVER_Q)
        link.answered(0.002)
        link.tick()
    return time_ms


def hold_requests(autopilot) -> list:
    return [m for m in autopilot.commands() if m.command == mavlink.MAV_CMD_DO_SET_MODE
            and (m.param2, m.param3) == (modes.PX4_MAIN_AUTO, modes.PX4_SUB_AUTO_LOITER)]


def test_lost_datagrams_hand_the_vehicle_to_the_autopilots_hold(ticked):
    link, autopilot, clock, events, time_ms = ticked
    fly_on(link, autopilot, clock, time_ms, 100)
    assert link.state_name() == 'offboard' and not hold_requests(autopilot)
    fly_on(link, autopilot, clock, time_ms + 400, 100, skip=1)   # every other datagram lost
    assert link.state_name() == 'handed_back'
    assert link.counters['handbacks'] == 1 and link.counters['messages_lost'] >= 100
    assert len(hold_requests(autopilot)) == 1                    # AUTO.LOITER asked for
    assert 'cannot keep up' in link.last_error and 'messages lost' in link.last_error
    assert link.last_error.endswith('forwarding stopped, hold requested')
    assert ('error', link.last_error) in events
    assert not link.submit(WEIGHT_N, np.zeros(3), HOVER_Q)       # latched
    assert link.status()['state'] == 'handed_back'


def test_a_stale_position_stops_the_commands_and_asks_for_the_rates_again(ticked):
    link, autopilot, clock, events, time_ms = ticked
    requests_before = link.counters['rate_requests']
    sent_before = link.counters['setpoints_sent']
    states: list = []
    link._on_state = states.append
    # LOCAL_POSITION_NED at 4 Hz, attitude at 250 Hz: the position ages up to 0.25 s.
    fly_on(link, autopilot, clock, time_ms, 100, position_every=62)
    assert link.state_name() == 'handed_back'
    assert link.last_error.startswith('telemetry stale: position/velocity')
    assert '(> telemetry_max_age_s 0.1 s)' in link.last_error
    assert len(hold_requests(autopilot)) == 1
    assert link.counters['rate_requests'] > requests_before
    intervals = [m for m in autopilot.commands() if m.param1 == LOCAL_POSITION
                 and m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL]
    assert len(intervals) >= 2 and intervals[-1].param2 == pytest.approx(4000.0)
    # every state is either passed on or counted stale (26 of each 62: 0.1 s of 0.248 s)
    assert len(states) == 52 and link.counters['telemetry_stale'] == 48
    # and nothing was sent once the first stale one came: the hand-back is latched
    assert link.counters['setpoints_sent'] - sent_before == 26
    assert any(level == 'error' and 'stream rates asked for again' in text
               for level, text in events)


def test_a_lockstep_link_has_no_watch():
    params = load_param_file(config_dir() / 'mavlink_bridge.yaml', 'mavlink_bridge')
    link = MavlinkLink(LinkConfig.from_params(params, 2.0, 9.81), real_time=False)
    assert link.watch is None


# --- real time: the simulated vehicle, a bridge process behind a lossy relay ----------------

def test_a_starved_position_stream_stops_the_commands_and_the_rate_comes_back(closing):
    sim = make_sim()
    closing(sim)
    link, events = make_link(sim.port)
    closing(link)
    assert wait_for(lambda: link.flavour == 'px4', DEADLINE_S)
    assert wait_for(lambda: abs(sim.intervals_s[LOCAL_POSITION] - 0.004) < 1e-9, DEADLINE_S)
    link.start_offboard()
    assert wait_for(lambda: link.offboard.active, 10.0, stream(link)), link.offboard.text
    # What a router's REQUEST_DATA_STREAM at 4 Hz does: the position starves, attitude flows.
    sim.streams.set_interval(LOCAL_POSITION, 250_000)
    assert wait_for(lambda: link.state_name() == 'handed_back', DEADLINE_S, stream(link))
    assert link.last_error.startswith('telemetry stale: position/velocity')
    assert wait_for(lambda: sim.mode_name() == 'AUTO.LOITER', DEADLINE_S)
    assert wait_for(lambda: abs(sim.intervals_s[LOCAL_POSITION] - 0.004) < 1e-9, DEADLINE_S)
    assert link.counters['rate_requests'] >= 2 and not link.forwarding()


class LossyRelay:
    """UDP between the bridge (which connects to ``port``) and the vehicle.

    When ``dropping``, every other datagram from the vehicle is lost.
    """

    def __init__(self, vehicle_port: int):
        self.bridge_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.bridge_side.bind(('127.0.0.1', 0))
        self.port = self.bridge_side.getsockname()[1]
        self.vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vehicle = ('127.0.0.1', vehicle_port)
        self.bridge = None
        self.dropping = False
        self.dropped = 0
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        count = 0
        while self._running:
            ready = select.select([self.bridge_side, self.vehicle_side], [], [], 0.05)[0]
            for sock in ready:
                data, source = sock.recvfrom(65536)
                if sock is self.bridge_side:
                    self.bridge = source
                    self.vehicle_side.sendto(data, self.vehicle)
                elif self.bridge is not None:
                    count += 1
                    if self.dropping and count % 2:
                        self.dropped += 1
                        continue
                    self.bridge_side.sendto(data, self.bridge)

    def stop(self):
        self._running = False
        self._thread.join(2.0)
        self.bridge_side.close()
        self.vehicle_side.close()


def test_a_bridge_behind_a_lossy_link_hands_back_and_says_why(ros_env, ros_domain_id,
                                                              tmp_path, closing):
    sim = make_sim(offboard_loss_timeout_s=30.0)
    closing(sim)
    relay = LossyRelay(sim.port)
    closing(relay)
    bridge = start(node_argv('mavlink_bridge', ['mavlink_bridge.yaml'],
                             f'mavlink_bridge:connection:=udpout:127.0.0.1:{relay.port}',
                             'mavlink_bridge:diagnostics_period_s:=0.3',
                             'mavlink_bridge:offboard_on_start:=true',
                             # Only the lost-message bound may act: on a loaded machine the
                             # stand-in's late answers or a slow telemetry path would pass the
                             # real-time bounds first, which other tests pin.
                             *(f'mavlink_bridge:handback.{name}:={value}' for name, value in (
                                 ('missed_fraction', 1.0), ('telemetry_lag_s', 3600.0),
                                 ('telemetry_gap_s', 60.0), ('heartbeat_gap_s', 60.0)))),
                   ros_env, tmp_path / 'bridge.log')
    peer = RosPeer(ros_domain_id)
    reasons: list = []
    peer.node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: reasons.extend(s for s in m.status if s.name == '/mavlink_bridge: link'),
        DIAGNOSTICS_QOS)
    try:
        ctl = StandInController(peer)
        states: list = []
        peer.node.create_subscription(
            String, 'bridge/state', lambda m: states.append(m.data),
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        assert peer.spin_until(lambda: sim.mode_name() == 'OFFBOARD', 30.0), (
            (tmp_path / 'bridge.log').read_text())
        relay.dropping = True
        assert peer.spin_until(lambda: states and states[-1] == 'handed_back', 10.0), (
            states, (tmp_path / 'bridge.log').read_text())
        assert peer.spin_until(lambda: reasons and reasons[-1].message.startswith(
            'handed_back: cannot keep up'), 5.0)
        assert 'autopilot messages lost' in reasons[-1].message, reasons[-1].message
        values = {kv.key: kv.value for kv in reasons[-1].values}
        assert int(values['handbacks']) == 1 and int(values['messages_lost']) > 0
        assert peer.spin_until(lambda: sim.mode_name() == 'AUTO.LOITER')
        assert ctl.odom
    finally:
        peer.close()
        code = stop(bridge)
    log = (tmp_path / 'bridge.log').read_text()
    assert code == 0, log
    assert 'cannot keep up' in log and '"event": "gave_up"' in log


if __name__ == '__main__':
    sys.exit(pytest.main([__file__]))
