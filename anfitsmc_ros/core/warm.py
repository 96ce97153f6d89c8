# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Compile the core's kernels (or load them from the cache) before anything waits on them.

``fly`` and the test session fill the cache (:func:`compile_ahead`) before they start a child,
so the children load it; a process compiles only the laws it flies, and a cold compile is
announced and its progress reported (docs/CORE.md, section 3). ``python -m
anfitsmc_ros.core.warm [PART ...] [--laws a,b]`` fills the cache ahead (``make venv`` runs it).
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from typing import Callable, Sequence

import numpy as np

from anfitsmc_ros.core import jit

#: What each part compiles: the controller's update, the plant and odometry as plant_sim steps
#: them, the batch simulator's compiled loop. The update and the loop are compiled once per
#: law (for its gain record): those two parts are compiled for the laws asked for.
PARTS = ('controller', 'plant', 'loop')
#: The parts compiled per law.
PER_LAW = ('controller', 'loop')
#: Compilation of each part from an empty cache on an idle core (s): the CPU time of each
#: (time.process_time) measured on a 2-core x86-64 machine at load average 7-8, the controller
#: and the plant compiling at once. A per-law part costs its first law's figure, then the
#: other figure for each further law (the kernels every law shares are compiled with the
#: first). The announcement scales them by the machine's load (:func:`_expected`).
COMPILE_ESTIMATE_S = {'controller': (19.0, 8.5), 'plant': (61.0, 0.0), 'loop': (4.5, 3.5)}
#: How often a compilation in progress says it still runs (s).
PROGRESS_PERIOD_S = 10.0


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _record(part: str, law: str | None) -> str:
    """Return the name under which core.jit records ``part`` (for ``law``) as cached."""
    return part if law is None else f'{part}.{law}'


def units(parts: Sequence[str], laws: Sequence[str]) -> list[tuple[str, str | None]]:
    """List the (part, law) pairs ``parts`` compile for ``laws`` (law None: not per law)."""
    return [(part, law) for part in parts
            for law in (laws if part in PER_LAW else (None,))]


def describe(units: Sequence[tuple[str, str | None]]) -> str:
    """Name the parts of ``units`` with their laws: ``controller (anfitsmc, pid), plant``."""
    laws: dict[str, list[str]] = {}
    for part, law in units:
        laws.setdefault(part, [])
        if law is not None:
            laws[part].append(law)
    return ', '.join(f'{part} ({", ".join(names)})' if names else part
                     for part, names in laws.items())


def _expected(estimate_s: float, processes: int = 1) -> str:
    """Say how long ``estimate_s`` of compilation on ``processes`` takes on this machine now.

    A process gets about cores / (load + processes) of a core when the cores are busy: on an
    idle machine the estimate stands, on a loaded one it is stretched by that share (the
    1-minute load average, which does not yet count the processes about to start).
    """
    cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except OSError:         # no load average on this platform
        return f'about {estimate_s:.0f} s on idle cores'
    stretch = max(1.0, (load + processes) / cores)
    if stretch < 1.25:
        return f'about {estimate_s:.0f} s'
    return (f'about {estimate_s * stretch:.0f} s at this load (load average {load:.1f} on '
            f'{cores} cores; {estimate_s:.0f} s on idle cores)')


def _estimate_s(units: Sequence[tuple[str, str | None]]) -> float:
    total, seen = 0.0, set()
    for part, _ in units:
        first_s, further_s = COMPILE_ESTIMATE_S[part]
        total += further_s if part in seen else first_s
        seen.add(part)
    return total


def _check(parts: Sequence[str], laws: Sequence[str] | None) -> tuple[str, ...]:
    """Return ``laws`` (default every registered law); ValueError naming an unknown part/law."""
    unknown = set(parts) - set(PARTS)
    if unknown:
        raise ValueError(f'compile_kernels: unknown parts {sorted(unknown)}; known: {PARTS}')
    from anfitsmc_ros.core.controllers import registry
    if laws is None:
        return registry.names()
    unknown = set(laws) - set(registry.names())
    if unknown:
        raise ValueError(f'compile_kernels: unknown laws {sorted(unknown)}; '
                         f'known: {registry.names()}')
    return tuple(laws)


