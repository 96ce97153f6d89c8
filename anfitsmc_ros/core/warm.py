# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Compile the core's kernels (or load them from the cache) before anything waits on them.

``fly`` and the test session call :func:`compile_kernels` before they start a child, so the
children load the cache; a cold compile is announced and its progress reported (docs/CORE.md,
section 3). ``python -m anfitsmc_ros.core.warm`` compiles every part ahead.
"""
from __future__ import annotations

import sys
import threading
import time
from typing import Callable

import numpy as np

from anfitsmc_ros.core import jit

#: What each part compiles: the controller's update, the plant and odometry as plant_sim steps
#: them, the batch simulator's compiled loop. The update and the loop are compiled once per
#: registered law (for its gain record), so both warm every law of the registry.
PARTS = ('controller', 'plant', 'loop')
#: Compilation of each part from an empty cache (s, on one core of a 2-core x86-64 machine):
#: what the announcement quotes. A busy machine takes longer (measured under a load of 15:
#: controller 57 s and plant 173 s of CPU time).
COMPILE_ESTIMATE_S = {'controller': 55.0, 'plant': 95.0, 'loop': 60.0}
#: How often a compilation in progress says it still runs (s).
PROGRESS_PERIOD_S = 10.0


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class _Progress:
    """Announce a compilation, then report its elapsed time every PROGRESS_PERIOD_S."""

    def __init__(self, parts: tuple[str, ...], log: Callable[[str], None]) -> None:
        self._log = log
        self._cold = [part for part in parts if not jit.kernels_cached(part)]
        self._done = threading.Event()
        self._part = ''
        self._start_s = time.monotonic()

    def __enter__(self) -> '_Progress':
        if self._cold:
            estimate_s = sum(COMPILE_ESTIMATE_S[part] for part in self._cold)
            self._log(f'compiling the kernels of {", ".join(self._cold)} once for this version '
                      f'of the core: about {estimate_s:.0f} s (longer on a busy machine); '
                      f'cached afterwards in {jit.numba.config.CACHE_DIR or "numba defaults"}')
            threading.Thread(target=self._report, name='compile progress', daemon=True).start()
        return self

    def part(self, part: str) -> None:
        self._part = part

    def _report(self) -> None:
        while not self._done.wait(PROGRESS_PERIOD_S):
            self._log(f'compiling the kernels of {self._part}: '
                      f'{time.monotonic() - self._start_s:.0f} s so far')

    def __exit__(self, *exc_info) -> None:
        self._done.set()
        if self._cold and exc_info[0] is None:
            self._log(f'kernels compiled in {time.monotonic() - self._start_s:.0f} s')


def _scenario(model: str):
    from anfitsmc_ros.core.scenario import scenario_from_dict
    spec = {
        'name': f'warm_{model}', 'duration_s': 0.02, 'physics_dt_s': 0.001,
        'control_rate_hz': 250.0, 'model': model,
        'initial_state': {'position_m': [0.0, 0.0, 1.0]},
        'reference': {'type': 'hover', 'position_m': [0.0, 0.0, 1.0]},
        'disturbances': [{'start_s': 0.0, 'axes': ['x'], 'kind': 'sin', 'amplitude': 0.1,
                          'frequency_hz': 1.0}],
        'actuator_faults': [{'start_s': 0.0, 'input': 'roll_torque', 'kind': 'constant',
                             'amplitude': 0.01}],
        'sensing': {'delay_s': 0.004, 'seed': 1},
    }
    if model == 'rigid_body':
        spec['plant'] = {'motor_time_constant_s': 0.01, 'rotor_drag_n_s_per_m': 0.1}
        spec['motor_faults'] = [{'start_s': 0.0, 'motor': 1, 'effectiveness': 0.9},
                                {'start_s': 0.0, 'motor': 2, 'stuck_speed_radps': 500.0}]
    return scenario_from_dict(spec, f'<warm-up {model}>')


def compile_kernels(parts: tuple[str, ...] = PARTS,
                    log: Callable[[str], None] = _stderr) -> None:
    """Call every kernel of ``parts`` once (compiling it, or loading it from the cache).

    A process compiles only the parts it runs (a controller ``('controller',)``). Parts not
    in the cache are announced through ``log`` (one line, default stderr) with an estimate, and
    their progress follows; parts in the cache load silently (about a second).

    Raises
    ------
    ValueError
        For a part not in :data:`PARTS`.
    """
    unknown = set(parts) - set(PARTS)
    if unknown:
        raise ValueError(f'compile_kernels: unknown parts {sorted(unknown)}; known: {PARTS}')
    with _Progress(parts, log) as progress:
        _call_kernels(parts, progress)
    for part in parts:
        jit.mark_cached(part)


def _call_kernels(parts: tuple[str, ...], progress: _Progress) -> None:
    from anfitsmc_ros.core.batch import run_closed_loop
    from anfitsmc_ros.core.controllers import registry
    from anfitsmc_ros.core.controllers.step import warm_up
    from anfitsmc_ros.core.metrics import state_diverged
    from anfitsmc_ros.core.plant import make_plant
    from anfitsmc_ros.core.sensing import OdometryModel
    from anfitsmc_ros.core.vehicle import load_vehicle
    if 'controller' in parts:
        progress.part('controller')
        warm_up()
    vehicle = load_vehicle()
    for model in ('paper', 'rigid_body'):
        scenario = _scenario(model)
        if 'plant' in parts:
            progress.part(f'plant ({model})')
            plant = make_plant(scenario, vehicle)
            odometry = OdometryModel(scenario.sensing)
            truth = plant.state()
            odometry.measure(truth)
            state_diverged(truth, scenario.trajectory.sample(0.0))
            plant.step(np.full(4, 0.1) + [vehicle.mass_kg * vehicle.gravity_mps2, 0, 0, 0],
                       scenario.control_period_ns)
            plant.disturbance()
            plant.applied_inputs()
            plant.motor_speeds_radps()
        if 'loop' in parts:
            progress.part(f'loop ({model})')
            for name in registry.names():
                run_closed_loop(scenario, name, vehicle)


if __name__ == '__main__':
    # Ahead of any flight (make venv): the parts named (default every part), announced as above.
    compile_kernels(tuple(sys.argv[1:]) or PARTS)
