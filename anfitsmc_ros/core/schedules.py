# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The time schedules a scenario declares, compiled for the plant's kernels.

Disturbance and actuator-fault terms (:class:`ScheduleTerm`) are summed per segment between
switching times into a :class:`Schedule`; motor faults (:class:`MotorFault`) become one record
array. The kernels here evaluate both at any RK4 stage time, from the right or from the left.
The file schema that builds them is ``core.scenario``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from anfitsmc_ros.core.jit import hot_kernel

KINDS = ('sin', 'cos', 'constant')


class CompiledSchedule(NamedTuple):
    """A :class:`Schedule` as the kernels read it: piecewise between switching times.

    Segment ``j`` covers ``edges[j] <= t < edges[j + 1]`` (the last one to infinity): the
    vector is ``const[j]`` plus ``wave_counts[j]`` waves ``w``, each
    ``gains[j, w, 0] sin(omega t + phase) + gains[j, w, 1] cos(omega t + phase)`` with
    ``(omega, phase) = waves[j, w]``.
    """

    edges: np.ndarray           # (segments,) s, sorted, edges[0] = 0
    const: np.ndarray           # (segments, size)
    wave_counts: np.ndarray     # (segments,) int64
    waves: np.ndarray           # (segments, most waves, 2): omega rad/s, phase rad
    gains: np.ndarray           # (segments, most waves, 2, size): sin and cos amplitudes


#: One motor fault as the kernels read it (:func:`motor_fault_array`). ``motor`` is the index
#: 0..3; ``stuck_speed_radps`` NaN: not stuck.
MOTOR_FAULT = np.dtype([('start_s', np.float64), ('end_s', np.float64), ('motor', np.int64),
                        ('effectiveness', np.float64), ('stuck_speed_radps', np.float64)])


@dataclass(frozen=True)
class ScheduleTerm:
    """One time-limited signal added to some channels: ``A sin(2 pi f t + phase)``, cos, or A.

    Active for ``start_s <= t < end_s``; ``t`` is the scenario time, so the paper's
    ``sin(3 pi t)`` from 5 s is ``kind: sin, frequency_hz: 1.5, start_s: 5``.
    """

    start_s: float
    end_s: float
    channels: tuple[int, ...]       # indices into the schedule's vector (AXES or INPUTS order)
    kind: str
    amplitude: float
    frequency_hz: float = 0.0
    phase_rad: float = 0.0

    def value(self, t_s: float) -> float:
        """Return the term's value at ``t_s`` (0 outside its window)."""
        if not self.start_s <= t_s < self.end_s:
            return 0.0
        if self.kind == 'constant':
            return self.amplitude
        angle = 2.0 * math.pi * self.frequency_hz * t_s + self.phase_rad
        return self.amplitude * (math.sin(angle) if self.kind == 'sin' else math.cos(angle))


@hot_kernel
def _bisect(edges: np.ndarray, t_s: float, left: bool) -> int:
    """``bisect.bisect_left`` (``left``) or ``bisect_right`` of ``t_s`` in sorted ``edges``."""
    lo, hi = 0, edges.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if (edges[mid] < t_s) if left else not (t_s < edges[mid]):
            lo = mid + 1
        else:
            hi = mid
    return lo


@hot_kernel
def schedule_at_kernel(schedule: CompiledSchedule, t_s: float, left: bool,
                       out: np.ndarray) -> bool:
    """Write a compiled schedule's vector at ``t_s`` into ``out`` (size,); True if it failed.

    ``size`` is ``schedule.const.shape[1]``; ``left`` as in :meth:`Schedule.at`. It fails on a
    wave whose angle is infinite (its sine has no value). ``out`` is a field of the plant's
    stage input in the hot path.
    """
    edges, const, waves, gains = schedule.edges, schedule.const, schedule.waves, schedule.gains
    size = const.shape[1]
    if t_s < 0.0 or (left and t_s <= 0.0):
        for i in range(size):
            out[i] = 0.0
        return False
    segment = _bisect(edges, t_s, left) - 1
    if segment < 0:             # NaN with left=True: the last segment
        segment += edges.shape[0]
    for i in range(size):
        out[i] = const[segment, i]
    failed = False
    for w in range(schedule.wave_counts[segment]):
        angle = waves[segment, w, 0] * t_s + waves[segment, w, 1]
        if math.isinf(angle):
            failed = True
        s, c = math.sin(angle), math.cos(angle)
        for i in range(size):
            a, b = gains[segment, w, 0, i], gains[segment, w, 1, i]
            if a != 0.0 or b != 0.0:
                out[i] += a * s + b * c
    return failed


