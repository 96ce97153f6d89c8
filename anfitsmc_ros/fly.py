# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``fly``: fly a scenario through ROS 2 — plant, reference, controller and recorder as processes.

    python -m anfitsmc_ros.fly                         # the paper scenario, ANFITSMC, lockstep
    python -m anfitsmc_ros.fly --controller all --output flights
    python -m anfitsmc_ros.fly --campaign config/campaigns/smoke.yaml --replay 3 --output DIR

The command line only; the flight is ``anfitsmc_ros.flight``. Outputs, replay and exit codes:
docs/NODES.md and the README.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path
from typing import Sequence

from anfitsmc_ros.campaign.replay import replay_case, write_case
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES, load_gains
from anfitsmc_ros.core.entry import command
from anfitsmc_ros.core.metrics import json_safe
from anfitsmc_ros.core.scenario import check_gains_rate, load_scenario, scenario_path
from anfitsmc_ros.core.warm import compile_ahead
from anfitsmc_ros.flight.commands import ROUTERS
from anfitsmc_ros.flight.mavlink_flight import BridgeGaveUp, fly_mavlink
from anfitsmc_ros.flight.output import (REPLAY_DIR, OutputError, adopt_flight, flight_folder,
                                        prepare_output, write_marker)
from anfitsmc_ros.flight.processes import INTERRUPTS, ChildFailed, child_env
from anfitsmc_ros.flight.results import (DEFAULT_MAX_ERROR_M, FlightResult,
                                         diverged_controllers, over_error_bound, print_summary)
from anfitsmc_ros.flight.simulated_flight import fly_one
from anfitsmc_ros.mavlink.modes import PROFILES as MAVLINK_PROFILES
from anfitsmc_ros.mavlink.setpoints import MODES as MAVLINK_MODES

#: Exit codes of fly.
EXIT_OK, EXIT_CHILD_FAILED, EXIT_USAGE, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
#: ``--mavlink``: the bridge gave up (mode refused, signing mismatch, heartbeat lost, failsafe).
EXIT_BRIDGE_GAVE_UP = 4
#: The exit codes as ``fly --help`` lists them.
EXIT_CODES_HELP = ('exit codes: 0 done; 1 a child failed (or the report could not be written); '
                   '2 bad arguments, scenario, campaign or output folder; 3 a flight diverged '
                   'or passed --max-error-m (everything is still written: bag, metrics.json, '
                   'report); '
                   '4 with --mavlink, the bridge gave up (its reason is printed); '
                   '130 interrupted')


