# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The one Python closed loop (core.batch.fly_steps) on a plant of its own: order and stop rules.

A recording plant and a recording controller log every call, so the lockstep order (observe,
reference, judge, odometry, answer, fly; the last answer logged, not flown) and the three ways a
flight ends early (a diverged state, a refused state, a command the plant cannot fly) are
checked on the calls themselves, not on numbers of a flight.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from anfitsmc_ros.core.batch import fly_steps
from anfitsmc_ros.core.controllers.base import InputRefused
from anfitsmc_ros.core.reference import Hover
from anfitsmc_ros.core.types import Command, VehicleState

PERIOD_NS = 4_000_000


def _state(z_m: float = 1.0) -> VehicleState:
    return VehicleState(np.array([0.0, 0.0, z_m]), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]),
                        np.zeros(3))


class RecordingPlant:
    """Hovers at 1 m; from step ``far_from`` on it is 100 m away (a diverged state)."""

    def __init__(self, calls: list, far_from: int = -1, unflyable_at: int = -1):
        self.calls, self.far_from, self.unflyable_at = calls, far_from, unflyable_at

    def observe(self, k):
        self.calls.append(('observe', k))
        return k * PERIOD_NS, _state(100.0 if 0 <= self.far_from <= k else 1.0)

    def odometry(self, observed):
        self.calls.append(('odometry',))
        return observed

    def flyable(self, command):
        self.calls.append(('flyable',))
        return len([c for c in self.calls if c == ('flyable',)]) - 1 != self.unflyable_at

    def fly(self, k, t_ns, command):
        self.calls.append(('fly', k, t_ns))


class RecordingController:
    name, dt_s = 'recording', PERIOD_NS / 1e9

    def __init__(self, calls: list, refuse_at: int = -1):
        self.calls, self.refuse_at, self.answered = calls, refuse_at, 0

    def reset(self):
        pass

    def update(self, t_s, state, reference, dt_s=None):
        self.calls.append(('update', t_s, dt_s))
        if self.answered == self.refuse_at:
            raise InputRefused('too large for the law')
        self.answered += 1
        return Command(14.7, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))


def _fly(steps=3, **rules):
    calls = []
    refuse_at = rules.pop('refuse_at', -1)
    plant = RecordingPlant(calls, **rules)
    log, diverged = fly_steps(plant, RecordingController(calls, refuse_at),
                              Hover([0.0, 0.0, 1.0]), steps, PERIOD_NS)
    return calls, log, diverged


def test_each_step_observes_answers_then_flies_and_the_last_answer_is_not_flown():
    calls, log, diverged = _fly(steps=3)
    assert not diverged and len(log) == 3
    step = PERIOD_NS / 1e9
    # dt None: the nominal period (timebase.control_step_s), so the controller integrates with
    # the very float it was built with.
    assert calls == [
        ('observe', 0), ('odometry',), ('update', 0.0, None), ('flyable',), ('fly', 0, 0),
        ('observe', 1), ('odometry',), ('update', step, None), ('flyable',),
        ('fly', 1, PERIOD_NS),
        ('observe', 2), ('odometry',), ('update', 2 * step, None), ('flyable',)]


def test_a_diverged_state_ends_the_flight_before_the_controller_sees_it():
    calls, log, diverged = _fly(steps=4, far_from=2)
    assert diverged and len(log) == 2
    assert calls[-1] == ('observe', 2)


def test_a_refused_state_ends_the_flight_unlogged():
    calls, log, diverged = _fly(steps=4, refuse_at=1)
    assert diverged and len(log) == 1
    assert calls[-1][0] == 'update' and math.isclose(calls[-1][1], PERIOD_NS / 1e9)


@pytest.mark.parametrize('at', [0, 2])
def test_a_command_the_plant_cannot_fly_is_logged_and_ends_the_flight(at):
    calls, log, diverged = _fly(steps=4, unflyable_at=at)
    assert diverged and len(log) == at + 1
    assert calls[-1] == ('flyable',)
    assert ('fly', at, at * PERIOD_NS) not in calls
