# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the ROS-free core: update time per call, the controller kernel alone, the batch.

    python benchmarks/bench_core.py [--repeats 5]

Prints medians over the repeats and the machine. Goals (docs/SYSTEM_RULES.md#performance-goals):
ANFITSMC update <= 20 us; the paper's 20 s scenario (RK4 1 kHz, control 250 Hz) <= 1 s wall.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from anfitsmc_ros.core.batch import run_closed_loop  # noqa: E402
from anfitsmc_ros.core.config import config_dir  # noqa: E402
from anfitsmc_ros.core.controllers import (  # noqa: E402
    CONTROLLER_TYPES, load_gains, make_controller)
from anfitsmc_ros.core.controllers.step import controller_step  # noqa: E402
from anfitsmc_ros.core.internals import INTERNALS_SIZE  # noqa: E402
from anfitsmc_ros.core.jit import kernel  # noqa: E402
from anfitsmc_ros.core.plant import make_plant  # noqa: E402
from anfitsmc_ros.core.reference import PiecewiseTrajectory, trajectory_knots  # noqa: E402
from anfitsmc_ros.core.scenario import load_scenario  # noqa: E402
from anfitsmc_ros.core.timebase import ns_to_s  # noqa: E402
from anfitsmc_ros.core.types import REFERENCE_RECORD, STATE_RECORD, fill_record  # noqa: E402
from anfitsmc_ros.core.vehicle import load_vehicle  # noqa: E402


def _record_flight(scenario, vehicle, gains):
    """Record the (t, state, reference, inputs) the ANFITSMC loop sees on the paper scenario."""
    period_ns = scenario.control_period_ns
    controller = make_controller('anfitsmc', vehicle, gains, ns_to_s(period_ns))
    plant = make_plant(scenario, vehicle)
    reference = PiecewiseTrajectory(*trajectory_knots(scenario.trajectory, scenario.duration_s,
                                                      period_ns))
    steps = []
    for k in range(len(reference.times_s)):
        t_s = ns_to_s(k * period_ns)
        state, target = plant.state(), reference.sample(t_s)
        inputs = controller.update(t_s, state, target).inputs()
        steps.append((t_s, state, target, inputs))
        plant.step(inputs, period_ns)
    return steps


@kernel
def _kernel_loop(controller_args, times_s, states, references, step_s, rows, quats):
    """Call the controller kernel on every recorded step from compiled code; count refusals."""
    refused = 0
    for k in range(times_s.shape[0]):
        status = controller_step(controller_args, times_s[k], states[k], references[k], step_s,
                                 rows[k], quats[k])
        refused += status != 0
    return refused


def _kernel_alone(name, scenario, vehicle, gains, steps, repeats):
    """Median time (us) of one controller_step called from a compiled loop."""
    times_s = np.array([t_s for t_s, _, _, _ in steps])
    states = np.zeros(len(steps), STATE_RECORD)
    references = np.zeros(len(steps), REFERENCE_RECORD)
    for k, (_, state, reference, _) in enumerate(steps):
        fill_record(states[k], state)
        fill_record(references[k], reference)
    rows, quats = np.zeros((len(steps), INTERNALS_SIZE)), np.zeros((len(steps), 4))
    per_call_us = []
    for _ in range(repeats):
        controller = make_controller(name, vehicle, gains, ns_to_s(scenario.control_period_ns))
        start = time.perf_counter_ns()
        _kernel_loop(controller.kernel_args(), times_s, states, references, controller.dt_s,
                     rows, quats)
        per_call_us.append((time.perf_counter_ns() - start) / 1e3 / len(steps))
    return statistics.median(per_call_us)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=5)
    args = parser.parse_args()
    scenario = load_scenario(config_dir() / 'scenarios' / 'paper.yaml')
    vehicle, gains = load_vehicle(), load_gains()
    print(f'machine: {platform.platform()}; {platform.processor() or platform.machine()}; '
          f'os.cpu_count() = {os.cpu_count()}; Python {platform.python_version()} '
          f'({platform.python_implementation()}); load average {os.getloadavg()[0]:.2f}')
    print(f'scenario: {scenario.name}, {scenario.duration_s:g} s, '
          f'RK4 {1 / scenario.physics_dt_s:g} Hz, control {scenario.control_rate_hz:g} Hz; '
          f'medians of {args.repeats} runs')

    steps = _record_flight(scenario, vehicle, gains)
    per_call_us, p99_us = [], []
    for _ in range(args.repeats):
        controller = make_controller('anfitsmc', vehicle, gains,
                                     ns_to_s(scenario.control_period_ns))
        calls = []
        for t_s, state, target, _ in steps:
            start = time.perf_counter_ns()
            controller.update(t_s, state, target)
            calls.append(time.perf_counter_ns() - start)
        calls.sort()
        per_call_us.append(statistics.median(calls) / 1e3)
        p99_us.append(calls[int(0.99 * len(calls))] / 1e3)
    print(f'anfitsmc update: median {statistics.median(per_call_us):.1f} us per call, '
          f'p99 {statistics.median(p99_us):.1f} us ({len(steps)} calls per run; goal <= 20 us)')

    for name in CONTROLLER_TYPES:
        print(f'{name} controller_step from a compiled loop: median '
              f'{_kernel_alone(name, scenario, vehicle, gains, steps, args.repeats):.2f} us '
              'per call (the states of the ANFITSMC flight)')

    plant_s = []
    for _ in range(args.repeats):
        plant = make_plant(scenario, vehicle)
        start = time.perf_counter()
        for _, _, _, inputs in steps[:-1]:
            plant.step(inputs, scenario.control_period_ns)
        plant_s.append(time.perf_counter() - start)
    print(f'plant alone (paper model, 20 000 RK4 steps with the schedules): '
          f'{statistics.median(plant_s):.3f} s')

    # Wall time is the goal; the process CPU time beside it shows what other jobs sharing the
    # cores added to it.
    for name in CONTROLLER_TYPES:
        walls, cpus = [], []
        for _ in range(args.repeats):
            start, start_cpu = time.perf_counter(), time.process_time()
            run_closed_loop(scenario, name, vehicle, gains)
            walls.append(time.perf_counter() - start)
            cpus.append(time.process_time() - start_cpu)
        print(f'batch simulator, paper scenario, {name:8}: median {statistics.median(walls):.3f} s'
              f' wall (min {min(walls):.3f}, max {max(walls):.3f}; goal <= 1 s), '
              f'CPU {statistics.median(cpus):.3f} s')


if __name__ == '__main__':
    main()
