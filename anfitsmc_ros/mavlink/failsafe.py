# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The companion's failsafes, checked by the link thread at every tick.

Heartbeat loss, stale setpoints, stream stalls and the hand-back, and what each does:
docs/HARDWARE.md.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

from anfitsmc_ros.core.config import ConfigError, ParamReader, dataclass_defaults

#: The link the checks act on (:class:`~anfitsmc_ros.mavlink.link.MavlinkLink`): typed loosely
#: because link.py imports this module, and an import back would close a circle.
MavlinkLink = Any
#: MAVLink sequence numbers are one byte; a step back of more than half of them is a reorder
#: or a duplicate (a router repeating a frame), not 200 lost messages.
_SEQ_MODULUS = 256
_SEQ_REORDER = 128
#: How fast (s per s) the least lag seen may creep up: 1000 ppm.
LAG_CREEP = 1e-3


def check_heartbeat(link: MavlinkLink, now_s: float) -> None:
    """Declare the link lost after ``heartbeat_timeout_s`` without an autopilot heartbeat."""
    if link.last_heartbeat_s is None or link.link_lost:
        return
    silence_s = now_s - link.last_heartbeat_s
    if silence_s <= link.config.heartbeat_timeout_s:
        return
    link.link_lost = True
    link.offboard.active = False
    link.stream_start_s = None
    link.counters['heartbeat_losses'] += 1
    link.last_error = (f'autopilot heartbeat lost ({silence_s:.1f} s without one): '
                       'streaming stopped')
    link.report('error', link.last_error)


def check_setpoints(link: MavlinkLink, now_s: float) -> None:
    """On stale setpoints: the failsafe action while we hold control, else stop the stream."""
    cfg = link.config
    if link.last_setpoint_s is None or link.failsafe:
        return
    age_s = now_s - link.last_setpoint_s
    if age_s <= cfg.setpoint_timeout_s:
        return
    _stop_commands(link, f'setpoints stale ({age_s:.2f} s > {cfg.setpoint_timeout_s} s)',
                   cfg.failsafe_action, 'setpoint stream stalled')


def hand_back(link: MavlinkLink, reason: str) -> None:
    """Stop the commands for ``reason`` by the stale rule; hand control to the autopilot.

    While the bridge holds control: latched, ``handback_action`` requested, counted in
    ``handbacks``, the state ``handed_back``. Before: the stream stops, nothing commanded.
    """
    if link.failsafe:
        return
    if _stop_commands(link, reason, link.config.handback_action, reason):
        link.handed_back = reason
        link.counters['handbacks'] += 1


def _stop_commands(link: MavlinkLink, reason: str, action: str, stall: str) -> bool:
    """Apply the stale rule; True when it latched the failsafe (the bridge held control)."""
    if not link.offboard.active:
        if link.stream_start_s is not None:
            link.stream_start_s = None
            link.counters['stream_stalls'] += 1
            waiting = ('; the mode is asked for once a new stream has run'
                       if link.offboard.wanted else '')
            link.report('warn', f'{stall} before the bridge holds control: stream stopped, '
                        f'nothing commanded{waiting}')
        return False
    link.stream_start_s = None
    link.failsafe = True
    link.counters['failsafes'] += 1
    link.last_error = f'{reason}: forwarding stopped, {action} requested'
    link.report('error', link.last_error)
    if action == 'land':
        link.land()
    else:
        link.hold()
    return True


@dataclass(frozen=True)
class HandbackBounds:
    """When the companion counts as not keeping up (config/mavlink_bridge.yaml ``handback.*``).

    Every bound is over the link's monotonic clock except ``telemetry_lag_s``, which compares
    it with the autopilot's: a state that arrives later behind the autopilot's clock than the
    earliest one did waited somewhere (a loaded companion, a router's queue).
    """

    enabled: bool = True
    window_s: float = 1.0           # the fractions below are over this much time
    telemetry_gap_s: float = 0.1    # no state for this long
    telemetry_lag_s: float = 0.1    # a state this much later than the least lag seen
    answer_late_s: float = 0.02     # a command later than this after its odometry: a missed period
    missed_fraction: float = 0.25   # of the states in the window answered late
    lost_fraction: float = 0.2      # of the autopilot's messages in the window lost (sequence)
    heartbeat_gap_s: float = 2.5    # no autopilot heartbeat for this long
    min_samples: int = 50           # a fraction counts once the window holds this many

    @classmethod
    def from_params(cls, params: dict, source: str = '<mavlink_bridge>') -> 'HandbackBounds':
        """Validate ``handback.*`` (the nested mapping), errors named by the dotted name."""
        if not isinstance(params, dict):
            raise ConfigError(source, 'handback', 'must be a mapping of hand-back bounds')
        defaults = {f'handback.{key}': value for key, value in dataclass_defaults(cls).items()}
        read = ParamReader({f'handback.{key}': value for key, value in params.items()}, source,
                           defaults)
        unknown = sorted(set(f'handback.{key}' for key in params) - set(defaults))
        if unknown:
            raise ConfigError(source, unknown[0], 'is not a hand-back bound')

        def seconds(key: str) -> float:
            return read.number(f'handback.{key}', positive=True, maximum=3600.0)

        def fraction(key: str) -> float:
            return read.number(f'handback.{key}', positive=True, maximum=1.0)
        return cls(enabled=read.flag('handback.enabled'), window_s=seconds('window_s'),
                   telemetry_gap_s=seconds('telemetry_gap_s'),
                   telemetry_lag_s=seconds('telemetry_lag_s'),
                   answer_late_s=seconds('answer_late_s'),
                   missed_fraction=fraction('missed_fraction'),
                   lost_fraction=fraction('lost_fraction'),
                   heartbeat_gap_s=seconds('heartbeat_gap_s'),
                   min_samples=read.integer('handback.min_samples', 1, 1_000_000))