def cold_parts(parts: Sequence[str] = PARTS,
               laws: Sequence[str] | None = None) -> list[tuple[str, str | None]]:
    """Return the (part, law) pairs of ``parts`` not in the cache (law None: not per law)."""
    laws = _check(parts, laws)
    return [unit for unit in units(parts, laws) if not jit.kernels_cached(_record(*unit))]


class _Progress:
    """Announce a compilation, then report its elapsed time every PROGRESS_PERIOD_S."""

    def __init__(self, cold: list[tuple[str, str | None]], log: Callable[[str], None]) -> None:
        self._log = log
        self._cold = cold
        self._done = threading.Event()
        self._part = ''
        self._start_s = time.monotonic()

    def __enter__(self) -> '_Progress':
        if self._cold:
            self._log(f'compiling the kernels of {describe(self._cold)} once for this '
                      f'version of the core: {_expected(_estimate_s(self._cold))}; cached '
                      f'afterwards in {jit.numba.config.CACHE_DIR or "numba defaults"}')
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


def compile_kernels(parts: Sequence[str] = PARTS,
                    log: Callable[[str], None] = _stderr,
                    laws: Sequence[str] | None = None) -> None:
    """Call every kernel of ``parts`` once in this process (compiling it, or loading it).

    A process compiles only the parts it runs, for the laws it flies (a controller
    ``('controller',)`` for its own law; ``laws`` None: every registered law). Parts not in
    the cache are announced through ``log`` (one line, default stderr) with an estimate, and
    their progress follows; parts in the cache load silently (about a second).

    Raises
    ------
    ValueError
        For a part not in :data:`PARTS` or a law not registered.
    """
    laws = _check(parts, laws)
    cold = cold_parts(parts, laws)
    with _Progress(cold, log) as progress:
        _call_kernels(tuple(parts), laws, progress)
    for unit in units(parts, laws):
        jit.mark_cached(_record(*unit))


def compile_ahead(parts: Sequence[str] = PARTS, log: Callable[[str], None] = _stderr,
                  laws: Sequence[str] | None = None, jobs: int | None = None) -> None:
    """Fill the cache with ``parts`` for ``laws`` (as :func:`compile_kernels`), in parallel.

    For a process that runs no kernel itself (``make venv``, the test session, ``fly``
    before its children): nothing is loaded when every part is cached. Otherwise the cold
    parts compile in processes of their own (``jobs`` > 1, default one per core): the plant
    beside the controller's update, then the loop (which calls both, so it comes second and
    loads them). One process (``jobs`` 1, or a single cold part) compiles here.

    Raises
    ------
    ValueError
        For a part not in :data:`PARTS` or a law not registered.
    RuntimeError
        When a compiling process fails (its exit status; its output went to ``log``).
    """
    laws = _check(parts, laws)
    cold = cold_parts(parts, laws)
    if not cold:
        return
    jobs = max(1, os.cpu_count() or 1) if jobs is None else max(1, jobs)
    if jobs == 1 or len({part for part, _ in cold}) == 1:
        compile_kernels([part for part in parts if any(part == p for p, _ in cold)], log,
                        laws)
        return
    # The loop calls the update and the plant, so it compiles after them and loads theirs.
    phases = [_by_part([unit for unit in cold if unit[0] != 'loop']),
              _by_part([unit for unit in cold if unit[0] == 'loop'])]
    phases = [groups for groups in phases if groups]
    estimate_s = sum(max(_estimate_s(group) for group in groups) for groups in phases)
    start_s = time.monotonic()
    processes = max(len(groups) for groups in phases)
    at_once = 'one process' if processes == 1 else f'{processes} processes at once'
    log(f'compiling the kernels of {describe(cold)} once for this version of the core, '
        f'{at_once}: {_expected(estimate_s, processes)}; cached '
        f'afterwards in {jit.numba.config.CACHE_DIR or "numba defaults"}')
    for groups in phases:
        _run_processes(groups, log)
    log(f'kernels compiled in {time.monotonic() - start_s:.0f} s')


def _by_part(units: list[tuple[str, str | None]]) -> list[list[tuple[str, str | None]]]:
    """Group ``units`` by part: one process compiles every law of a part.

    numba adds a signature to a kernel's cache index by reading the index, adding to it and
    writing it back: two processes compiling the same kernel for two laws at once could each
    write back an index without the other's law. Different parts compile different kernels.
    """
    groups: dict[str, list[tuple[str, str | None]]] = {}
    for unit in units:
        groups.setdefault(unit[0], []).append(unit)
    return list(groups.values())


