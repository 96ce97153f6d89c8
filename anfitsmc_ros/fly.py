"""``fly``: fly a scenario through ROS 2 — plant, reference, controller and recorder as processes.

    python -m anfitsmc_ros.fly                         # the paper scenario, ANFITSMC, lockstep
    python -m anfitsmc_ros.fly --controller all --output flights
    python -m anfitsmc_ros.fly --scenario hover --real-time --domain-id 42

Each node runs as a child process (``python -m anfitsmc_ros.nodes.<name> --ros-args ...`` with
the param files of ``config/``), so it works from a source tree or venv as well as after
``colcon build``. The flight is recorded to ``DIR/<controller>/bag``; at the end the per-phase
metrics are computed from that bag (``bag.read_flight_log`` + ``core.metrics.compute_metrics``),
printed, and written to ``DIR/<controller>/metrics.json`` in the batch simulator's shape
(``{controller: {"diverged": bool, "phases": [...]}}``); the report goes to ``DIR/report``.

Children are stopped with SIGINT, then SIGTERM, then SIGKILL (each after a timeout); a child
that dies early stops the flight, and ``fly`` exits 1 naming it, its exit code and the end of its
log. Ctrl-C stops every child the same way, so the bag is closed and valid. A flight that
diverged is written out like any other (bag, metrics.json, report), then ``fly`` exits 3 naming
its controller.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import anfitsmc_ros
from anfitsmc_ros.core.config import ConfigError, config_dir
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES
from anfitsmc_ros.core.metrics import json_safe
from anfitsmc_ros.core.scenario import Scenario, load_scenario
from anfitsmc_ros.mavlink.modes import PROFILES as MAVLINK_PROFILES
from anfitsmc_ros.mavlink.setpoints import MODES as MAVLINK_MODES
from anfitsmc_ros.nodes import scenario_path

#: Exit codes of fly.
EXIT_OK, EXIT_CHILD_FAILED, EXIT_USAGE, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
#: The exit codes as ``fly --help`` lists them.
EXIT_CODES_HELP = ('exit codes: 0 done; 1 a child failed (or the report could not be written); '
                   '2 bad arguments or scenario; 3 a flight diverged (everything is still '
                   'written: bag, metrics.json, report); 130 interrupted')
#: Seconds a child gets after SIGINT, then after SIGTERM, before the next signal.
STOP_TIMEOUTS_S = (10.0, 3.0)
#: Exit statuses of a child stopped by fly that count as a clean stop.
_CLEAN_STOP = {0, -signal.SIGINT, -signal.SIGTERM, 128 + signal.SIGINT, 128 + signal.SIGTERM}
_PR_SET_PDEATHSIG = 1
try:  # loaded here, not in the forked child, where loading could wait on a lock forever
    _LIBC = ctypes.CDLL(None, use_errno=True)
except OSError:
    _LIBC = None


def _child_setup(rt_priority: int) -> Callable[[], None]:
    """What a child does before exec: die with fly (SIGTERM if fly dies, so no node outlives
    it) and, when asked, run SCHED_FIFO so a loaded machine does not delay its wake-ups."""
    def setup() -> None:
        prctl = getattr(_LIBC, 'prctl', None)
        if prctl is not None:
            prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
        if rt_priority > 0:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(rt_priority))
            except (PermissionError, OSError):
                pass    # fly sees the policy did not change and says so
    return setup


# --------------------------------------------------------------------------- child processes

@dataclass
class ChildSpec:
    """One process of a flight: a name for messages, its command line and environment.

    ``main`` marks the child whose clean exit (status 0) ends the flight (plant_sim in
    simulation); ``on_line`` receives each stdout line of it (progress, summary).
    """

    name: str
    argv: list[str]
    env: dict[str, str]
    main: bool = False
    on_line: Callable[[str], None] | None = None
    #: SCHED_FIFO priority (1..99) for a node on the control path; 0 = normal scheduling.
    rt_priority: int = 0


@dataclass
class Child:
    """A started :class:`ChildSpec`."""

    spec: ChildSpec
    process: subprocess.Popen
    log_path: Path
    reader: threading.Thread | None = None
    stopped_by_us: bool = False

    def tail(self, lines: int = 12) -> str:
        """The end of the child's log (its stderr, and stdout unless fly reads it)."""
        try:
            text = self.log_path.read_text(encoding='utf-8', errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.rstrip().splitlines()[-lines:])