def _positive(text: str) -> float:
    """Read a finite number > 0 (an argparse type; argparse names the option before the error)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f'{text!r}: must be a finite number > 0')
    return value


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """``fly``'s options, checked (a bad value or combination exits 2 naming it)."""
    parser = argparse.ArgumentParser(
        prog='fly', description='Fly a scenario through ROS 2 (plant, reference, controller and '
        'recorder as child processes) and print the per-phase metrics computed from the bag.',
        epilog=EXIT_CODES_HELP)
    parser.add_argument('--controller', default='anfitsmc',
                        choices=list(CONTROLLER_TYPES) + ['all'],
                        help='control law, or all of them in turn (default anfitsmc)')
    parser.add_argument('--scenario', default='',
                        help='scenario file or a name in config/scenarios (default: paper)')
    replay = parser.add_argument_group(
        'replaying one sample of a Monte Carlo campaign (docs/CAMPAIGNS.md)')
    replay.add_argument('--campaign', default=None, metavar='FILE',
                        help='campaign file (with --replay): its drawn case, and its vehicle '
                        'and gains files if it names them, are written to DIR/replay/ and '
                        'flown as --scenario DIR/replay/scenario.yaml would be')
    replay.add_argument('--replay', type=int, default=None, metavar='ID',
                        help='with --campaign: the sample to fly (0 .. samples - 1)')
    replay.add_argument('--seed', type=int, default=None, metavar='S',
                        help="with --campaign: seed of the draws (default the campaign file's)")
    replay.add_argument('--samples', type=int, default=None, metavar='N',
                        help='with --campaign: samples of the run ID comes from (default the '
                        "campaign file's; it only bounds ID)")
    parser.add_argument('--gains', default=None, metavar='FILE',
                        help="the controller's param file in place of config/controller.yaml "
                             '(e.g. config/controller_table2.yaml, or one with '
                             'allocation.odometry_delay_s for late odometry); not with --campaign '
                             'or --mavlink')
    parser.add_argument('--real-time', action='store_true',
                        help='plant (with --mavlink: the vehicle sim and the bridge) on the wall '
                             'clock at real-time factor 1 instead of lockstep')
    parser.add_argument('--domain-id', type=int, default=None, metavar='N',
                        help="ROS_DOMAIN_ID of the flight (default: the environment's)")
    parser.add_argument('--output', default='flights', metavar='DIR',
                        help='where bags, metrics, logs and the report go (default ./flights); '
                        'an earlier output of fly is replaced per controller, any other folder '
                        'with files in it is refused unless --overwrite')
    parser.add_argument('--overwrite', action='store_true',
                        help='write into a --output folder that holds other files (the '
                        "controllers' folders, report/ and replay/ in it are replaced)")
    parser.add_argument('--no-report', action='store_true', help='skip the figures')
    parser.add_argument('--quiet', action='store_true', help='no progress line')
    parser.add_argument('--mavlink', action='store_true',
                        help='fly through the MAVLink bridge and the simulated vehicle over UDP '
                             'loopback, in lockstep unless --real-time '
                             '(anfitsmc_ros/flight/mavlink_flight.py)')
    parser.add_argument('--bridge-mode', choices=MAVLINK_MODES, default='attitude',
                        help='with --mavlink: the setpoint the bridge sends (docs/HARDWARE.md); '
                             'actuator = SET_ACTUATOR_CONTROL_TARGET, PX4 up to v1.13 only')
    parser.add_argument('--autopilot', choices=MAVLINK_PROFILES, default=MAVLINK_PROFILES[0],
                        help='with --mavlink: which autopilot the simulated vehicle behaves as')
    parser.add_argument('--vehicle-params', default=None, metavar='FILE',
                        help='with --mavlink: param file of the simulated vehicle (a '
                             'mavlink_vehicle_sim section; default config/vehicle_sim.yaml)')
    parser.add_argument('--router', choices=ROUTERS, default=None,
                        help='with --mavlink: a MAVLink router between the bridge and the '
                             'vehicle, as on a companion computer (docs/HARDWARE.md)')
    parser.add_argument('--rt-priority', type=int, default=0, metavar='P',
                        help='run plant_sim and controller SCHED_FIFO at priority P (1..99; '
                        "needs root or CAP_SYS_NICE), a simulated flight's recorder at P - 1: "
                        'steadier latency on a busy machine')
    parser.add_argument('--timeout', type=_positive, default=None,
                        metavar='S', help='give up on a flight after S seconds of wall time')
    parser.add_argument('--max-error-m', type=_positive,
                        default=DEFAULT_MAX_ERROR_M, metavar='M',
                        help='a flight whose position error passes M metres from the first '
                        'disturbance or fault on (from the start if there is none) has failed '
                        f'(exit 3); default {DEFAULT_MAX_ERROR_M:g}')
    args = parser.parse_args(argv)
    _check_replay(parser, args)
    if not 0 <= args.rt_priority <= 99:
        parser.error(f'--rt-priority {args.rt_priority}: must be 0..99')
    if not args.mavlink and (args.bridge_mode != 'attitude'
                             or args.autopilot != MAVLINK_PROFILES[0]
                             or args.vehicle_params is not None or args.router is not None):
        parser.error('--bridge-mode, --autopilot, --vehicle-params and --router only apply '
                     'with --mavlink')
    if args.vehicle_params is not None and not Path(args.vehicle_params).is_file():
        parser.error(f'--vehicle-params {args.vehicle_params}: no such file')
    if args.bridge_mode == 'actuator' and args.autopilot != 'px4':
        parser.error('--bridge-mode actuator needs --autopilot px4: ArduPilot has no '
                     'SET_ACTUATOR_CONTROL_TARGET')
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        parser.error(f'--domain-id {args.domain_id}: must be 0..232')
    return args