def _relay(stream, prefix: str, log: Callable[[str], None]) -> None:
    for line in stream:
        log(f'{prefix}{line.rstrip()}')


def _run_processes(groups: list[list[tuple[str, str | None]]],
                   log: Callable[[str], None]) -> None:
    children = []
    for group in groups:
        parts = list(dict.fromkeys(part for part, _ in group))
        laws = sorted({law for _, law in group if law is not None})
        command = [sys.executable, '-m', 'anfitsmc_ros.core.warm', '--jobs', '1', *parts]
        if laws:
            command += ['--laws', ','.join(laws)]
        children.append(subprocess.Popen(command, stdin=subprocess.DEVNULL,
                                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                         text=True))
    # Each child's lines as they come (its announcement and progress), through ``log``.
    readers = [threading.Thread(target=_relay, args=(child.stdout, f'[{group[0][0]}] ', log),
                                daemon=True)
               for child, group in zip(children, groups)]
    for reader in readers:
        reader.start()
    try:
        failed = [(child.args, child.wait()) for child in children]
    except BaseException:
        # Interrupted (Ctrl-C, SIGTERM): no compilation goes on without the one that asked.
        for child in children:
            child.kill()
            child.wait()
        raise
    for reader in readers:
        reader.join()
    failed = [(args, code) for args, code in failed if code != 0]
    if failed:
        raise RuntimeError('; '.join(f'{" ".join(args[1:])} exited with status {code}'
                                     for args, code in failed))


def exercise_plant(scenario, vehicle) -> None:
    """Call every kernel plant_sim calls, once, on ``scenario``'s plant (compiling them)."""
    from anfitsmc_ros.core.metrics import state_diverged
    from anfitsmc_ros.core.plant import make_plant
    from anfitsmc_ros.core.sensing import OdometryModel
    plant = make_plant(scenario, vehicle)
    truth = plant.state()
    OdometryModel(scenario.sensing).measure(truth)
    state_diverged(truth, scenario.trajectory.sample(0.0))
    plant.step(np.full(4, 0.1) + [vehicle.mass_kg * vehicle.gravity_mps2, 0, 0, 0],
               scenario.control_period_ns)
    plant.disturbance()
    plant.applied_inputs()
    plant.motor_speeds_radps()


def _call_kernels(parts: tuple[str, ...], laws: tuple[str, ...], progress: _Progress) -> None:
    from anfitsmc_ros.core.batch import run_closed_loop
    from anfitsmc_ros.core.controllers.step import warm_up
    from anfitsmc_ros.core.vehicle import load_vehicle
    if 'controller' in parts:
        progress.part('controller')
        warm_up(laws)
    if 'plant' not in parts and 'loop' not in parts:
        return
    vehicle = load_vehicle()
    for model in ('paper', 'rigid_body'):
        scenario = _scenario(model)
        if 'plant' in parts:
            progress.part(f'plant ({model})')
            exercise_plant(scenario, vehicle)
        if 'loop' in parts:
            progress.part(f'loop ({model})')
            for name in laws:
                run_closed_loop(scenario, name, vehicle)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m anfitsmc_ros.core.warm``: fill the cache ahead (make venv runs it)."""
    cli = argparse.ArgumentParser(prog='python -m anfitsmc_ros.core.warm',
                                  description='Compile the kernels of the parts named into the '
                                              'numba cache (default every part).')
    cli.add_argument('parts', nargs='*', metavar='PART', help=f'of {", ".join(PARTS)}')
    cli.add_argument('--laws', help='comma-separated laws of the per-law parts '
                                    f'({", ".join(PER_LAW)}); default every registered law')
    cli.add_argument('--jobs', type=int, help='processes compiling at once (default: cores)')
    args = cli.parse_args(argv)
    laws = None if args.laws is None else tuple(filter(None, args.laws.split(',')))
    try:
        compile_ahead(tuple(args.parts) or PARTS, laws=laws, jobs=args.jobs)
    except ValueError as err:
        cli.error(str(err))
    except RuntimeError as err:
        print(f'warm: {err}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    # SIGTERM (a stopped make, a killed job) unwinds as SystemExit: the compiling children go too.
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    sys.exit(main())