class ChildFailed(RuntimeError):
    """A child exited when it should not have (or with a non-zero status)."""

    def __init__(self, child: Child, code: int, when: str):
        self.child, self.code = child, code
        signal_name = ''
        if code < 0:
            try:
                signal_name = f' (killed by {signal.Signals(-code).name})'
            except ValueError:
                pass
        tail = child.tail()
        super().__init__(f'child {child.spec.name!r} {when} with exit code {code}{signal_name}'
                         + (f'; end of {child.log_path}:\n{tail}' if tail else ''))


class ProcessGroup:
    """Start, watch and stop the children of one flight (a small, reusable structure)."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.children: list[Child] = []
        self._warned_priority = False

    def start(self, spec: ChildSpec) -> Child:
        """Start one child; stdout and stderr go to ``log_dir/<name>.log`` (stdout to
        ``spec.on_line`` instead when given). Children run in their own session so a Ctrl-C
        reaches fly only, which then stops them in order."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f'{spec.name}.log'
        log = log_path.open('w', encoding='utf-8')
        process = subprocess.Popen(
            spec.argv, env=spec.env, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE if spec.on_line else log, stderr=log,
            start_new_session=True, preexec_fn=_child_setup(spec.rt_priority), text=True,
            bufsize=1)
        log.close()
        child = Child(spec, process, log_path)
        if spec.rt_priority > 0 and not self._warned_priority:
            try:
                fifo = os.sched_getscheduler(process.pid) == os.SCHED_FIFO
            except OSError:
                fifo = True     # already gone: watch() reports it
            if not fifo:
                self._warned_priority = True
                print(f'fly: warning: SCHED_FIFO priority {spec.rt_priority} not permitted '
                      '(needs root or CAP_SYS_NICE); the nodes run at normal priority',
                      file=sys.stderr)
        if spec.on_line:
            child.reader = threading.Thread(target=self._read, args=(process, spec.on_line),
                                            daemon=True)
            child.reader.start()
        self.children.append(child)
        return child

    @staticmethod
    def _read(process: subprocess.Popen, on_line: Callable[[str], None]) -> None:
        for line in process.stdout:
            on_line(line.rstrip('\n'))

    def watch(self, poll_s: float = 0.05, timeout_s: float | None = None) -> None:
        """Return when the main child exits 0; ChildFailed when any child exits otherwise.

        TimeoutError after ``timeout_s`` (None: no limit).
        """
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            for child in self.children:
                code = child.process.poll()
                if code is None:
                    continue
                if child.spec.main and code == 0:
                    if child.reader:
                        child.reader.join(timeout=2.0)
                    return
                raise ChildFailed(child, code, 'exited during the flight')
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f'the flight did not end within {timeout_s:g} s')
            time.sleep(poll_s)

    def stop(self, order: Sequence[str] | None = None,
             timeouts_s: tuple[float, float] = STOP_TIMEOUTS_S) -> list[ChildFailed]:
        """Stop every running child: SIGINT, then SIGTERM, then SIGKILL, each after a timeout.

        ``order`` names children to stop one after the other (the others first; e.g. the
        recorder last, so it records everything the others sent). ``timeouts_s``: the waits
        after SIGINT and after SIGTERM. Returns the children that did not stop cleanly.
        """
        ranked = sorted(self.children, key=lambda c: (list(order or []).index(c.spec.name)
                                                      if order and c.spec.name in order else -1))
        problems = []
        for child in ranked:
            if child.process.poll() is not None:
                continue
            child.stopped_by_us = True
            code = _stop_process(child.process, timeouts_s)
            if code not in _CLEAN_STOP:
                problems.append(ChildFailed(child, code, 'did not stop cleanly'))
        for child in self.children:
            if child.reader:
                child.reader.join(timeout=2.0)
        return problems


def _stop_process(process: subprocess.Popen, timeouts_s: tuple[float, float]) -> int:
    for sig, timeout_s in zip((signal.SIGINT, signal.SIGTERM), timeouts_s):
        try:
            process.send_signal(sig)
        except ProcessLookupError:
            break
        try:
            return process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            continue
    process.kill()
    return process.wait()


# ------------------------------------------------------------------------------- the flight