class RealTimeWatch:
    """Whether the companion keeps up with the autopilot in real time; pure, fed by the link.

    Fed with the time each thing happened (``now_s``, the link's monotonic clock):
    :meth:`message` (each autopilot message and its MAVLink sequence number), :meth:`state`
    (each state and its autopilot stamp), :meth:`answer` (each command and how long after its
    odometry it came), :meth:`heartbeat`. :meth:`check` says why the companion does not keep
    up, or None.
    """

    def __init__(self, bounds: HandbackBounds):
        self.bounds = bounds
        self.lost = 0                       # messages missing from the sequence numbers
        self.late_answers = 0               # commands later than answer_late_s
        self.lag_s = 0.0                    # the last state's lag beyond the least one
        self._last_seq: int | None = None
        self._last_state_s: float | None = None
        self._last_heartbeat_s: float | None = None
        self._least_lag_s: float | None = None
        self._messages: deque = deque()     # (time, lost before this one)
        self._states: deque = deque()       # times
        self._late: deque = deque()         # times of late answers

    def restart(self, now_s: float) -> None:
        """Forget the windows, gaps and the clocks' offset (control starts again).

        The offset is learnt again from the stream that runs before the mode is asked for.
        """
        self._least_lag_s = None
        self.lag_s = 0.0
        self._messages.clear()
        self._states.clear()
        self._late.clear()
        self._last_state_s = None
        self._last_heartbeat_s = now_s if self._last_heartbeat_s is not None else None

    def message(self, now_s: float, seq: int) -> None:
        """One message of the autopilot (its system and component) with its sequence number."""
        lost = 0
        if self._last_seq is None:
            self._last_seq = seq
        else:
            step = (seq - self._last_seq) % _SEQ_MODULUS
            if 0 < step < _SEQ_REORDER:
                lost = step - 1
                self._last_seq = seq
            # else a duplicate or a frame overtaken: neither lost nor newer
        self.lost += lost
        self._messages.append((now_s, lost))

    def state(self, now_s: float, stamp_s: float) -> None:
        """Count one state, received at ``now_s``, stamped ``stamp_s`` by the autopilot."""
        lag_s = now_s - stamp_s
        if self._least_lag_s is not None and self._last_state_s is not None:
            # The two clocks drift apart (a crystal's tens of ppm): the least lag may creep
            # up by LAG_CREEP per second, far faster than drift, far slower than a queue.
            self._least_lag_s += LAG_CREEP * max(now_s - self._last_state_s, 0.0)
        if self._least_lag_s is None or lag_s < self._least_lag_s:
            self._least_lag_s = lag_s
        self.lag_s = lag_s - self._least_lag_s
        self._last_state_s = now_s
        self._states.append(now_s)

    def answer(self, now_s: float, latency_s: float) -> None:
        """Count a command sent ``latency_s`` after the odometry it answers was published."""
        if latency_s > self.bounds.answer_late_s:
            self.late_answers += 1
            self._late.append(now_s)

    def heartbeat(self, now_s: float) -> None:
        """One autopilot heartbeat."""
        self._last_heartbeat_s = now_s

    def check(self, now_s: float) -> str | None:
        """Return the first bound passed at ``now_s`` (the reason, value and bound) or None."""
        b = self.bounds
        start_s = now_s - b.window_s
        for queue in (self._states, self._late):
            while queue and queue[0] < start_s:
                queue.popleft()
        while self._messages and self._messages[0][0] < start_s:
            self._messages.popleft()
        if self._last_heartbeat_s is not None and \
                now_s - self._last_heartbeat_s > b.heartbeat_gap_s:
            return (f'no autopilot heartbeat for {now_s - self._last_heartbeat_s:.2f} s '
                    f'(> handback.heartbeat_gap_s {b.heartbeat_gap_s:g} s)')
        if self._last_state_s is not None and now_s - self._last_state_s > b.telemetry_gap_s:
            return (f'no telemetry for {now_s - self._last_state_s:.3f} s '
                    f'(> handback.telemetry_gap_s {b.telemetry_gap_s:g} s)')
        if self.lag_s > b.telemetry_lag_s:
            return (f'telemetry arrives {self.lag_s:.3f} s late on the autopilot clock '
                    f'(> handback.telemetry_lag_s {b.telemetry_lag_s:g} s)')
        states = len(self._states)
        if states >= b.min_samples and len(self._late) > b.missed_fraction * states:
            return (f'{len(self._late)} of {states} control periods answered later than '
                    f'{b.answer_late_s:g} s in {b.window_s:g} s (> handback.missed_fraction '
                    f'{b.missed_fraction:g})')
        received = len(self._messages)
        lost = sum(entry[1] for entry in self._messages)
        if received >= b.min_samples and lost > b.lost_fraction * (received + lost):
            return (f'{lost} of {received + lost} autopilot messages lost in {b.window_s:g} s '
                    f'(> handback.lost_fraction {b.lost_fraction:g})')
        return None


def check_realtime(link: MavlinkLink, now_s: float) -> None:
    """Hand back when the watch says the companion does not keep up (while holding control)."""
    if link.watch is None or link.failsafe or not link.offboard.active:
        return
    reason = link.watch.check(now_s)
    if reason is not None:
        hand_back(link, f'cannot keep up: {reason}')
