# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Batch simulation without ROS: fly a scenario with one or all controllers, print the metrics.

    python -m anfitsmc_ros.sim --scenario config/scenarios/paper.yaml --controller all
    python -m anfitsmc_ros.sim --scenario config/scenarios/paper.yaml --autopilot px4

Options, the table and ``--json``: docs/CORE.md, section 7.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES, load_gains
from anfitsmc_ros.core.entry import command
from anfitsmc_ros.core.metrics import compute_metrics, json_safe
from anfitsmc_ros.core.scenario import Scenario, check_gains_rate, load_scenario
from anfitsmc_ros.core.vehicle import load_vehicle
from anfitsmc_ros.core.warm import compile_kernels
from anfitsmc_ros.mavlink.modes import PROFILES as AUTOPILOTS
from anfitsmc_ros.mavlink.setpoints import MODES as BRIDGE_MODES

_COLUMNS = (  # (header, key, channel of a per-input list or None, format)
    ('rmse_pos_m', 'rmse_position_m', None, '{:10.4f}'),
    ('max_err_m', 'max_position_error_m', None, '{:9.4f}'),
    ('rmse_att_rad', 'rmse_attitude_rad', None, '{:12.4f}'),
    ('rmse_yaw_rad', 'rmse_yaw_rad', None, '{:12.4f}'),
    ('effort_U1', 'effort', 0, '{:9.1f}'),
    ('chat_U1/s', 'chattering_per_s', 0, '{:9.2f}'),
    ('chat_U2/s', 'chattering_per_s', 1, '{:9.3f}'),
    ('sat_share', 'saturation_share', None, '{:9.3f}'),
)


def format_table(results: dict) -> str:
    """Format the per-phase table of every controller in ``results`` (as :func:`run` returns)."""
    header = f'{"controller":10} {"phase_s":>12} ' + ' '.join(h for h, *_ in _COLUMNS)
    lines = [header, '-' * len(header)]
    for name, result in results.items():
        rows = result['phases']
        for index, row in enumerate(rows):
            # Phases are [start, end) except the last, which is closed.
            closing = ']' if index == len(rows) - 1 else ')'
            phase = f'[{row["start_s"]:g}, {row["end_s"]:g}{closing}'
            cells = []
            for title, key, channel, fmt in _COLUMNS:
                value = row[key] if channel is None else row[key][channel]
                cells.append(fmt.format(value).rjust(len(title)))
            lines.append(f'{name:10} {phase:>12} ' + ' '.join(cells))
        if result['diverged']:
            lines.append(f'{name:10} DIVERGED at t = {result["end_time_s"]:.3f} s')
    return '\n'.join(lines)


def run(scenario_path: str, controllers: list[str], vehicle_path: str | None = None,
        gains_path: str | None = None, autopilot: str | None = None,
        bridge_mode: str = 'attitude') -> tuple[dict, Scenario]:
    """Fly the scenario with each controller; ``({name: {diverged, phases, ...}}, scenario)``.

    ``autopilot`` (``px4``, ``ardupilot``) flies the MAVLink twin with ``bridge_mode``.
    """
    scenario = load_scenario(scenario_path)
    vehicle = load_vehicle(vehicle_path)
    gains = load_gains(gains_path)
    if gains_path is not None:      # the shipped file's rate gives way to any scenario's
        check_gains_rate(scenario, gains, gains_path)
    # Announced (stderr) if not in the cache, and outside each flight's wall time.
    compile_kernels(('loop',) if autopilot is None else ('controller', 'plant'),
                    laws=controllers)
    results = {}
    for name in controllers:
        start = time.perf_counter()
        if autopilot is None:
            log, diverged = run_closed_loop(scenario, name, vehicle, gains)
        else:
            from anfitsmc_ros.mavlink.twin import run_mavlink_twin
            log, diverged = run_mavlink_twin(scenario_path, name, autopilot, bridge_mode,
                                             vehicle, gains)
        results[name] = {
            'diverged': diverged,
            'phases': compute_metrics(log, scenario.phases),
            'end_time_s': float(log.stamp_s[-1]) if len(log) else 0.0,
            'wall_time_s': time.perf_counter() - start,
            'log': log,
        }
    return results, scenario


def positions_file(text: str) -> Path:
    """Read the ``--positions`` file: a ``.npz`` name in an existing folder (argparse type).

    numpy would append ``.npz`` to any other name (``/`` becomes ``/.npz``), writing a file
    that was not named.
    """
    path = Path(text)
    if text.endswith(('/', '.')) or path.is_dir():
        raise argparse.ArgumentTypeError(f'{text!r} is a folder: name a .npz file')
    if path.suffix != '.npz':
        raise argparse.ArgumentTypeError(f'{text!r}: the file name must end in .npz')
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f'{text!r}: no folder {str(path.parent)!r}')
    return path


@command('sim')
def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (``sim``); returns the exit status."""
    parser = argparse.ArgumentParser(
        prog='sim', description='Fly a scenario without ROS and print the per-phase metrics.')
    parser.add_argument('--scenario', required=True, help='scenario YAML file')
    parser.add_argument('--controller', default='anfitsmc',
                        choices=list(CONTROLLER_TYPES) + ['all'],
                        help='controller to fly, or all of them in turn (default anfitsmc)')
    parser.add_argument('--vehicle', default=None,
                        help='vehicle param file (default config/vehicle.yaml)')
    parser.add_argument('--gains', default=None,
                        help='controller param file (default config/controller.yaml)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--autopilot', choices=AUTOPILOTS, default=None,
                        help='fly the MAVLink closed loop (the twin of a lockstep fly --mavlink) '
                             'with the simulated vehicle behaving as this autopilot')
    parser.add_argument('--bridge-mode', choices=BRIDGE_MODES, default='attitude',
                        help='with --autopilot: the setpoint the bridge sends (default attitude)')
    parser.add_argument('--positions', default=None, type=positions_file,
                        help="with --json: also write each flight's stamps and positions "
                             '(.npz, arrays <controller>_stamp_s, <controller>_position_m)')
    args = parser.parse_args(argv)
    if args.autopilot is None and args.bridge_mode != 'attitude':
        parser.error('--bridge-mode only applies with --autopilot')
    if args.bridge_mode == 'actuator' and args.autopilot == 'ardupilot':
        parser.error('--bridge-mode actuator needs --autopilot px4')
    names = list(CONTROLLER_TYPES) if args.controller == 'all' else [args.controller]
    # A bad scenario, vehicle or gains file is a ConfigError / GainError naming file and key:
    # the command wrapper prints it and exits 2.
    results, scenario = run(args.scenario, names, args.vehicle, args.gains,
                            args.autopilot, args.bridge_mode)
    if args.positions:
        import numpy as np
        np.savez(args.positions, **{f'{n}_{key}': getattr(r['log'], key)
                                    for n, r in results.items()
                                    for key in ('stamp_s', 'position_m')})
    if args.json:
        out = {name: {'diverged': r['diverged'], 'phases': r['phases']}
               for name, r in results.items()}
        print(json.dumps(json_safe(out), indent=1, allow_nan=False))
    else:
        print(f'scenario {scenario.name} ({scenario.model} model, {scenario.duration_s:g} s, '
              f'control {scenario.control_rate_hz:g} Hz, physics {scenario.physics_dt_s:g} s)')
        print(format_table(results))
        walls = ', '.join(f'{n} {r["wall_time_s"]:.2f} s' for n, r in results.items())
        print(f'wall time: {walls}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
