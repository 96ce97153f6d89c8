# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The controller's input gate: which odometry the law answers, repeats or refuses.

Pure logic on stamps (integer ns), the steady clock (s) and the node clock (ns): the envelope,
order, future stamps, gaps, holds, staleness, the end of a flight and the start of a new one.
The controller node turns messages into calls and verdicts into publications; the rules are in
docs/NODES.md, "The odometry gate".
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from anfitsmc_ros.core import envelope
from anfitsmc_ros.core.controllers.base import MAX_STEP_PERIODS
from anfitsmc_ros.core.timebase import control_step_s, ns_to_s
from anfitsmc_ros.core.types import VehicleState

ANSWER = 'answer'
REPEAT = 'repeat'
REFUSE = 'refuse'
#: Diagnostic levels (diagnostic_msgs/DiagnosticStatus values).
OK, WARN, ERROR = 0, 1, 2
#: Silence of the answered stream (control periods of steady time, at most odom_timeout_s)
#: after which a sample that does not continue it starts a new flight. Shorter silences are a
#: stream that still flows: a sample off its timeline is refused, so one odd message never
#: takes the law away from the real stream.
SWITCH_PERIODS = 25

COUNTERS = ('odometry_received', 'odometry_rejected', 'odometry_outside_envelope',
            'odometry_out_of_order', 'odometry_future', 'odometry_late', 'odometry_gap_held',
            'odometry_gap_returned', 'commands_held', 'commands_nonfinite', 'new_flights')


@dataclass
class Verdict:
    """What to do with one odometry sample.

    ``action`` is ANSWER (run the law: over ``dt_s``, None meaning one period; after a restart
    when ``new_flight`` says why), REPEAT (send the last command again: the same stamp) or
    REFUSE (``key`` and ``reason``; send the held command stamped ``hold_ns``, the odometry it
    answers, unless that is None; ``stop`` when the node stops commanding now).
    """

    action: str
    dt_s: float | None = None
    new_flight: str = ''
    returned: bool = False
    key: str = ''
    reason: str = ''
    hold_ns: int | None = None
    stop: str = ''