def child_env(domain_id: int | None, simulated: bool = True) -> dict[str, str]:
    """The environment of the nodes: the domain, localhost discovery for a simulated flight
    (unless the user set it), unbuffered output, and this package importable."""
    env = dict(os.environ)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    if simulated:
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    source_root = str(Path(anfitsmc_ros.__file__).resolve().parents[1])
    paths = [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    if source_root not in paths:
        env['PYTHONPATH'] = os.pathsep.join([source_root, *paths])
    return env


def node_command(name: str, param_files: Sequence[str], params: dict[str, object],
                 node_name: str | None = None, extra: Sequence[str] = ()) -> list[str]:
    """``python -m anfitsmc_ros.nodes.<name> --ros-args --params-file ... -p node:key:=value``.

    Overrides are node-qualified (``controller:controller_type:=pid``): rcl lets a node's own
    param-file section win over a plain ``-p`` when a ``/**`` file came first.
    """
    config = config_dir()
    node_name = node_name or name
    argv = [sys.executable, '-m', f'anfitsmc_ros.nodes.{name}', '--ros-args']
    for param_file in param_files:
        argv += ['--params-file', str(config / param_file)]
    for key, value in params.items():
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, float):
            text = repr(value)
        else:
            text = str(value)
        argv += ['-p', f'{node_name}:{key}:={text}']
    return argv + list(extra)


def _recorder_available() -> bool:
    here = Path(anfitsmc_ros.__file__).resolve().parent
    return (here / 'nodes' / 'recorder.py').exists() and (here / 'bag.py').exists()


class Progress:
    """Prints plant_sim's progress lines as one updating line (or a line every few seconds)."""

    def __init__(self, label: str, quiet: bool = False):
        self.label = label
        self.quiet = quiet
        self.summary: dict | None = None
        self._tty = sys.stdout.isatty()
        self._last = 0.0

    def __call__(self, line: str) -> None:
        try:
            record = json.loads(line)
        except ValueError:
            return
        if record.get('event') == 'summary':
            self.summary = record
            return
        if record.get('event') != 'progress' or self.quiet:
            return
        now = time.monotonic()
        text = f'[{self.label}] t = {record["t_s"]:6.2f} / {record["duration_s"]:g} s'
        if self._tty:
            print('\r' + text, end='', flush=True)
        elif now - self._last >= 5.0:
            self._last = now
            print(text, flush=True)

    def done(self) -> None:
        """End the updating line (the flight is over)."""
        if self._tty and not self.quiet:
            print()


@dataclass
class FlightResult:
    """What one flight produced."""

    controller: str
    out_dir: Path
    bag_dir: Path | None
    summary: dict = field(default_factory=dict)
    metrics: dict | None = None        # {controller: {'diverged', 'phases'}}


def fly_one(scenario: Scenario, scenario_file: Path, controller: str, out_dir: Path,
            env: dict[str, str], real_time: bool = False, record: bool = True,
            quiet: bool = False, timeout_s: float | None = None,
            rt_priority: int = 0) -> FlightResult:
    """Fly ``scenario`` once with ``controller``; raise ChildFailed if a node fails."""
    out_dir.mkdir(parents=True, exist_ok=True)
    record = record and _recorder_available()
    bag_dir = out_dir / 'bag' if record else None
    progress = Progress(controller, quiet)
    specs = [recorder_spec(bag_dir, scenario, controller, env, sim_time=True)] if record else []
    specs.append(ChildSpec('reference', node_command(
        'reference', ['reference.yaml'], {'scenario': str(scenario_file)}), env))
    specs.append(ChildSpec('controller', node_command(
        'controller', ['vehicle.yaml', 'controller.yaml', 'fly.yaml'],
        {'controller_type': controller, 'control_rate_hz': float(scenario.control_rate_hz),
         'internals_subscribers': 1 if record else 0},
        extra=['-p', 'use_sim_time:=true']), env, rt_priority=rt_priority))
    specs.append(ChildSpec('plant_sim', node_command(
        'plant_sim', ['vehicle.yaml', 'plant_sim.yaml'],
        {'scenario': str(scenario_file), 'lockstep': not real_time,
         'wait_for_subscribers': 2 if record else 1}), env, main=True, on_line=progress,
        rt_priority=rt_priority))
    group = ProcessGroup(out_dir / 'logs')
    try:
        for spec in specs:
            group.start(spec)
        group.watch(timeout_s=timeout_s)
    except BaseException:
        progress.done()
        group.stop(order=['plant_sim', 'controller', 'reference', 'recorder'])
        raise
    progress.done()
    problems = group.stop(order=['controller', 'reference', 'recorder'])
    if problems:
        raise problems[0]
    result = FlightResult(controller, out_dir, bag_dir, progress.summary or {})
    write_metrics(result, scenario)
    return result