class Schedule:
    """The sum of :class:`ScheduleTerm` s as a vector of ``size`` channels at any time."""

    def __init__(self, terms: Sequence[ScheduleTerm], size: int):
        self.terms = tuple(terms)
        self.size = size
        self._compile()

    def _compile(self) -> None:
        """Pre-sum the terms between consecutive switching times, into arrays for the kernel.

        The plant evaluates the schedule at every RK4 stage; within one segment the vector is
        ``const + sum_w (a_w sin(omega_w t + phase_w) + b_w cos(omega_w t + phase_w))`` with one
        entry per distinct (omega, phase), so each distinct wave costs one sin and one cos
        however many terms and channels share it (the paper's six terms share one).
        """
        edges = sorted({0.0, *(t.start_s for t in self.terms),
                        *(t.end_s for t in self.terms if math.isfinite(t.end_s))})
        self._edges = edges
        segments = []
        for index, start in enumerate(edges):
            end = edges[index + 1] if index + 1 < len(edges) else math.inf
            const = [0.0] * self.size
            waves: dict[tuple[float, float], tuple[list[float], list[float]]] = {}
            for term in self.terms:
                if not (term.start_s <= start and end <= term.end_s):
                    continue
                if term.kind == 'constant':
                    for i in term.channels:
                        const[i] += term.amplitude
                    continue
                a, b = waves.setdefault((2.0 * math.pi * term.frequency_hz, term.phase_rad),
                                        ([0.0] * self.size, [0.0] * self.size))
                for i in term.channels:
                    (a if term.kind == 'sin' else b)[i] += term.amplitude
            segments.append((const, waves))
        n_waves = max([len(waves) for _, waves in segments] + [1])
        self._const = np.array([const for const, _ in segments]).reshape(len(edges), self.size)
        self._wave_counts = np.array([len(waves) for _, waves in segments], dtype=np.int64)
        self._waves = np.zeros((len(edges), n_waves, 2))
        self._gains = np.zeros((len(edges), n_waves, 2, self.size))
        for index, (_, waves) in enumerate(segments):
            for w, ((omega, phase), (a, b)) in enumerate(waves.items()):
                self._waves[index, w] = (omega, phase)
                self._gains[index, w] = (a, b)

    def compiled(self) -> CompiledSchedule:
        """Return the schedule for the kernels.

        ``schedule_at_kernel(schedule.compiled(), t_s, left, out)`` writes :meth:`at`
        ``(t_s, left)`` into ``out`` (``size`` float64).
        """
        return CompiledSchedule(np.array(self._edges), self._const, self._wave_counts,
                                self._waves, self._gains)

    @property
    def switch_times_s(self) -> tuple[float, ...]:
        """The times at which a term starts or ends."""
        return tuple(self._edges)

    def at(self, t_s: float, left: bool = False) -> list[float]:
        """Return the schedule's vector at ``t_s`` (a new list of floats; zeros before t = 0).

        With ``left=True`` the limit from the left: at a switching time, the value just before
        it. The plant uses it at the end of an RK4 step, so a term switching exactly on a step
        boundary acts on the steps after it only.

        Raises
        ------
        ValueError
            If a wave's angle is infinite (as ``math.sin`` does).
        """
        out = np.empty(self.size)
        if schedule_at_kernel(self.compiled(), float(t_s), bool(left), out):
            raise ValueError('math domain error: an infinite schedule angle')
        return out.tolist()

    def __bool__(self) -> bool:
        return bool(self.terms)


@dataclass(frozen=True)
class MotorFault:
    """Motor ``motor`` (1..4) produces ``effectiveness`` of its healthy thrust and torque.

    With ``stuck_speed_radps`` set instead, the motor is stuck: its speed command is held at
    that value (within the motor limits) whatever the controller asks; a motor lag still
    applies, as to any command.
    """

    start_s: float
    end_s: float
    motor: int
    effectiveness: float = 1.0
    stuck_speed_radps: float | None = None

    def active(self, t_s: float, left: bool = False) -> bool:
        """Whether the fault acts at ``t_s`` (``left``: the limit from the left)."""
        return _fault_active(motor_fault_array((self,)), 0, float(t_s), bool(left))


def motor_fault_array(faults: Sequence[MotorFault]) -> np.ndarray:
    """Return the motor faults as one (n,) :data:`MOTOR_FAULT` record array for the kernels."""
    rows = [(f.start_s, f.end_s, f.motor - 1, f.effectiveness,
             math.nan if f.stuck_speed_radps is None else f.stuck_speed_radps) for f in faults]
    return np.array(rows, dtype=MOTOR_FAULT).reshape(len(rows))


@hot_kernel
def _fault_active(faults: np.ndarray, j: int, t_s: float, left: bool) -> bool:
    start, end = faults[j].start_s, faults[j].end_s
    return (start < t_s <= end) if left else (start <= t_s < end)


@hot_kernel
def motor_effectiveness_kernel(faults: np.ndarray, t_s: float, left: bool,
                               out: np.ndarray) -> None:
    """Write the effectiveness of motors 1..4 at ``t_s`` into ``out`` (4,).

    ``faults`` is :func:`motor_fault_array`; overlapping faults on one motor multiply.
    """
    for i in range(4):
        out[i] = 1.0
    for j in range(faults.shape[0]):
        if _fault_active(faults, j, t_s, left):
            out[faults[j].motor] *= faults[j].effectiveness


@hot_kernel
def stuck_speeds_kernel(faults: np.ndarray, t_s: float, left: bool, out: np.ndarray) -> None:
    """Write each motor's stuck speed at ``t_s`` into ``out`` (4,; NaN: free).

    The last active fault of a motor wins.
    """
    for i in range(4):
        out[i] = math.nan
    for j in range(faults.shape[0]):
        stuck = faults[j].stuck_speed_radps
        if not math.isnan(stuck) and _fault_active(faults, j, t_s, left):
            out[faults[j].motor] = stuck


def motor_effectiveness_at(faults: Sequence[MotorFault], t_s: float,
                           left: bool = False) -> list[float]:
    """Effectiveness of motors 1..4 at ``t_s`` (overlapping faults on one motor multiply).

    ``left=True`` gives the limit from the left, as :meth:`Schedule.at`.
    """
    out = np.empty(4)
    motor_effectiveness_kernel(motor_fault_array(faults), float(t_s), bool(left), out)
    return out.tolist()


def stuck_speeds_at(faults: Sequence[MotorFault], t_s: float,
                    left: bool = False) -> list[float | None]:
    """Return each motor's (1..4) stuck speed at ``t_s`` (None: free); the last fault wins."""
    out = np.empty(4)
    stuck_speeds_kernel(motor_fault_array(faults), float(t_s), bool(left), out)
    return [None if math.isnan(v) else v for v in out.tolist()]