class OdometryGate:
    """The rules between the odometry stream and the law, with the counters they keep.

    Parameters
    ----------
    period_ns
        The control period (ns).
    odom_timeout_s, future_tolerance_s, norm_tolerance
        The node parameters of those names (mutable attributes of the same names).
    """

    def __init__(self, period_ns: int, odom_timeout_s: float, future_tolerance_s: float,
                 norm_tolerance: float) -> None:
        self.period_ns = int(period_ns)
        self.odom_timeout_s = float(odom_timeout_s)
        self.future_tolerance_s = float(future_tolerance_s)
        self.norm_tolerance = float(norm_tolerance)
        self.counts = dict.fromkeys(COUNTERS, 0)
        self.last_ns: int | None = None        # the stamp last answered
        self.last_wall_s: float | None = None  # steady time it was answered
        self.has_command = False
        # The answered sample before a gap beyond the law's cap, while the gap's sample is not
        # continued: a later sample between the two shows the gap's sample was the odd one.
        self._before_gap: tuple[int, float] | None = None
        self._stopped: tuple[str, bool] | None = None    # (cause, with the odometry age)
        self.flight_finished = False
        self._refused_since_stop = False
        self.last_problem = ''
        self._problem_this_flight = False
        self.last_new_flight = ''

    # -------------------------------------------------------------------------- verdicts
    def admit(self, t_ns: int, state: VehicleState, frame_id: str, child_frame_id: str,
              now_s: float, clock_ns: int,
              newest_clock_ns: Callable[[], int] | None = None) -> Verdict:
        """Judge one sample stamped ``t_ns`` at steady time ``now_s``.

        ``clock_ns`` is the node clock; ``newest_clock_ns`` (sim time) the newest /clock not
        yet taken, asked only when the stamp looks ahead of ``clock_ns``.
        """
        self.counts['odometry_received'] += 1
        problem = envelope.odometry_problem(state, frame_id, child_frame_id,
                                            self.norm_tolerance)
        if problem:
            self.counts['odometry_outside_envelope'] += 1
            return self.refuse('odometry_envelope', f'odometry rejected: {problem}', now_s)
        tolerance_ns = int(self.future_tolerance_s * 1e9)
        if t_ns > clock_ns + tolerance_ns and newest_clock_ns is not None:
            clock_ns = max(clock_ns, newest_clock_ns())
        if t_ns > clock_ns + tolerance_ns:
            self.counts['odometry_future'] += 1
            return self.refuse('odometry_future', (
                f'odometry rejected: stamp {ns_to_s(t_ns):.9g} s is '
                f'{ns_to_s(t_ns - clock_ns):.6g} s ahead of the node clock '
                f'({ns_to_s(clock_ns):.9g} s; odom_future_tolerance_s = '
                f'{self.future_tolerance_s:g})'), now_s)
        if self.last_ns is None:
            return Verdict(ANSWER)
        last_ns, silent_s = self.last_ns, now_s - self.last_wall_s
        if t_ns == last_ns:
            if self.has_command and not self._stopped:
                return Verdict(REPEAT)
            self.counts['odometry_out_of_order'] += 1
            return self.refuse('odometry_out_of_order', (
                f'odometry rejected: stamp {t_ns} ns was answered already and the node is '
                'not commanding'), now_s)
        if self._before_gap is not None:
            before_ns, before_wall_s = self._before_gap
            if before_ns < t_ns < last_ns and \
                    t_ns - before_ns <= int((now_s - before_wall_s) * 1e9) + tolerance_ns:
                return Verdict(ANSWER, control_step_s(t_ns, before_ns, self.period_ns),
                               returned=True)
        jump_ns = t_ns - last_ns
        if 0 < jump_ns <= int(silent_s * 1e9) + tolerance_ns or \
                (last_ns < 0 and 0 <= t_ns <= tolerance_ns):
            # The second case: flight time starting (negative pre-flight stamps, then 0).
            return Verdict(ANSWER, control_step_s(t_ns, last_ns, self.period_ns))
        if self._stopped or silent_s >= self.switch_s:
            direction = 'back' if jump_ns < 0 else 'ahead'
            return Verdict(ANSWER, new_flight=(
                f'odometry stamps jumped {direction} from {ns_to_s(last_ns):.9g} s to '
                f'{ns_to_s(t_ns):.9g} s after {silent_s:.3g} s without odometry'))
        if jump_ns < 0:
            self.counts['odometry_out_of_order'] += 1
            return self.refuse('odometry_out_of_order', (
                f'odometry rejected: stamp {t_ns} ns is not after the last one answered '
                f'({last_ns} ns) while that stream still flows'), now_s)
        self.counts['odometry_future'] += 1
        return self.refuse('odometry_future', (
            f'odometry rejected: stamp {ns_to_s(t_ns):.9g} s jumps {ns_to_s(jump_ns):.6g} s '
            f'ahead of the last one answered within {silent_s:.3g} s (another clock?; '
            f'odom_future_tolerance_s = {self.future_tolerance_s:g})'), now_s)

    @property
    def switch_s(self) -> float:
        """Silence (s) after which a sample off the answered timeline starts a new flight."""
        return min(SWITCH_PERIODS * ns_to_s(self.period_ns), self.odom_timeout_s)

    def answered(self, t_ns: int, now_s: float, verdict: Verdict, steps_held: int = 0) -> str:
        """Record that the law answered ``t_ns``; the stop text it ends ('' if commanding).

        ``steps_held``: the samples the law answered with its states held (a gap).
        """
        resumed = self.stop_text(now_s) if self._stopped else ''
        self._stopped = None
        self.flight_finished = False
        self._refused_since_stop = False
        last_ns = self.last_ns
        if verdict.new_flight:
            self.counts['new_flights'] += 1
            self.last_new_flight = f'{verdict.new_flight}; the law restarted'
            self._problem_this_flight = False
            self._before_gap = None
        elif verdict.returned:
            self.counts['odometry_gap_returned'] += 1
            self._before_gap = None
        elif last_ns is not None and t_ns - last_ns > MAX_STEP_PERIODS * self.period_ns:
            self._before_gap = (last_ns, self.last_wall_s)
        else:
            self._before_gap = None
        if last_ns is not None and not verdict.new_flight and t_ns - last_ns > self.period_ns:
            self.counts['odometry_late'] += 1
        self.counts['odometry_gap_held'] += steps_held
        self.last_ns, self.last_wall_s = t_ns, now_s
        self.has_command = True
        return resumed

    def refuse(self, key: str, reason: str, now_s: float, odometry: bool = True) -> Verdict:
        """Refuse a sample (``odometry``: the input, else the law's own output): hold or stop."""
        if odometry:
            self.counts['odometry_rejected'] += 1
        self.last_problem = reason
        self._problem_this_flight = True
        if self._stopped:
            self._refused_since_stop = True
            return Verdict(REFUSE, key=key, reason=reason)
        if not self.has_command:
            return Verdict(REFUSE, key=key, reason=reason,
                           stop=self._stop(f'{reason}; no command to hold', False, now_s))
        if now_s - self.last_wall_s > self.odom_timeout_s:
            return Verdict(REFUSE, key=key, reason=reason, stop=self._stop(reason, True, now_s))
        self.counts['commands_held'] += 1
        return Verdict(REFUSE, key=key, reason=reason, hold_ns=self.last_ns)

    def watch(self, now_s: float) -> str:
        """Stop when the odometry went stale; the stop text then ('' otherwise)."""
        if self._stopped or self.last_wall_s is None:
            return ''
        if now_s - self.last_wall_s > self.odom_timeout_s:
            return self._stop('odometry stale', True, now_s)
        return ''

    def _stop(self, cause: str, with_age: bool, now_s: float) -> str:
        self._stopped = (cause, with_age)
        return self.stop_text(now_s)

    # ------------------------------------------------------------------------- reporting
    @property
    def stopped(self) -> bool:
        """Whether the node is not commanding."""
        return self._stopped is not None

    def odometry_age_s(self, now_s: float) -> float:
        """Steady time since the last answered odometry (inf before any)."""
        return math.inf if self.last_wall_s is None else now_s - self.last_wall_s

    def stop_text(self, now_s: float) -> str:
        """Why the node is not commanding, with the odometry age as of ``now_s``."""
        if self._stopped is None:
            return ''
        cause, with_age = self._stopped
        if not with_age:
            return cause
        return (f'{cause}; no valid odometry for {self.odometry_age_s(now_s):.3f} s '
                f'(odom_timeout_s = {self.odom_timeout_s:g})')

    def status(self, now_s: float) -> tuple[int, str]:
        """(level, message) of the gate: never OK while it refuses.

        OK after the flight's normal end only until a sample is refused.
        """
        if self._stopped and self.flight_finished and not self._refused_since_stop:
            return OK, ('flight ended (plant_sim finished); not commanding: '
                        f'{self.stop_text(now_s)}')
        if self._stopped:
            text = self.stop_text(now_s)
            if self._refused_since_stop and self.last_problem not in text:
                text += f'; refused since: {self.last_problem}'
            return ERROR, text
        if self.last_wall_s is None:
            return WARN, 'waiting for odometry' + (f'; {self.last_problem}'
                                                   if self.last_problem else '')
        flight = f' ({self.last_new_flight})' if self.last_new_flight else ''
        if self._problem_this_flight:
            return WARN, f'commanding{flight}; last problem: {self.last_problem}'
        return OK, f'commanding{flight}'
