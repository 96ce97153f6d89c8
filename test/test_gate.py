# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The odometry gate (core/gate.py) on its own: order, future stamps, gaps, holds, new flights.

Every refusal path is held to two rules: the held command carries the stamp of the odometry it
answers (never the refused one's), and the status is never OK while the gate refuses.
"""
from __future__ import annotations

import numpy as np
import pytest

from anfitsmc_ros.core import gate as gate_module
from anfitsmc_ros.core.gate import ANSWER, ERROR, OK, REFUSE, REPEAT, WARN, OdometryGate
from anfitsmc_ros.core.types import VehicleState

PERIOD_NS = 4_000_000
PERIOD_S = 0.004
S = 1_000_000_000


def _state(x: float = 0.0, speed: float = 0.0) -> VehicleState:
    return VehicleState(np.array([x, 0.0, 1.0]), np.array([speed, 0.0, 0.0]),
                        np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))


class Flight:
    """Drives a gate as the node does; the steady clock advances one period per sample."""

    def __init__(self, timeout_s: float = 0.5, tolerance_s: float = 0.5):
        self.gate = OdometryGate(PERIOD_NS, timeout_s, tolerance_s, 1e-3)
        self.now_s = 100.0
        self.clock_ns = 0
        self.answered: list[int] = []
        self.held: list[int] = []
        self.restarts = 0

    def send(self, t_ns: int, state: VehicleState | None = None, frame: str = 'odom',
             advance_s: float = PERIOD_S):
        self.now_s += advance_s
        self.clock_ns = max(self.clock_ns, t_ns)
        verdict = self.gate.admit(t_ns, state or _state(), frame, 'base_link', self.now_s,
                                  self.clock_ns)
        if verdict.action == ANSWER:
            self.restarts += bool(verdict.new_flight)
            self.gate.answered(t_ns, self.now_s, verdict)
            self.answered.append(t_ns)
        elif verdict.action == REFUSE and verdict.hold_ns is not None:
            self.held.append(verdict.hold_ns)
        return verdict

    def stream(self, first_k: int, count: int) -> None:
        for k in range(first_k, first_k + count):
            assert self.send(k * PERIOD_NS).action == ANSWER, k


def test_a_nominal_stream_is_answered_one_period_at_a_time_and_a_repeat_repeats():
    flight = Flight()
    flight.stream(0, 10)
    assert flight.send(9 * PERIOD_NS).action == REPEAT
    verdict = flight.send(10 * PERIOD_NS)
    assert verdict.action == ANSWER and verdict.dt_s is None and not verdict.new_flight
    assert flight.gate.status(flight.now_s) == (OK, 'commanding')


def test_outside_the_envelope_is_refused_held_at_the_answered_stamp_and_moves_nothing():
    flight = Flight()
    flight.stream(0, 5)
    verdict = flight.send(5 * PERIOD_NS, _state(x=1e6))
    assert verdict.action == REFUSE and 'pose.pose.position.x = 1e+06 m' in verdict.reason
    assert verdict.hold_ns == 4 * PERIOD_NS          # the odometry it answers, not 5
    assert flight.gate.last_ns == 4 * PERIOD_NS
    flight.stream(5, 5)                               # the real stream goes on untouched
    assert flight.gate.counts['odometry_outside_envelope'] == 1
    level, message = flight.gate.status(flight.now_s)
    assert level == WARN and 'position' in message


@pytest.mark.parametrize('frame', ['map', ''])
def test_another_frame_is_refused_naming_it(frame):
    flight = Flight()
    flight.stream(0, 2)
    verdict = flight.send(2 * PERIOD_NS, frame=frame)
    assert verdict.action == REFUSE and f"header.frame_id = {frame!r} is not 'odom'" in \
        verdict.reason


def test_a_second_flight_from_stamp_zero_is_a_new_flight_after_the_first_ended():
    flight = Flight()
    flight.stream(0, 50)
    flight.gate.flight_finished = True
    flight.now_s += 3.0                       # the plant restarts: seconds without odometry
    assert flight.gate.watch(flight.now_s)
    assert flight.gate.status(flight.now_s)[0] == OK     # the normal end of a flight
    verdict = flight.send(0)
    assert verdict.action == ANSWER and verdict.new_flight and verdict.dt_s is None
    assert 'jumped back from 0.196 s to 0 s' in verdict.new_flight
    flight.stream(1, 20)
    assert flight.gate.counts['new_flights'] == 1
    assert flight.gate.counts['odometry_out_of_order'] == 0
    level, message = flight.gate.status(flight.now_s)
    assert level == OK and 'the law restarted' in message


def test_stamps_that_jump_back_while_the_stream_flows_are_refused_until_it_falls_silent():
    # A bag played in a loop: the old timeline stops, the new one starts at once. Refused
    # (held, WARN) for the switch time only, then a new flight: the stream is never locked out.
    flight = Flight()
    flight.stream(1000, 50)
    refused = 0
    for k in range(100):
        verdict = flight.send(k * PERIOD_NS)
        if verdict.action == REFUSE:
            refused += 1
            assert verdict.hold_ns == 1049 * PERIOD_NS
            assert flight.gate.status(flight.now_s)[0] == WARN
        else:
            break
    assert verdict.new_flight and refused == gate_module.SWITCH_PERIODS - 1
    flight.stream(k + 1, 10)


def test_one_old_stamp_while_the_stream_flows_is_refused_and_starts_no_flight():
    flight = Flight()
    flight.stream(0, 30)
    verdict = flight.send(3 * PERIOD_NS)
    assert verdict.action == REFUSE and verdict.key == 'odometry_out_of_order'
    assert verdict.hold_ns == 29 * PERIOD_NS
    flight.stream(30, 30)
    assert flight.restarts == 0


def test_one_stamp_inside_the_future_tolerance_never_locks_out_the_real_stream():
    flight = Flight()
    flight.stream(0, 20)
    odd = flight.send(19 * PERIOD_NS + 400_000_000)     # +0.4 s: within the tolerance
    assert odd.action == ANSWER
    back = flight.send(20 * PERIOD_NS)
    assert back.action == ANSWER and back.returned and back.dt_s is None
    flight.stream(21, 100)
    assert flight.gate.counts['odometry_rejected'] == 0
    assert flight.gate.counts['odometry_gap_returned'] == 1 and flight.restarts == 0


def test_a_forged_clock_and_three_odometry_an_hour_ahead_never_lock_out_the_real_stream():
    flight = Flight()
    flight.stream(0, 20)
    hour_ns = 3600 * S
    flight.clock_ns = hour_ns                  # the forged /clock
    for i in range(3):
        verdict = flight.send(hour_ns + i * PERIOD_NS, advance_s=0.0)
        assert verdict.action == REFUSE and verdict.key == 'odometry_future'
        assert verdict.hold_ns == 19 * PERIOD_NS
    flight.stream(20, 100)
    assert flight.restarts == 0 and flight.gate.last_ns == 119 * PERIOD_NS


def test_a_stamp_ahead_of_the_node_clock_is_refused_and_the_newest_clock_is_asked():
    gate = OdometryGate(PERIOD_NS, 0.5, 0.5, 1e-3)
    verdict = gate.admit(2 * S, _state(), 'odom', 'base_link', 1.0, 0)
    assert verdict.action == REFUSE and 'ahead of the node clock' in verdict.reason
    assert gate.admit(2 * S, _state(), 'odom', 'base_link', 1.0, 0,
                      newest_clock_ns=lambda: 2 * S).action == ANSWER


def test_flight_time_starting_is_taken_and_continues_the_law():
    flight = Flight()
    flight.stream(-2500, 10)                   # pre-flight stamps, -10 s
    verdict = flight.send(0)
    assert verdict.action == ANSWER and not verdict.new_flight


@pytest.mark.parametrize('path', ['envelope', 'clock', 'order', 'jump', 'law', 'command',
                                  'repeat_stopped'])
def test_no_refusal_leaves_the_status_ok(path):
    flight = Flight(timeout_s=0.05)
    flight.stream(0, 10)
    flight.gate.flight_finished = True
    if path == 'repeat_stopped':
        flight.now_s += 1.0
        flight.gate.watch(flight.now_s)
    gate = flight.gate
    t_ns = 10 * PERIOD_NS
    if path == 'envelope':
        verdict = flight.send(t_ns, _state(speed=1e150))
    elif path == 'clock':
        verdict = gate.admit(t_ns + 10 * S, _state(), 'odom', 'base_link', flight.now_s, t_ns)
    elif path == 'order':
        verdict = flight.send(2 * PERIOD_NS)
    elif path == 'jump':
        verdict = flight.send(t_ns + 100 * S)
    elif path == 'law':
        verdict = gate.refuse('odometry_refused', 'refused by the law', flight.now_s)
    elif path == 'command':
        verdict = gate.refuse('command_nonfinite', 'non-finite command', flight.now_s,
                              odometry=False)
    else:
        verdict = flight.send(9 * PERIOD_NS)
    assert verdict.action == REFUSE
    assert gate.status(flight.now_s)[0] != OK, (path, gate.status(flight.now_s))
    # After the timeout the refusal stops the commands: ERROR, never the OK of a flight's end.
    flight.now_s += 1.0
    gate.watch(flight.now_s)
    gate.refuse('odometry_refused', 'refused again', flight.now_s)
    assert gate.status(flight.now_s)[0] == ERROR


def test_refused_from_the_start_stops_with_nothing_to_hold():
    gate = OdometryGate(PERIOD_NS, 0.5, 0.5, 1e-3)
    verdict = gate.admit(0, _state(x=float('nan')), 'odom', 'base_link', 1.0, 0)
    assert verdict.action == REFUSE and verdict.hold_ns is None
    assert 'no command to hold' in verdict.stop
    assert gate.status(1.0)[0] == ERROR


def test_stale_odometry_stops_and_valid_odometry_resumes_saying_after_what():
    flight = Flight(timeout_s=0.3)
    flight.stream(0, 5)
    flight.now_s += 0.5
    assert 'odometry stale' in flight.gate.watch(flight.now_s)
    level, message = flight.gate.status(flight.now_s)
    assert level == ERROR and 'odom_timeout_s = 0.3' in message
    verdict = flight.gate.admit(10 * PERIOD_NS, _state(), 'odom', 'base_link', flight.now_s,
                                10 * PERIOD_NS)
    assert verdict.action == ANSWER and not verdict.new_flight
    assert 'odometry stale' in flight.gate.answered(10 * PERIOD_NS, flight.now_s, verdict)
    assert flight.gate.status(flight.now_s)[0] == OK


def _rates(rates_radps: float) -> VehicleState:
    return VehicleState(np.array([0.0, 0.0, 1.0]), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]),
                        np.array([0.0, rates_radps, 0.0]))


@pytest.mark.parametrize('state, frame, named', [
    (_rates(1e200), 'odom', 'twist.twist.angular.y = 1e+200 rad/s is outside the envelope '
                            '(|twist.twist.angular.y| <= 100 rad/s)'),
    (_state(speed=1e150), 'odom', 'twist.twist.linear: norm 1e+150 m/s is outside the envelope '
                                  '(<= 100 m/s)'),
    (_state(x=1e6), 'odom', 'pose.pose.position.x = 1e+06 m is outside the envelope '
                            '(|pose.pose.position.x| <= 10000 m)'),
    (_state(), 'map', "header.frame_id = 'map' is not 'odom'"),
], ids=['rates_1e200', 'velocity_1e150', 'position_1e6', 'frame_map'])
def test_one_odometry_outside_the_envelope_two_periods_ahead_moves_nothing(state, frame, named):
    # The sweep's one-message divergence: x = 1e6 m two periods ahead. Refused naming field,
    # value and bound; held at the answered stamp; the timeline and the real stream untouched.
    flight = Flight()
    flight.stream(0, 10)
    verdict = flight.send(11 * PERIOD_NS, state, frame=frame)
    assert verdict.action == REFUSE and verdict.key == 'odometry_envelope'
    assert named in verdict.reason and '\n' not in verdict.reason
    assert verdict.hold_ns == 9 * PERIOD_NS and flight.gate.last_ns == 9 * PERIOD_NS
    # The next real sample is one period after the last answered, before the odd one's stamp.
    verdict = flight.send(10 * PERIOD_NS)
    assert verdict.action == ANSWER and verdict.dt_s is None and not verdict.returned
    flight.stream(11, 100)
    counts = flight.gate.counts
    assert counts['odometry_rejected'] == counts['odometry_outside_envelope'] == 1
    assert counts['odometry_out_of_order'] == counts['odometry_future'] == 0
    assert flight.restarts == 0 and counts['odometry_late'] == 0


def test_a_burst_of_nan_odometry_never_gives_a_command_a_stamp_it_does_not_answer():
    # 10 000 NaN odometry, each stamped one period after the one before: every held command
    # carries the last answered stamp (the sweep found 6 246 future-stamped ones), the gate
    # stops after odom_timeout_s and valid odometry is answered at once after the burst.
    flight = Flight(timeout_s=0.5)
    flight.stream(0, 10)
    nan = _state(x=float('nan'))
    stops = 0
    for k in range(10, 10_010):
        verdict = flight.send(k * PERIOD_NS, nan)
        assert verdict.action == REFUSE and 'pose.pose.position.x = nan' in verdict.reason
        assert verdict.hold_ns in (None, 9 * PERIOD_NS)
        stops += bool(verdict.stop)
    assert set(flight.held) == {9 * PERIOD_NS} and flight.gate.last_ns == 9 * PERIOD_NS
    # Held for odom_timeout_s of steady time (one period per sample), then stopped once.
    assert abs(len(flight.held) - 0.5 / PERIOD_S) <= 1 and stops == 1 and flight.gate.stopped
    assert flight.gate.status(flight.now_s)[0] == ERROR
    assert flight.gate.counts['odometry_rejected'] == 10_000
    verdict = flight.send(10_010 * PERIOD_NS)
    assert verdict.action == ANSWER
    flight.stream(10_011, 10)
    assert flight.gate.status(flight.now_s)[0] != ERROR
