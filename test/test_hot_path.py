# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The nodes' hot path idles on events: no polling while no hot message comes.

A real rclpy node and executor on the test's domain; the loop's waits are recorded by wrapping
the real executor's ``spin_once``, and time is the test's own clock, so the verdicts are about
which wait the loop chose, never about how long anything took.
"""
from __future__ import annotations

import time

from nav_msgs.msg import Odometry

from anfitsmc_ros.nodes import HotPath
from anfitsmc_ros.nodes.qos import ODOM_QOS
from node_harness import RosPeer


class _Clock:
    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def _recorded_waits(peer: RosPeer, hot: HotPath, iterations: int) -> list:
    """Run ``hot.spin`` for ``iterations`` turns; the executor timeouts it chose (None: hot)."""
    waits: list = []
    real_spin_once = peer.executor.spin_once

    def spin_once(timeout_sec=None) -> None:
        waits.append(timeout_sec)
        real_spin_once(timeout_sec=0.0)      # what is ready, without waiting for the rest
    peer.executor.spin_once = spin_once
    turns = iter(range(iterations + 1))
    try:
        hot.spin(stop=lambda: next(turns) == iterations)
    finally:
        peer.executor.spin_once = real_spin_once
    return waits


def test_an_idle_node_waits_on_events_and_a_hot_one_serves_every_period(ros_domain_id):
    peer = RosPeer(ros_domain_id, 'hot_path_test')
    try:
        clock = _Clock()
        hot = HotPath(peer.node, peer.executor, service_period_s=0.01, clock=clock)
        # No hot subscription yet (a controller waiting for its reference): event waits only.
        assert hot.idle()
        assert _recorded_waits(peer, hot, 5) == [HotPath.IDLE_WAIT_S] * 5
        seen = []
        subscription = peer.node.create_subscription(Odometry, 'odom', seen.append, ODOM_QOS)
        hot.add(subscription)
        assert hot.idle()                   # subscribed, nothing came yet
        subscription.callback(Odometry())   # a message, however it was taken
        assert len(seen) == 1 and not hot.idle()
        # Hot: the executor is served without waiting (0 s), once per service period.
        assert set(_recorded_waits(peer, hot, 3)) <= {0.0}
        clock.now_s += HotPath.IDLE_AFTER_S + 0.001
        assert hot.idle()
        assert _recorded_waits(peer, hot, 3) == [HotPath.IDLE_WAIT_S] * 3
    finally:
        peer.close()


def test_a_batching_hot_path_sleeps_only_after_a_wake_up_that_took_messages(ros_domain_id):
    peer = RosPeer(ros_domain_id, 'hot_batch_test')
    try:
        clock = _Clock()        # frozen: the node stays hot, the executor is served once
        hot = HotPath(peer.node, peer.executor, service_period_s=0.05, clock=clock,
                      batch_s=0.005)
        sleeps: list = []
        hot._sleep = sleeps.append
        seen = []
        subscription = peer.node.create_subscription(Odometry, 'odom', seen.append, ODOM_QOS)
        hot.add(subscription)
        subscription.callback(Odometry())       # hot from now on
        assert hot.spin_once(0.0) == 0          # the executor's turn, nothing to take
        publisher = peer.node.create_publisher(Odometry, 'odom', ODOM_QOS)
        assert peer.spin_until(lambda: publisher.get_subscription_count() >= 1)
        turns = iter(range(3))
        hot.spin(stop=lambda: next(turns) == 2)     # nothing published: no sleep
        assert sleeps == [] and len(seen) == 1
        publisher.publish(Odometry())
        publisher.publish(Odometry())
        deadline = time.monotonic() + 20.0     # delivery, not a verdict on its speed
        hot.spin(stop=lambda: len(seen) == 3 or time.monotonic() > deadline)
        # One message per subscription and turn (this callback takes no more): a sleep after
        # each of the two turns that took one, none after the empty turns between.
        assert len(seen) == 3 and sleeps == [0.005, 0.005]
    finally:
        peer.close()


def test_precise_wakeups_sets_the_timer_slack_of_the_thread_that_asks():
    import ctypes
    import threading

    from anfitsmc_ros.nodes import TIMER_SLACK_NS, precise_wakeups
    set_timerslack, get_timerslack = 29, 30
    prctl = ctypes.CDLL(None).prctl
    seen = {}

    def ask() -> None:
        prctl(set_timerslack, ctypes.c_ulong(50_000), 0, 0, 0)     # Linux's default
        seen['before'] = prctl(get_timerslack, 0, 0, 0, 0)
        seen['taken'] = precise_wakeups()
        seen['after'] = prctl(get_timerslack, 0, 0, 0, 0)
    thread = threading.Thread(target=ask)   # its own slack: the test process keeps its own
    thread.start()
    thread.join()
    assert seen['before'] == 50_000
    assert seen['taken'] and seen['after'] == TIMER_SLACK_NS
