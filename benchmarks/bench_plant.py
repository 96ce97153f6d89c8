# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the compiled plant: 5000 ``advance_plant`` calls from a numba loop.

    python benchmarks/bench_plant.py [--repeats 7] [--scenarios paper motor_loss realistic]

Per scenario: 5000 held-input intervals of 4 ms (20 s of flight, 20 000 RK4 steps at 1 kHz),
hover thrust with small random torques, as a compiled closed loop calls the plant. Prints the
median wall time over the repeats (after one warm-up run) and the time per RK4 step. Goal
(docs/CORE.md, compiled kernels): <= 8 ms per 20 000 RK4 steps.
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

from anfitsmc_ros.core.config import config_dir  # noqa: E402
from anfitsmc_ros.core.jit import kernel  # noqa: E402
from anfitsmc_ros.core.plant import PlantData, advance_plant, make_plant  # noqa: E402
from anfitsmc_ros.core.scenario import load_scenario  # noqa: E402
from anfitsmc_ros.core.vehicle import load_vehicle  # noqa: E402

CALLS = 5000
INTERVAL_NS = 4_000_000


@kernel
def _fly(plant: PlantData, x: np.ndarray, t_ns: int, interval_ns: int, inputs: np.ndarray) -> int:
    """Call the plant once per row of ``inputs`` from ``t_ns``, as a compiled closed loop does.

    The start time is an argument, as in the batch loop: a literal 0 here would have numba
    compile the whole plant once more for the signature ``t_ns: Literal[int](0)`` (minutes on
    a busy machine) instead of linking the one plant_sim and the loop already cached.
    """
    for k in range(inputs.shape[0]):
        t_ns = advance_plant(plant, x, t_ns, interval_ns, inputs[k])
    return t_ns


def bench(name: str, repeats: int) -> tuple[float, int, bool]:
    """Return the median seconds of ``CALLS`` calls, the RK4 steps per run, a finite end."""
    vehicle = load_vehicle()
    scenario = load_scenario(config_dir() / 'scenarios' / f'{name}.yaml')
    plant = make_plant(scenario, vehicle)
    if INTERVAL_NS % plant.physics_dt_ns:
        raise SystemExit(f'{name}: physics step does not divide {INTERVAL_NS} ns')
    rng = np.random.default_rng(3)
    weight_n = vehicle.mass_kg * vehicle.gravity_mps2
    inputs = np.column_stack((weight_n * (1.0 + 0.05 * rng.standard_normal(CALLS)),
                              1e-3 * rng.standard_normal((CALLS, 3))))
    args = plant.kernel_data()
    _fly(args, plant.kernel_state().copy(), 0, INTERVAL_NS, inputs)   # warm-up, compilation
    times_s = []
    for _ in range(repeats):
        x = plant.kernel_state().copy()
        start = time.perf_counter()
        _fly(args, x, 0, INTERVAL_NS, inputs)
        times_s.append(time.perf_counter() - start)
    return (statistics.median(times_s), CALLS * INTERVAL_NS // plant.physics_dt_ns,
            bool(np.all(np.isfinite(x.view(np.float64)))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=7)
    parser.add_argument('--scenarios', nargs='+', default=['paper', 'motor_loss', 'realistic'])
    args = parser.parse_args()
    print(f'machine: {platform.platform()}; os.cpu_count() = {os.cpu_count()}; '
          f'Python {platform.python_version()}; load average {os.getloadavg()[0]:.2f}')
    print(f'{CALLS} advance_plant calls of {INTERVAL_NS / 1e6:g} ms from a numba loop, '
          f'medians of {args.repeats} runs (goal <= 8 ms per 20 000 RK4 steps)')
    for name in args.scenarios:
        median_s, steps, finite = bench(name, args.repeats)
        print(f'{name:12s} {median_s * 1e3:7.2f} ms  {median_s / steps * 1e9:6.0f} ns per RK4 '
              f'step ({steps} steps{"" if finite else "; the state diverged"})')


if __name__ == '__main__':
    main()
