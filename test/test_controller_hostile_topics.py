# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The input sweep's odometry on the real ``ControllerNode``: what the node makes of the gate.

Odometry outside the envelope (body rates 1e200 rad/s, 1e150 m/s, x = 1e6 m two periods
ahead, frame ``map``) and a burst of 10 000 NaN odometry, each handed to the node's own
callback as the bytes DDS delivers: no command stamped with a refused sample, no internals
vector (the flight's log) for it, and the real stream's commands exactly the core's without
the odd messages (no one-message divergence). One stamp inside ``odom_future_tolerance_s``
never locks the real stream out; a forged /clock and three odometry an hour ahead never move
the timeline (the node's steady clock advanced per message, so load cannot make a silence).

The node is built in this process (test_odometry_fuzz.py); its publishers are captured.
"""
from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose
from rclpy.serialization import deserialize_message, serialize_message
from geometry_msgs.msg import WrenchStamped

from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.nodes import messages
from node_harness import PERIOD_NS
from test_nodes_controller import _expected, _knots, _reference_controller, _states
from test_odometry_fuzz import _Captured, _run_controller, _wrench_values
from test_odometry_fuzz import _private_domain  # noqa: F401  (autouse fixture)


def _stamp_ns(data) -> int:
    return messages.time_ns(deserialize_message(data, WrenchStamped).header.stamp)


def _odd(state: VehicleState, what: str) -> tuple[VehicleState, str]:
    p, v, q, w = (state.position_m, state.velocity_mps, state.quaternion_wxyz,
                  state.body_rates_radps)
    if what == 'rates':
        return VehicleState(p, v, q, np.array([0.0, 0.0, 1e200])), 'odom'
    if what == 'velocity':
        return VehicleState(p, np.array([1e150, 0.0, 0.0]), q, w), 'odom'
    if what == 'position':
        return VehicleState(np.array([1e6, p[1], p[2]]), v, q, w), 'odom'
    return state, 'map'


def _captured(node) -> tuple[_Captured, _Captured]:
    wrenches, internals = _Captured(), _Captured()
    node._wrench_pub, node._attitude_pub, node._internals_pub = wrenches, _Captured(), internals
    return wrenches, internals


def _answer_as_the_core(node, wrenches, core, trajectory, state, k: int) -> None:
    """Send step ``k``'s odometry; its command must be the core controller's, stamped k."""
    node._on_odometry(serialize_message(messages.state_to_odometry(state, k * PERIOD_NS)))
    command, _ = _expected(core, trajectory, state, k * PERIOD_NS)
    assert _stamp_ns(wrenches.sent[-1]) == k * PERIOD_NS
    assert_allclose(_wrench_values(wrenches.sent[-1]), command.inputs(), rtol=1e-12,
                    atol=1e-12)


def test_odometry_outside_the_envelope_never_reaches_the_law_the_log_or_the_stamps():
    times_ns, samples = _knots()
    states = _states(30, seed=11)
    core, trajectory = _reference_controller(times_ns, samples)
    odd_at = {5: 'rates', 10: 'velocity', 15: 'position', 20: 'frame'}

    def body(node) -> None:
        wrenches, internals = _captured(node)
        node._on_reference(serialize_message(messages.knots_to_trajectory_msg(times_ns,
                                                                              samples)))
        for k, state in enumerate(states):
            if k in odd_at:
                odd, frame = _odd(states[k - 1], odd_at[k])
                sent, logged = len(wrenches.sent), len(internals.sent)
                # Two periods ahead of the last answered sample (k - 1).
                node._on_odometry(serialize_message(messages.state_to_odometry(
                    odd, (k + 1) * PERIOD_NS, frame_id=frame)))
                assert len(internals.sent) == logged, odd_at[k]
                assert len(wrenches.sent) == sent + 1, odd_at[k]
                assert _stamp_ns(wrenches.sent[-1]) == (k - 1) * PERIOD_NS
                assert_allclose(_wrench_values(wrenches.sent[-1]),
                                _wrench_values(wrenches.sent[-2]), rtol=0, atol=0)
            _answer_as_the_core(node, wrenches, core, trajectory, state, k)
        assert len(internals.sent) == len(states)
        counts = node._gate.counts
        assert counts['odometry_outside_envelope'] == len(odd_at)
        assert counts['odometry_out_of_order'] == counts['odometry_future'] == 0
        assert counts['new_flights'] == 0 and counts['odometry_late'] == 0
    _run_controller(body)


def test_a_burst_of_10000_nan_odometry_holds_only_the_answered_stamp():
    times_ns, samples = _knots()
    states = _states(8, seed=13)
    core, trajectory = _reference_controller(times_ns, samples)
    nan_state = VehicleState(np.array([np.nan, 0.0, 1.0]), states[0].velocity_mps,
                             states[0].quaternion_wxyz, states[0].body_rates_radps)

    def body(node) -> None:
        wrenches, internals = _captured(node)
        node._on_reference(serialize_message(messages.knots_to_trajectory_msg(times_ns,
                                                                              samples)))
        for k, state in enumerate(states[:4]):
            node._on_odometry(serialize_message(messages.state_to_odometry(state,
                                                                           k * PERIOD_NS)))
            _expected(core, trajectory, state, k * PERIOD_NS)
        sent, logged = len(wrenches.sent), len(internals.sent)
        for k in range(4, 10_004):        # each stamped one period after the one before
            node._on_odometry(serialize_message(messages.state_to_odometry(nan_state,
                                                                           k * PERIOD_NS)))
        held = wrenches.sent[sent:]
        assert held and len(held) <= 10_000 and len(internals.sent) == logged
        assert {_stamp_ns(data) for data in held} == {3 * PERIOD_NS}
        assert node._gate.counts['odometry_rejected'] == 10_000
        # The real stream goes on where it was: the core's commands, as if no NaN came.
        for k, state in enumerate(states[4:], start=4):
            _answer_as_the_core(node, wrenches, core, trajectory, state, k)
    _run_controller(body)


def test_one_stamp_inside_the_future_tolerance_never_locks_out_the_real_stream():
    # The sweep: +0.4 s (inside odom_future_tolerance_s) was kept as the last answered and the
    # next 99 real odometry were refused as out of order. Each real sample must be answered
    # with a command of its own stamp, the odd one counted as the gap's odd sample.
    times_ns, samples = _knots()
    states = _states(120, seed=17)

    def body(node) -> None:
        wrenches, internals = _captured(node)
        node._on_reference(serialize_message(messages.knots_to_trajectory_msg(times_ns,
                                                                              samples)))
        for k, state in enumerate(states):
            if k == 20:
                node._on_odometry(serialize_message(messages.state_to_odometry(
                    state, (k - 1) * PERIOD_NS + 400_000_000)))
            node._on_odometry(serialize_message(messages.state_to_odometry(state,
                                                                           k * PERIOD_NS)))
            assert _stamp_ns(wrenches.sent[-1]) == k * PERIOD_NS, k
            assert np.all(np.isfinite(_wrench_values(wrenches.sent[-1])))
        counts = node._gate.counts
        assert counts['odometry_rejected'] == 0 and counts['odometry_gap_returned'] == 1
        assert counts['new_flights'] == 0
    _run_controller(body)


class _SteadyClock:
    """The node's steady clock, advanced one control period per odometry the test sends.

    The gate tells a stream that still flows from one that fell silent by steady time; a
    loaded machine must not turn the first into the second.
    """

    def __init__(self) -> None:
        self.now_s = 1000.0

    def monotonic(self) -> float:
        return self.now_s

    def tick(self) -> None:
        self.now_s += PERIOD_NS * 1e-9


def test_a_forged_clock_and_three_odometry_an_hour_ahead_never_move_the_timeline(monkeypatch):
    # The sweep: /clock forged at +1 h, then three odometry at +1 h, moved the controller to a
    # new timeline and every real odometry after was refused (diverged at 6.2 s). The node
    # takes the forged /clock (its own callback, the bytes DDS delivers) and still refuses the
    # three, holding the answered stamp; the real /clock and stream go on as if none came.
    from anfitsmc_ros.nodes import cdr
    from anfitsmc_ros.nodes import controller as controller_module
    times_ns, samples = _knots()
    states = _states(60, seed=19)
    core, trajectory = _reference_controller(times_ns, samples)
    steady = _SteadyClock()
    monkeypatch.setattr(controller_module, 'time', steady)
    hour_ns = 3600 * 10 ** 9

    def body(node) -> None:
        wrenches, internals = _captured(node)
        node._on_reference(serialize_message(messages.knots_to_trajectory_msg(times_ns,
                                                                              samples)))
        for k, state in enumerate(states):
            if k == 20:
                node._on_clock(cdr.clock_to_cdr(hour_ns))
                logged = len(internals.sent)
                for i in range(3):
                    steady.tick()
                    node._on_odometry(serialize_message(messages.state_to_odometry(
                        state, hour_ns + i * PERIOD_NS)))
                    assert _stamp_ns(wrenches.sent[-1]) == 19 * PERIOD_NS
                assert len(internals.sent) == logged
            node._on_clock(cdr.clock_to_cdr(k * PERIOD_NS))
            steady.tick()
            node._on_odometry(serialize_message(messages.state_to_odometry(state,
                                                                           k * PERIOD_NS)))
            command, _ = _expected(core, trajectory, state, k * PERIOD_NS)
            assert _stamp_ns(wrenches.sent[-1]) == k * PERIOD_NS, k
            assert_allclose(_wrench_values(wrenches.sent[-1]), command.inputs(),
                            rtol=1e-12, atol=1e-12)
        counts = node._gate.counts
        assert counts['odometry_future'] == 3 and counts['new_flights'] == 0
        assert counts['odometry_out_of_order'] == 0
    _run_controller(body, 'use_sim_time:=true')