def recorder_spec(bag_dir: Path, scenario: Scenario, controller: str, env: dict[str, str],
                  sim_time: bool) -> ChildSpec:
    """The recorder child of a flight into a new ``bag_dir`` (an old bag there is removed: a
    bag is never appended to); ``sim_time``: stamp on ``/clock`` (a simulated flight)."""
    import shutil

    from anfitsmc_ros.bag import flight_info, recorder_parameters
    if bag_dir.exists():
        shutil.rmtree(bag_dir)
    extra = ['-p', 'use_sim_time:=true'] if sim_time else []
    return ChildSpec('recorder', node_command(
        'recorder', ['recorder.yaml'], {'output_dir': str(bag_dir)},
        extra=[*extra, *recorder_parameters(flight_info(scenario, controller))]), env)


def write_metrics(result: FlightResult, scenario: Scenario) -> None:
    """Fill ``result.metrics`` from its bag (if any) and write ``metrics.json`` beside it in the
    batch simulator's shape (``{controller: {"diverged", "phases"}}``, NaN as null)."""
    if result.bag_dir is None:
        return
    result.metrics = metrics_from_bag(result.bag_dir, scenario, result.controller,
                                      result.summary)
    shaped = {name: {'diverged': entry['diverged'], 'phases': entry['phases']}
              for name, entry in result.metrics.items()}
    (result.out_dir / 'metrics.json').write_text(
        json.dumps(json_safe(shaped), indent=1, allow_nan=False) + '\n', encoding='utf-8')


def metrics_from_bag(bag_dir: Path, scenario: Scenario, controller: str, summary: dict) -> dict:
    """``{controller: {'diverged', 'phases'}}`` from the bag: one code path for every flight."""
    from anfitsmc_ros.bag import read_flight_log
    from anfitsmc_ros.core.metrics import compute_metrics, is_diverged
    log = read_flight_log(bag_dir)
    diverged = bool(summary.get('diverged', False)) or (len(log) > 0 and is_diverged(log))
    return {controller: {'diverged': diverged, 'phases': compute_metrics(log, scenario.phases),
                         'end_time_s': float(log.stamp_s[-1]) if len(log) else 0.0}}