def _check_replay(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse a ``--campaign``/``--replay`` combination that cannot mean one sample (exit 2)."""
    if args.campaign is None:
        if args.replay is not None:
            parser.error('--replay needs --campaign FILE (the campaign the sample is drawn from)')
        if args.seed is not None or args.samples is not None:
            parser.error('--seed and --samples only apply with --campaign')
        return
    if args.replay is None:
        parser.error('--campaign needs --replay ID (the sample to fly)')
    if args.scenario:
        parser.error('--campaign and --scenario exclude each other: a replayed sample flies '
                     "the campaign's drawn scenario")
    if args.mavlink:
        parser.error('--campaign cannot fly --mavlink: the campaign flew its samples through '
                     'the simulated plant, not the autopilot loops of the MAVLink vehicle')
    if not Path(args.campaign).is_file():
        parser.error(f'--campaign {args.campaign}: no such file')
    for name, minimum in (('replay', 0), ('seed', 0), ('samples', 1)):
        value = getattr(args, name)
        if value is not None and value < minimum:
            parser.error(f'--{name} {value}: must be >= {minimum}')


@command('fly')
def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fly``; returns the exit status."""
    args = parse_args(argv)
    try:
        case = None if args.campaign is None else replay_case(
            args.campaign, args.replay, seed=args.seed, samples=args.samples)
        scenario_file = None if case else scenario_path(args.scenario).resolve()
        scenario = None if case else load_scenario(scenario_file)
        gains_file = None
        if args.gains is not None:
            if case is not None or args.mavlink:
                raise ValueError('--gains flies a simulated --scenario: a --campaign replay '
                                 'takes its gains from the campaign, --mavlink from config/')
            gains_file = Path(args.gains).resolve()
            # A bad file fails here, named, before any node; so does a rate the flight
            # cannot honour (the scenario's is the flight's).
            check_gains_rate(scenario, load_gains(gains_file), gains_file)
    except ValueError as err:       # ConfigError names the file and the key
        print(f'fly: error: {err}', file=sys.stderr)
        return EXIT_USAGE
    controllers = list(CONTROLLER_TYPES) if args.controller == 'all' else [args.controller]
    output = Path(args.output)
    mode = 'real_time' if args.real_time else 'lockstep'
    if args.mavlink:
        mode = f'mavlink_{mode}'
    run = {'scenario': scenario.name if case is None else case.scenario_data['name'],
           'scenario_file': str(scenario_file), 'mode': mode, 'controllers': controllers,
           'flights': {}}
    if gains_file is not None:
        run['gains_file'] = str(gains_file)
    if case is not None:
        run['campaign'] = {'file': str(Path(args.campaign).resolve()),
                           'name': case.campaign.name, 'seed': case.campaign.seed,
                           'samples': case.campaign.samples, 'sample': case.sample_id,
                           'draws': case.draws}
    files = None
    try:
        prepare_output(output, controllers, args.overwrite, run)
        if case is not None:
            # Written, then flown as `fly --scenario` flies a file: the case is the files.
            files = write_case(case, output / REPLAY_DIR)
            scenario_file = files.scenario_file.resolve()
            scenario = load_scenario(scenario_file)
            run['scenario_file'] = str(scenario_file)
            write_marker(output, json_safe(run))
    except (OutputError, ValueError, OSError) as err:   # ValueError: the case read back wrong
        print(f'fly: error: {err}', file=sys.stderr)
        return EXIT_USAGE
    # Once, here, before any child: the nodes then load the compiled kernels from the cache
    # instead of compiling them (a minute after a change of the core) inside the flight.
    # Only the laws flown; the plant beside the update, in processes of their own.
    compile_ahead(('controller', 'plant'), lambda line: print(f'fly: {line}', flush=True),
                  laws=controllers)
    env = child_env(args.domain_id)
    # Ctrl-C and SIGTERM both end the flight the same way: children stopped in order; more of
    # them hurry the stop instead of breaking it off.
    INTERRUPTS.install()
    print(f'fly: scenario {scenario.name!r} ({scenario_file.name}, {scenario.duration_s:g} s at '
          f'{scenario.control_rate_hz:g} Hz), '
          f'{mode.replace("mavlink_", "MAVLink, ").replace("_", " ")}, '
          f'ROS_DOMAIN_ID={env.get("ROS_DOMAIN_ID", "0")}, output {output}', flush=True)
    if case is not None:
        drawn = ', '.join(f'{name} = {value:g}' for name, value in case.draws.items())
        print(f'fly: sample {case.sample_id} of campaign {case.campaign.name!r} (seed '
              f'{case.campaign.seed}): {drawn}; its files in {output / REPLAY_DIR}', flush=True)
    results: list[FlightResult] = []
    flown = None        # the folder of the flight under way
    try:
        for controller in controllers:
            # Beside an earlier flight of this controller until this one is complete.
            flown = flight_folder(output, controller)
            if args.mavlink:
                results.append(fly_mavlink(scenario, scenario_file, controller,
                                           flown, env, quiet=args.quiet,
                                           timeout_s=args.timeout, mode=args.bridge_mode,
                                           profile=args.autopilot,
                                           max_error_m=args.max_error_m,
                                           lockstep=not args.real_time,
                                           router=args.router,
                                           vehicle_params=None if args.vehicle_params is None
                                           else Path(args.vehicle_params).resolve()))
            else:
                results.append(fly_one(scenario, scenario_file, controller, flown,
                                       env, real_time=args.real_time, quiet=args.quiet,
                                       timeout_s=args.timeout, rt_priority=args.rt_priority,
                                       max_error_m=args.max_error_m,
                                       vehicle_file=None if files is None
                                       else files.vehicle_file,
                                       gains_file=gains_file if files is None
                                       else files.gains_file))
            results[-1] = _adopted(results[-1], output, flown)
            flown = None
            print_summary(results[-1])
    except BridgeGaveUp as err:
        print(f'fly: error: {err}', file=sys.stderr)
        _kept(output, flown)
        return EXIT_BRIDGE_GAVE_UP
    except (ChildFailed, TimeoutError) as err:
        print(f'fly: error: {err}', file=sys.stderr)
        _kept(output, flown)
        return EXIT_CHILD_FAILED
    except KeyboardInterrupt as err:
        _kept(output, flown)
        # Interrupted names what became of each child; a bare one came between flights.
        fates = str(err) or 'no node was running'
        closed = ' and the bag closed' if fates.startswith('every node') else ''
        killed = ('; a bag whose recorder was killed is repaired with '
                  '`python -m anfitsmc_ros.bag --reindex DIR`' if 'killed' in fates else '')
        print(f'\nfly: interrupted; {fates}{closed}{killed}', file=sys.stderr)
        return EXIT_INTERRUPTED
    return _finish(args, output, run, results)


def _adopted(result: FlightResult, output: Path, flown: Path) -> FlightResult:
    """Move the complete flight in ``flown`` into its controller's place (its paths too)."""
    final = adopt_flight(output, result.controller, flown)
    return dataclasses.replace(result, out_dir=final,
                               bag_dir=None if result.bag_dir is None else final / 'bag')


def _kept(output: Path, flown: Path | None) -> None:
    """Say that a flight that did not complete left the earlier one in place."""
    if flown is not None and flown.name.startswith('.'):
        controller = flown.name[1:].rsplit('.', 1)[0]
        print(f'fly: the earlier flight in {output / controller} is kept; the files of this '
              f'one are in {flown}', file=sys.stderr)


def _finish(args: argparse.Namespace, output: Path, run: dict,
            results: list[FlightResult]) -> int:
    """After the flights: the table, the report, the verdicts (in flight.json too)."""
    measured = {}
    for result in results:
        if result.metrics:
            measured.update(result.metrics)
    if measured:
        from anfitsmc_ros.sim import format_table
        print(format_table(measured))
        for result in results:
            print(f'metrics: {result.out_dir / "metrics.json"}')
    elif results:
        print('fly: no recorder in this installation: no bag, no metrics', file=sys.stderr)
    diverged = diverged_controllers(results)
    over_bound = over_error_bound(results)
    for result in results:
        run['flights'][result.controller] = {
            'diverged': result.controller in diverged, 'error_bound': result.error_bound}
    write_marker(output, json_safe(run))
    # A flight that diverged at its first step has no step to draw: it is left out of the report.
    drawn = [r.bag_dir for r in results if r.metrics and
             any(entry['steps'] for entry in r.metrics.values())]
    if drawn and not args.no_report:
        try:
            from anfitsmc_ros.report import write_report
            report = write_report(drawn, output / 'report')
            print(f'report: {output / "report"} '
                  f'({sum(len(f.get("figures", [])) for f in report["flights"])} figures)')
        except Exception as err:  # the flight and its metrics stand even if plotting fails
            print(f'fly: report not written: {err}', file=sys.stderr)
            return EXIT_CHILD_FAILED
    if diverged:
        flights = 'the flight with' if len(diverged) == 1 else 'the flights with'
        print(f'fly: {flights} {", ".join(diverged)} diverged', file=sys.stderr)
    for line in over_bound:
        print(f'fly: {line}', file=sys.stderr)
    return EXIT_DIVERGED if diverged or over_bound else EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
