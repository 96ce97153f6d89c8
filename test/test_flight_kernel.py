# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The compiled closed loop (core.batch.fly_kernel) against the Python loop, bit for bit.

The Python loop calls ``update()`` once a step (what a duck-typed controller gets, and what the
nodes do message by message); the compiled loop calls the same kernels from inside numba. Every
scenario family member, every law, and jittered stamps (the loop pauses for command-filter
coefficients of new step lengths) must give the very same log.
"""
from __future__ import annotations

import numpy as np
import pytest

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import config_dir
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES, load_gains, make_controller
from anfitsmc_ros.core.internals import INTERNALS_LAYOUT
from anfitsmc_ros.core.scenario import flown_vehicle, load_scenario, scenario_path
from anfitsmc_ros.core.timebase import ns_to_s
from anfitsmc_ros.core.vehicle import load_vehicle


def _stack(log) -> np.ndarray:
    return np.column_stack([getattr(log, name).reshape(len(log), -1)
                            for name, _ in INTERNALS_LAYOUT])


class UpdateOnly:
    """A controller seen through update() alone: run_closed_loop takes its Python loop."""

    def __init__(self, controller):
        self._controller = controller

    def update(self, *args):
        return self._controller.update(*args)


def _both(scenario, name, stamps_ns=None, duration_s=None, gains=None):
    if duration_s is not None:
        scenario.duration_s = duration_s
    vehicle = load_vehicle()
    gains = load_gains() if gains is None else gains
    period_s = ns_to_s(scenario.control_period_ns)
    compiled = make_controller(name, flown_vehicle(scenario, vehicle), gains, period_s)
    python = make_controller(name, flown_vehicle(scenario, vehicle), gains, period_s)
    fast = run_closed_loop(scenario, name, vehicle, gains, controller=compiled,
                           stamps_ns=stamps_ns)
    slow = run_closed_loop(scenario, name, vehicle, gains, controller=UpdateOnly(python),
                           stamps_ns=stamps_ns)
    return fast, slow, compiled, python


@pytest.mark.parametrize('scenario_name', ['paper', 'sensing', 'realistic', 'stuck_motor',
                                           'motor_lag', 'x_frame'])
@pytest.mark.parametrize('name', CONTROLLER_TYPES)
def test_the_compiled_loop_is_the_python_loop(scenario_name, name):
    (log, diverged), (log_py, diverged_py), compiled, python = _both(
        load_scenario(scenario_path(scenario_name)), name, duration_s=6.0)
    assert diverged == diverged_py
    assert len(log) == len(log_py) > 0
    np.testing.assert_array_equal(_stack(log), _stack(log_py))
    # The controller object ends where update() leaves it.
    np.testing.assert_array_equal(np.asarray(compiled.integral), np.asarray(python.integral))


def test_jittered_stamps_pause_for_filter_coefficients_and_match():
    scenario = load_scenario(scenario_path('paper'))
    period_ns = scenario.control_period_ns
    rng = np.random.default_rng(5)
    # Late and early stamps on the physics grid, a gap longer than MAX_STEP_PERIODS too.
    steps = rng.choice([period_ns - 1_000_000, period_ns, period_ns + 1_000_000], size=900)
    steps[400] = 5 * period_ns
    stamps = np.concatenate(([0], np.cumsum(steps))).tolist()
    (log, diverged), (log_py, diverged_py), compiled, python = _both(scenario, 'anfitsmc',
                                                                     stamps_ns=stamps)
    assert not diverged and not diverged_py and len(log) == len(stamps)
    np.testing.assert_array_equal(_stack(log), _stack(log_py))
    assert compiled.steps_held == python.steps_held == 1


def test_a_divergence_ends_both_loops_at_the_same_step():
    # TSMC with the earlier gains (Table 2's file) loses the vehicle with a stuck motor.
    scenario = load_scenario(scenario_path('stuck_motor'))
    table2 = load_gains(config_dir() / 'controller_table2.yaml')
    (log, diverged), (log_py, diverged_py), _, _ = _both(scenario, 'tsmc', gains=table2)
    assert diverged and diverged_py and len(log) == len(log_py)
    np.testing.assert_array_equal(_stack(log), _stack(log_py))