def print_summary(result: FlightResult) -> None:
    """Counters of the plant and, in real time, the latency figures."""
    s = result.summary
    if not s:
        return
    line = (f'{result.controller}: {s.get("mode")} {s.get("t_s", 0):g} s simulated in '
            f'{s.get("wall_s", 0):.2f} s wall ({s.get("real_time_factor", math.nan):.2f}x real '
            f'time), {s.get("late_commands", 0)} late commands')
    if s.get('mode') == 'real_time':
        def ms(key: str) -> str:
            value = s.get(key)
            return 'n/a' if value is None else f'{value:.3f} ms'
        line += (f', latency p50 {ms("latency_p50_ms")}, p99 {ms("latency_p99_ms")}, max '
                 f'{ms("latency_max_ms")}, {s.get("missed_periods", 0)} '
                 f'missed periods of {s.get("steps", 0)}')
    print(line)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """``fly``'s options, checked (a bad combination exits 2 naming it)."""
    parser = argparse.ArgumentParser(
        prog='fly', description='Fly a scenario through ROS 2 (plant, reference, controller and '
        'recorder as child processes) and print the per-phase metrics computed from the bag.',
        epilog=EXIT_CODES_HELP)
    parser.add_argument('--controller', default='anfitsmc',
                        choices=list(CONTROLLER_TYPES) + ['all'],
                        help='control law, or all of them in turn (default anfitsmc)')
    parser.add_argument('--scenario', default='',
                        help='scenario file or a name in config/scenarios (default: paper)')
    parser.add_argument('--real-time', action='store_true',
                        help='plant on the wall clock at real-time factor 1 instead of lockstep')
    parser.add_argument('--domain-id', type=int, default=None, metavar='N',
                        help='ROS_DOMAIN_ID of the flight (default: the environment\'s)')
    parser.add_argument('--output', default='flights', metavar='DIR',
                        help='where bags, metrics, logs and the report go (default ./flights)')
    parser.add_argument('--no-report', action='store_true', help='skip the figures')
    parser.add_argument('--quiet', action='store_true', help='no progress line')
    parser.add_argument('--mavlink', action='store_true',
                        help='fly through the MAVLink bridge and the simulated vehicle over UDP '
                             'loopback, in real time (anfitsmc_ros/mavlink/flight.py)')
    parser.add_argument('--bridge-mode', choices=MAVLINK_MODES, default='attitude',
                        help='with --mavlink: the setpoint the bridge sends (docs/HARDWARE.md); '
                             'actuator = SET_ACTUATOR_CONTROL_TARGET, PX4 up to v1.13 only')
    parser.add_argument('--autopilot', choices=MAVLINK_PROFILES, default=MAVLINK_PROFILES[0],
                        help='with --mavlink: which autopilot the simulated vehicle behaves as')
    parser.add_argument('--rt-priority', type=int, default=0, metavar='P',
                        help='run plant_sim and controller SCHED_FIFO at priority P (1..99; '
                        'needs root or CAP_SYS_NICE): steadier latency on a busy machine')
    parser.add_argument('--timeout', type=float, default=None, metavar='S',
                        help='give up on a flight after S seconds of wall time')
    args = parser.parse_args(argv)
    if not 0 <= args.rt_priority <= 99:
        parser.error(f'--rt-priority {args.rt_priority}: must be 0..99')
    if not args.mavlink and (args.bridge_mode != 'attitude'
                             or args.autopilot != MAVLINK_PROFILES[0]):
        parser.error('--bridge-mode and --autopilot only apply with --mavlink')
    if args.bridge_mode == 'actuator' and args.autopilot != 'px4':
        parser.error('--bridge-mode actuator needs --autopilot px4: ArduPilot has no '
                     'SET_ACTUATOR_CONTROL_TARGET')
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        parser.error(f'--domain-id {args.domain_id}: must be 0..232')
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fly``; returns the exit status."""
    args = parse_args(argv)
    scenario_file = scenario_path(args.scenario).resolve()
    try:
        scenario = load_scenario(scenario_file)
    except ConfigError as err:
        print(f'fly: error: {err}', file=sys.stderr)
        return EXIT_USAGE
    controllers = list(CONTROLLER_TYPES) if args.controller == 'all' else [args.controller]
    output = Path(args.output)
    env = child_env(args.domain_id)
    # Ctrl-C and SIGTERM both end the flight the same way: children stopped in order.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    print(f'fly: scenario {scenario.name!r} ({scenario_file.name}, {scenario.duration_s:g} s at '
          f'{scenario.control_rate_hz:g} Hz), '
          f'{"MAVLink, real time" if args.mavlink else "real time" if args.real_time else "lockstep"}, '
          f'ROS_DOMAIN_ID={env.get("ROS_DOMAIN_ID", "0")}, output {output}', flush=True)
    results: list[FlightResult] = []
    try:
        for controller in controllers:
            if args.mavlink:
                from anfitsmc_ros.mavlink.flight import fly_mavlink
                results.append(fly_mavlink(scenario, scenario_file, controller,
                                           output / controller, env, quiet=args.quiet,
                                           timeout_s=args.timeout, mode=args.bridge_mode,
                                           profile=args.autopilot))
            else:
                results.append(fly_one(scenario, scenario_file, controller, output / controller,
                                       env, real_time=args.real_time, quiet=args.quiet,
                                       timeout_s=args.timeout, rt_priority=args.rt_priority))
            print_summary(results[-1])
    except (ChildFailed, TimeoutError) as err:
        print(f'fly: error: {err}', file=sys.stderr)
        return EXIT_CHILD_FAILED
    except KeyboardInterrupt:
        print('\nfly: interrupted; every node was stopped and the bag closed', file=sys.stderr)
        return EXIT_INTERRUPTED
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
    if measured and not args.no_report:
        try:
            from anfitsmc_ros.report import write_report
            report = write_report([r.bag_dir for r in results], output / 'report')
            print(f'report: {output / "report"} '
                  f'({sum(len(f.get("figures", [])) for f in report["flights"])} figures)')
        except Exception as err:  # the flight and its metrics stand even if plotting fails
            print(f'fly: report not written: {err}', file=sys.stderr)
            return EXIT_CHILD_FAILED
    diverged = diverged_controllers(results)
    if diverged:
        flights = 'the flight with' if len(diverged) == 1 else 'the flights with'
        print(f'fly: {flights} {", ".join(diverged)} diverged', file=sys.stderr)
        return EXIT_DIVERGED
    return EXIT_OK


def diverged_controllers(results: Sequence[FlightResult]) -> list[str]:
    """The controllers whose flight diverged: as its metrics say, else as the plant reported."""
    names = []
    for result in results:
        if result.metrics:
            diverged = any(entry['diverged'] for entry in result.metrics.values())
        else:
            diverged = bool(result.summary.get('diverged', False))
        if diverged:
            names.append(result.controller)
    return names


if __name__ == '__main__':
    sys.exit(main())
