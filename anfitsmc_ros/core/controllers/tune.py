# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The coordinate search that tuned the earlier baselines (``config/controller_table2.yaml``).

One method and budget for every law, as plain functions: :func:`tune` on the undisturbed paper
scenario flown at :data:`RATES_HZ`. Method and results: docs/CONTROLLERS.md, "Tuning the
baselines"; the command line: ``python -m anfitsmc_ros.tune_baselines``.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

from anfitsmc_ros.core.config import config_dir, load_yaml
from anfitsmc_ros.core.controllers.gains import load_gains, validate_gains

if TYPE_CHECKING:
    from anfitsmc_ros.core.scenario import Scenario
    from anfitsmc_ros.core.vehicle import VehicleParams

#: Per law, knob name -> (gain, axes it scales).
POSITION = (0, 1, 2)
ATTITUDE = (3, 4, 5)
KNOBS: dict[str, dict[str, tuple[str, tuple[int, ...]]]] = {
    'anfitsmc': {'h_position': ('h', POSITION), 'h_attitude': ('h', ATTITUDE),
                 'mu_position': ('mu', POSITION), 'mu_attitude': ('mu', ATTITUDE)},
    'tsmc': {'beta_position': ('beta', POSITION), 'beta_attitude': ('beta', ATTITUDE),
             'k_position': ('k', POSITION), 'k_attitude': ('k', ATTITUDE)},
    'ftsmc': {'alpha_position': ('alpha', POSITION), 'alpha_attitude': ('alpha', ATTITUDE),
              'k1_position': ('k1', POSITION), 'k1_attitude': ('k1', ATTITUDE)},
    'pid': {'kp_position': ('kp', POSITION), 'kd_position': ('kd', POSITION),
            'kp_attitude': ('kp', ATTITUDE), 'kd_attitude': ('kd', ATTITUDE)},
}
#: Hand-picked round-number start points of the baselines (position x3, then attitude x3).
#: ANFITSMC starts from the file's gains (Table 2). Keys not listed keep the file's values.
START_POINTS: dict[str, dict[str, list[float]]] = {
    'tsmc': {'beta': [2.0] * 3 + [10.0] * 3, 'q_over_p': [0.6] * 6, 'k': [8.0] * 3 + [20.0] * 3,
             'b': [0.1] * 6},
    'ftsmc': {'alpha': [2.0] * 3 + [10.0] * 3, 'beta': [1.0] * 3 + [5.0] * 3,
              'q_over_p': [0.6] * 6, 'k1': [5.0] * 3 + [20.0] * 3, 'k2': [2.0] * 3 + [5.0] * 3,
              'r': [0.5] * 6},
    'pid': {'kp': [4.0] * 3 + [400.0, 400.0, 100.0], 'ki': [0.5] * 3 + [0.0] * 3,
            'kd': [4.0] * 3 + [40.0, 40.0, 20.0]},
}
#: The file whose baselines this search made (and whose other gains it starts from).
TABLE2_PATH = config_dir() / 'controller_table2.yaml'
#: Control rates every candidate is flown at; the cost is the worst of them.
RATES_HZ = (100.0, 250.0)
#: Factors tried per sweep, relative to the best so far (1.0, the incumbent, is not re-run).
FACTORS = ((0.25, 0.5, 2.0, 4.0), (0.7, 0.85, 1.2, 1.4))
SWEEPS = len(FACTORS)


def undisturbed_paper_scenario(path: str | Path | None = None) -> Scenario:
    """Return the paper's scenario with its disturbances and actuator faults removed."""
    from anfitsmc_ros.core.scenario import scenario_from_dict
    path = Path(path) if path is not None else config_dir() / 'scenarios' / 'paper.yaml'
    data = load_yaml(path)
    for key in ('disturbances', 'actuator_faults', 'motor_faults'):
        data.pop(key, None)
    data['name'] = f"{data.get('name', 'paper')}_undisturbed"
    return scenario_from_dict(data, path)


def flight_cost(scenario: Scenario, name: str, gains: dict,
                vehicle: VehicleParams | None = None) -> float:
    """Position RMSE (m) over the whole flight; infinity if it diverged."""
    import numpy as np

    from anfitsmc_ros.core.batch import run_closed_loop
    log, diverged = run_closed_loop(scenario, name, vehicle, gains)
    if diverged:
        return math.inf
    error = log.position_error_m()
    return float(np.sqrt(np.mean(error ** 2)))


def tuning_cost(scenario: Scenario, name: str, gains: dict,
                rates_hz: Sequence[float] = RATES_HZ) -> float:
    """Return the worst :func:`flight_cost` over the control rates ``rates_hz``."""
    worst = 0.0
    for rate in rates_hz:
        cost = flight_cost(dataclasses.replace(scenario, control_rate_hz=rate), name, gains)
        worst = max(worst, cost)
        if math.isinf(worst):
            break
    return worst


def _scaled(gains: dict, name: str, knob: tuple[str, tuple[int, ...]], factor: float) -> dict:
    key, axes = knob
    out = copy.deepcopy(gains)
    values = list(out[name][key])
    for i in axes:
        values[i] = values[i] * factor
    out[name][key] = values
    return out


def tune(name: str, gains: dict | None = None, scenario: Scenario | None = None,
         log: Callable[[str], object] = print) -> tuple[dict, float, int]:
    """Coordinate search for law ``name`` (docs/CONTROLLERS.md, "Tuning the baselines").

    Returns
    -------
    (dict, float, int)
        The tuned gains (whole nested dict), their cost (m) and the evaluations used.
    """
    gains = copy.deepcopy(gains if gains is not None else load_gains(TABLE2_PATH))
    gains[name].update(copy.deepcopy(START_POINTS.get(name, {})))
    scenario = scenario if scenario is not None else undisturbed_paper_scenario()
    best_cost = tuning_cost(scenario, name, gains)
    evaluations = 1
    log(f'{name}: start cost {best_cost:.4f} m')
    factor_of = {knob: 1.0 for knob in KNOBS[name]}
    for sweep in range(SWEEPS):
        for knob, spec in KNOBS[name].items():
            incumbent, chosen = gains, 1.0
            for factor in FACTORS[sweep]:
                trial = _scaled(incumbent, name, spec, factor)
                try:
                    validate_gains(name, trial)
                except ValueError:
                    continue
                cost = tuning_cost(scenario, name, trial)
                evaluations += 1
                log(f'{name}: sweep {sweep + 1} {knob} x{factor:g} -> {cost:.4f} m')
                if cost < best_cost:
                    best_cost, gains, chosen = cost, trial, factor
            factor_of[knob] *= chosen
    log(f'{name}: tuned cost {best_cost:.4f} m after {evaluations} evaluations; factors '
        + ', '.join(f'{k} x{v:.3g}' for k, v in factor_of.items()))
    return gains, best_cost, evaluations


if __name__ == '__main__':
    sys.exit('moved: python -m anfitsmc_ros.tune_baselines')
