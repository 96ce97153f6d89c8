# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Compile the core's kernels (or load them from the cache) before anything waits on them.

numba compiles a kernel at its first call: about a minute for all of them once after a change
of the core's sources (core.jit), a second from the cache afterwards. A process that must
answer in time (a node in lockstep, a test's child) calls the part it runs first; ``fly`` and
the test session call :func:`compile_kernels` before they start any child, so the children load
the cache instead of compiling inside the flight's timeouts.
"""
from __future__ import annotations

import numpy as np

#: What each part compiles: the controller's update, the plant and odometry as plant_sim steps
#: them, the batch simulator's compiled loop. The update and the loop are compiled once per
#: registered law (for its gain record), so both warm every law of the registry.
PARTS = ('controller', 'plant', 'loop')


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


def compile_kernels(parts: tuple[str, ...] = PARTS) -> None:
    """Call every kernel of ``parts`` once (compiling it, or loading it from the cache).

    Raises
    ------
    ValueError
        For a part not in :data:`PARTS`.
    """
    unknown = set(parts) - set(PARTS)
    if unknown:
        raise ValueError(f'compile_kernels: unknown parts {sorted(unknown)}; known: {PARTS}')
    from anfitsmc_ros.core.batch import run_closed_loop
    from anfitsmc_ros.core.controllers import registry
    from anfitsmc_ros.core.controllers.step import warm_up
    from anfitsmc_ros.core.metrics import state_diverged
    from anfitsmc_ros.core.plant import make_plant
    from anfitsmc_ros.core.sensing import OdometryModel
    from anfitsmc_ros.core.vehicle import load_vehicle
    if 'controller' in parts:
        warm_up()
    vehicle = load_vehicle()
    for model in ('paper', 'rigid_body'):
        scenario = _scenario(model)
        if 'plant' in parts:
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
            for name in registry.names():
                run_closed_loop(scenario, name, vehicle)
