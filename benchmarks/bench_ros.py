# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Benchmark: flights through ROS 2 with the real node processes (as ``fly`` runs them).

    python benchmarks/bench_ros.py [--repeat 3] [--real-time-s 10] [--domain-id 77]
                                   [--rt-priority 20] [--skip-real-time] [--skip-lockstep]
                                   [--profile DIR]

1. Lockstep speed: the paper scenario (20 s, control 250 Hz, RK4 1 kHz) in lockstep, with and
   without the recorder; median wall time and real-time factor (goal >= 4x,
   docs/SYSTEM_RULES.md#performance-goals), and the CPU time (user + system, all threads)
   each node process spent per step over the flight loop: the figure other work on the machine
   changes least.
2. Real time at 250 Hz: odometry -> command latency p50 / p99 / max as the plant measures it
   (publish of odometry to receipt of the answering cmd_wrench, steady clock) and the share of
   missed control periods (goal p99 <= 2 ms, < 0.1 % missed).

Each is measured at normal priority and with plant_sim and controller SCHED_FIFO
(``fly --rt-priority``; needs root or CAP_SYS_NICE). Prints the medians and the machine.

``--profile DIR``: py-spy (``pip install py-spy``; not a dependency of the package) records
plant_sim, controller and recorder over each lockstep flight loop, wall time including waits
(``--idle``), as ``DIR/<run>_<node>.txt`` (collapsed stacks: one ``frame;frame;... count``
line per stack, for grep or flamegraph.pl). The nodes run slower while sampled.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from anfitsmc_ros.core.scenario import load_scenario  # noqa: E402
from anfitsmc_ros.flight.processes import child_env  # noqa: E402
from anfitsmc_ros.flight.simulated_flight import fly_one  # noqa: E402
from anfitsmc_ros.core.scenario import scenario_path  # noqa: E402


def _cut(scenario_file: Path, duration_s: float, out: Path) -> Path:
    text = scenario_file.read_text()
    lines = [f'duration_s: {duration_s}' if line.startswith('duration_s:') else line
             for line in text.splitlines() if not line.startswith('phases:')]
    out.write_text('\n'.join(lines) + '\n')
    return out


#: The node processes whose CPU time is measured.
NODES = ('plant_sim', 'controller', 'recorder')
_TICKS_PER_S = os.sysconf('SC_CLK_TCK')


def _cpu_s(pid: int) -> float | None:
    """User + system CPU time (s) of process ``pid``, all its threads; None once it is gone."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as stat:
            fields = stat.read().rpartition(')')[2].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / _TICKS_PER_S


def _node_children() -> dict[str, int]:
    """Find the node processes this process started: {node name: pid}."""
    found = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat', encoding='ascii') as stat:
                ppid = int(stat.read().rpartition(')')[2].split()[1])
            with open(f'/proc/{entry}/cmdline', 'rb') as cmdline:
                argv = cmdline.read().split(b'\0')
        except (OSError, ValueError, IndexError):
            continue
        if ppid != os.getpid():
            continue
        for arg in argv:
            name = arg.decode(errors='replace').rpartition('anfitsmc_ros.nodes.')[2]
            if arg.startswith(b'anfitsmc_ros.nodes.') and name in NODES:
                found[name] = int(entry)
    return found


class LoopWatch:
    """CPU time of each node process over plant_sim's flight loop, and its py-spy profiles.

    The loop is told by plant_sim's log: its first ``progress`` event (step 0) to its
    ``summary``. A thread polls the log every ``poll_s``.
    """

    def __init__(self, log_dir: Path, profile_dir: Path | None = None, label: str = '',
                 poll_s: float = 0.02):
        self._log = log_dir / 'plant_sim.log'
        self._profile_dir, self._label, self._poll_s = profile_dir, label, poll_s
        self.start: dict[str, float] = {}
        self.end: dict[str, float] = {}
        self._pids: dict[str, int] = {}
        self._spies: list[subprocess.Popen] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> 'LoopWatch':
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self._stop_spies()

    def cpu_per_step_us(self, steps: int) -> dict[str, float]:
        """CPU microseconds per step of each node seen at both ends of the loop."""
        return {name: (self.end[name] - self.start[name]) / max(steps, 1) * 1e6
                for name in NODES if name in self.start and name in self.end}

    def _sample(self) -> dict[str, float]:
        times = {name: _cpu_s(pid) for name, pid in self._pids.items()}
        return {name: t for name, t in times.items() if t is not None}

    def _run(self) -> None:
        offset, pending = 0, ''
        while not self._stop.wait(self._poll_s):
            try:
                with self._log.open(encoding='utf-8', errors='replace') as log:
                    log.seek(offset)
                    chunk = log.read()
                    offset = log.tell()
            except OSError:
                continue
            pending += chunk
            *lines, pending = pending.split('\n')
            for line in lines:
                try:
                    event = json.loads(line).get('event')
                except (ValueError, AttributeError):
                    continue
                if event == 'progress' and not self.start:
                    self._pids = _node_children()
                    self.start = self._sample()
                    self._start_spies()
                elif event == 'summary' and self.start and not self.end:
                    self.end = self._sample()
                    self._stop_spies()

    def _start_spies(self) -> None:
        if self._profile_dir is None:
            return
        for name, pid in self._pids.items():
            out = self._profile_dir / f'{self._label}_{name}.txt'
            self._spies.append(subprocess.Popen(
                [shutil.which('py-spy'), 'record', '--pid', str(pid), '--idle', '--nonblocking',
                 '--format', 'raw', '--output', str(out)],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))

    def _stop_spies(self) -> None:
        for spy in self._spies:
            spy.send_signal(signal.SIGINT)
        for spy in self._spies:
            try:
                spy.wait(timeout=30)
            except subprocess.TimeoutExpired:
                spy.kill()
        self._spies.clear()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--real-time-s', type=float, default=10.0,
                        help='length of the real-time flight (s)')
    parser.add_argument('--domain-id', type=int, default=77)
    parser.add_argument('--skip-real-time', action='store_true')
    parser.add_argument('--skip-lockstep', action='store_true')
    parser.add_argument('--rt-priority', type=int, default=20,
                        help='SCHED_FIFO priority of the second set of runs (0: skip them)')
    parser.add_argument('--profile', type=Path, metavar='DIR',
                        help='record the lockstep flights with py-spy into DIR')
    args = parser.parse_args(argv)
    if args.profile is not None:
        if shutil.which('py-spy') is None:
            parser.error('--profile needs py-spy on the PATH (pip install py-spy)')
        args.profile.mkdir(parents=True, exist_ok=True)
    print(f'machine: {platform.platform()}, {platform.processor() or platform.machine()}, '
          f'{os.cpu_count()} CPUs, Python {platform.python_version()}')
    env = child_env(args.domain_id)
    paper_file = scenario_path('paper').resolve()
    paper = load_scenario(paper_file)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        configs = [(True, 0), (False, 0)]
        if args.rt_priority:
            configs += [(True, args.rt_priority), (False, args.rt_priority)]
        for record, priority in [] if args.skip_lockstep else configs:
            label = (f'{"with" if record else "without"} recorder, '
                     + (f'SCHED_FIFO {priority}' if priority else 'normal priority'))
            factors, walls, late, cpu, bagged = [], [], [], [], []
            for i in range(args.repeat):
                run = f'lock{"_rec" if record else ""}_fifo{priority}_{i}'
                out = tmp / run
                with LoopWatch(out / 'logs', args.profile, run) as watch:
                    result = fly_one(paper, paper_file, 'anfitsmc', out, env, record=record,
                                     quiet=True, rt_priority=priority)
                factors.append(result.summary['real_time_factor'])
                walls.append(result.summary['wall_s'])
                late.append(result.summary['late_commands'])
                cpu.append(watch.cpu_per_step_us(result.summary['steps']))
                if result.metrics:      # controller steps the bag holds (5001: all of them)
                    bagged.append(result.metrics['anfitsmc']['steps'])
            per_node = ', '.join(
                f'{name} {statistics.median(c[name] for c in cpu):.0f}'
                for name in NODES if all(name in c for c in cpu))
            print(f'lockstep paper 20 s, anfitsmc, {label}: median wall '
                  f'{statistics.median(walls):.2f} s = {statistics.median(factors):.2f}x real '
                  f'time (runs: {", ".join(f"{f:.2f}x" for f in factors)}; late commands {late}'
                  + (f'; steps in the bag {bagged}' if bagged else '') + '); '
                  f'CPU per step (us, median): {per_node}; load average '
                  f'{os.getloadavg()[0]:.1f}', flush=True)
        if not args.skip_real_time:
            short_file = _cut(paper_file, args.real_time_s, tmp / 'paper_rt.yaml')
            short = load_scenario(short_file)
            for record, priority in configs:
                label = (f'{"with" if record else "without"} recorder, '
                         + (f'SCHED_FIFO {priority}' if priority else 'normal priority'))
                result = fly_one(short, short_file, 'anfitsmc', tmp / f'rt{record}{priority}', env,
                                 real_time=True, record=record, quiet=True, rt_priority=priority)
                s = result.summary
                print(f'real time {args.real_time_s:g} s at {short.control_rate_hz:g} Hz, '
                      f'{label}: '
                      f'latency p50 {s["latency_p50_ms"]:.3f} ms, p99 {s["latency_p99_ms"]:.3f} '
                      f'ms, max {s["latency_max_ms"]:.3f} ms; missed {s["missed_periods"]} of '
                      f'{s["steps"]} periods ({100 * s["missed_share"]:.2f} %), '
                      f'{s["overruns"]} overruns', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
