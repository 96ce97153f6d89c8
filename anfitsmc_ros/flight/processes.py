# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Child process supervision: start the nodes of a flight, watch them, stop them in stages.

Children are stopped with SIGINT, then SIGTERM, then SIGKILL (each after a timeout). While fly
stops them, Ctrl-C (or SIGTERM to fly) does not break the stop: the first one ends the flight,
a second one moves the child being stopped on to its next signal at once, and from the third on
every child still running is killed. Whatever happens, each child's fate is recorded, so what
fly says afterwards is what is true.
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import anfitsmc_ros

#: Seconds a child gets after SIGINT, then after SIGTERM, before the next signal.
STOP_TIMEOUTS_S = (10.0, 3.0)
#: Seconds to wait for a child to disappear after SIGKILL (it can hang in the kernel).
KILL_WAIT_S = 5.0
#: From this many Ctrl-C on, every child still running is killed without waiting.
KILL_AFTER_INTERRUPTS = 3
#: Exit statuses of a child stopped by fly that count as a clean stop.
_CLEAN_STOP = {0, -signal.SIGINT, -signal.SIGTERM, 128 + signal.SIGINT, 128 + signal.SIGTERM}
#: How a child ended (``Child.fate``).
RUNNING, EXITED, STOPPED, KILLED = 'running', 'exited', 'stopped', 'killed'
_POLL_S = 0.05
_PR_SET_PDEATHSIG = 1
try:  # loaded here, not in the forked child, where loading could wait on a lock forever
    _LIBC = ctypes.CDLL(None, use_errno=True)
except OSError:
    _LIBC = None


class Interrupts:
    """Ctrl-C and SIGTERM of the fly process, counted.

    The first raises KeyboardInterrupt (the flight ends and its children are stopped); later ones
    only count, so they cannot break off the stop the first one started; :meth:`ProcessGroup.stop`
    reads the count to hurry. Installed by ``fly`` (:meth:`install`); without it Python's
    default Ctrl-C handling applies and the count stays 0.
    """

    def __init__(self) -> None:
        self.count = 0

    def install(self) -> None:
        """Handle SIGINT and SIGTERM with this counter (main thread only)."""
        signal.signal(signal.SIGINT, self._handle)
        signal.signal(signal.SIGTERM, self._handle)

    def _handle(self, signum: int, frame) -> None:
        self.count += 1
        if self.count == 1:
            raise KeyboardInterrupt


#: The fly process's interrupt counter (signals are process-wide, so there is one).
INTERRUPTS = Interrupts()


def _child_setup(rt_priority: int) -> Callable[[], None]:
    """Return what a child does before exec: die with fly and, when asked, run SCHED_FIFO.

    It gets SIGTERM if fly dies, so no node outlives it; SCHED_FIFO keeps a loaded machine from
    delaying its wake-ups.
    """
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


#: Where Fast DDS looks for XML profiles: the variable (2.x, what Jazzy ships; 3.x's name), and
#: the file of the working directory it reads when neither is set.
_DDS_PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
_DDS_PROFILE_IN_CWD = ('DEFAULT_FASTRTPS_PROFILES.xml', 'DEFAULT_FASTDDS_PROFILES.xml')


def use_dds_profile(env: dict[str, str] | os._Environ, cwd: Path | None = None) -> bool:
    """Point Fast DDS at config/fastdds.xml in ``env`` unless a profile is chosen already.

    The profile makes a late-started node's discovery and a flight's last acknowledgements take
    tenths of a second instead of up to 3 s (docs/NODES.md#middleware). A profile the user chose
    (either variable, or a default file in ``cwd``, default the working directory) is left as it
    is. Returns whether ``env`` was changed.
    """
    from anfitsmc_ros.core.config import config_dir
    folder = Path.cwd() if cwd is None else cwd
    if any(env.get(name) for name in _DDS_PROFILE_VARIABLES) or \
            any((folder / name).is_file() for name in _DDS_PROFILE_IN_CWD):
        return False
    env[_DDS_PROFILE_VARIABLES[0]] = str(config_dir() / 'fastdds.xml')
    return True


def child_env(domain_id: int | None, simulated: bool = True) -> dict[str, str]:
    """Build the environment of the nodes.

    It holds the domain, localhost discovery for a simulated flight (unless the user set it),
    the package's Fast DDS profile (unless the user chose one, :func:`use_dds_profile`),
    unbuffered output, and this package importable.
    """
    env = dict(os.environ)
    use_dds_profile(env)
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


@dataclass
class ChildSpec:
    """One process of a flight: a name for messages, its command line and environment.

    ``main`` marks the child whose clean exit (status 0) ends the flight (plant_sim in
    simulation); ``on_line`` receives each stdout line of it (events, see ``core.events``).
    """

    name: str
    argv: list[str]
    env: dict[str, str]
    main: bool = False
    on_line: Callable[[str], None] | None = None
    #: SCHED_FIFO priority (1..99) for a node on the control path; 0 = normal scheduling.
    rt_priority: int = 0
    #: Working directory (None: fly's), for a child that writes files where it runs.
    cwd: Path | None = None
    #: Exit statuses that also count as a clean stop once fly has signalled the child (MAVProxy
    #: ends every shutdown with 1); an exit during the flight fails it whatever the status.
    stop_codes: tuple[int, ...] = ()


@dataclass
class Child:
    """A started :class:`ChildSpec`; ``fate`` is one of RUNNING, EXITED, STOPPED, KILLED."""

    spec: ChildSpec
    process: subprocess.Popen
    log_path: Path
    reader: threading.Thread | None = None
    stopped_by_us: bool = False
    fate: str = RUNNING

    def tail(self, lines: int = 12) -> str:
        """Return the end of the child's log (its stderr and stdout)."""
        try:
            text = self.log_path.read_text(encoding='utf-8', errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.rstrip().splitlines()[-lines:])


class ChildFailed(RuntimeError):
    """A child exited when it should not have (or with a non-zero status)."""

    def __init__(self, child: Child, code: int | None, when: str):
        self.child, self.code = child, code
        signal_name = ''
        if code is not None and code < 0:
            try:
                signal_name = f' (killed by {signal.Signals(-code).name})'
            except ValueError:
                pass
        tail = child.tail()
        status = '' if code is None else f' with exit code {code}{signal_name}'
        super().__init__(f'child {child.spec.name!r} {when}{status}'
                         + (f'; end of {child.log_path}:\n{tail}' if tail else ''))


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) ended a flight; ``children`` tells how each of its children ended."""

    def __init__(self, children: Sequence[Child]):
        super().__init__()
        self.children = list(children)

    def __str__(self) -> str:
        return describe_fates(self.children)


def describe_fates(children: Sequence[Child]) -> str:
    """Tell what became of the children, as true as fly knows it (``poll()`` is asked again)."""
    for child in children:
        if child.fate == RUNNING and child.process.poll() is not None:
            child.fate = EXITED
    groups = {fate: [c.spec.name for c in children if c.fate == fate]
              for fate in (STOPPED, EXITED, KILLED, RUNNING)}
    if not children:
        return 'no node was running'
    if len(groups[STOPPED]) + len(groups[EXITED]) == len(children):
        return f'every node was stopped ({", ".join(c.spec.name for c in children)})'
    parts = []
    if groups[STOPPED]:
        parts.append('stopped: ' + ', '.join(groups[STOPPED]))
    if groups[EXITED]:
        parts.append('had exited: ' + ', '.join(groups[EXITED]))
    if groups[KILLED]:
        parts.append('killed with SIGKILL: ' + ', '.join(groups[KILLED]))
    if groups[RUNNING]:
        parts.append('STILL RUNNING: ' + ', '.join(
            f'{c.spec.name} (pid {c.process.pid})' for c in children if c.fate == RUNNING))
    return '; '.join(parts)


class ProcessGroup:
    """Start, watch and stop the children of one flight.

    Used as a context manager it stops every child on the way out, whatever ended the flight;
    a Ctrl-C then leaves as :class:`Interrupted` (a KeyboardInterrupt) naming each child's fate.
    """

    def __init__(self, log_dir: Path, stop_order: Sequence[str] = (),
                 interrupts: Interrupts = INTERRUPTS):
        self.log_dir = log_dir
        self.stop_order = list(stop_order)
        self.children: list[Child] = []
        self.problems: list[ChildFailed] = []
        self._interrupts = interrupts
        self._warned_priority = False

    def __enter__(self) -> 'ProcessGroup':
        return self

    def __exit__(self, kind, error, traceback) -> bool:
        interrupted = kind is not None and issubclass(kind, KeyboardInterrupt)
        try:
            self.problems = self.stop()
        except KeyboardInterrupt:   # the first Ctrl-C came during the stop: finish it
            interrupted = True
            self.problems = self.stop()
        if interrupted:
            raise Interrupted(self.children) from None
        return False

    def start(self, spec: ChildSpec) -> Child:
        """Start one child; stdout and stderr go to ``log_dir/<name>.log``.

        Stdout goes through ``spec.on_line`` too when given. Children run in their own session
        so a Ctrl-C reaches fly only, which then stops them in order.
        """
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f'{spec.name}.log'
        # Append mode for both writers (the child's stderr, fly's copy of its stdout), so
        # neither overwrites the other.
        log_path.write_text('', encoding='utf-8')
        log = log_path.open('a', encoding='utf-8')
        process = subprocess.Popen(
            spec.argv, env=spec.env, cwd=spec.cwd, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE if spec.on_line else log, stderr=log,
            start_new_session=True, preexec_fn=_child_setup(spec.rt_priority), text=True,
            bufsize=1, errors='replace')
        log.close()
        child = Child(spec, process, log_path)
        self.children.append(child)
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
            child.reader = threading.Thread(target=self._read,
                                            args=(process, spec.on_line, log_path), daemon=True)
            child.reader.start()
        return child

    @staticmethod
    def _read(process: subprocess.Popen, on_line: Callable[[str], None], log_path: Path) -> None:
        # The log keeps stdout too, so a failed child's last output is in its tail.
        with log_path.open('a', encoding='utf-8') as log:
            for line in process.stdout:
                log.write(line)
                log.flush()
                on_line(line.rstrip('\n'))

    def watch(self, poll_s: float = _POLL_S, timeout_s: float | None = None,
              abort: Callable[[], Exception | None] | None = None) -> None:
        """Return when the main child exits 0; ChildFailed when any child exits otherwise.

        TimeoutError after ``timeout_s`` (None: no limit); the exception ``abort()`` returns
        as soon as it returns one (a child said the flight cannot go on).
        """
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            problem = abort() if abort is not None else None
            if problem is not None:
                raise problem
            for child in self.children:
                code = child.process.poll()
                if code is None:
                    continue
                child.fate = EXITED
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

        ``order`` names children to stop one after the other (the others first; default the
        group's ``stop_order``, e.g. the recorder last, so it records everything the others
        sent). ``timeouts_s``: the waits after SIGINT and after SIGTERM. Returns the children
        that did not stop cleanly. Never raises KeyboardInterrupt itself when fly counts its
        interrupts (:class:`Interrupts`): a Ctrl-C hurries the stop instead.
        """
        order = list(self.stop_order if order is None else order)
        ranked = sorted(self.children, key=lambda c: (order.index(c.spec.name)
                                                      if c.spec.name in order else -1))
        announced = False
        problems = []
        for child in ranked:
            if child.process.poll() is not None:
                if child.fate == RUNNING:
                    child.fate = EXITED
                continue
            if self._interrupts.count and not announced:
                announced = True
                print('fly: stopping the nodes (Ctrl-C again to hurry, a third time to kill '
                      'them)', file=sys.stderr, flush=True)
            child.stopped_by_us = True
            code = self._stop_child(child, timeouts_s)
            if code is None:
                problems.append(ChildFailed(child, None, 'is still running after SIGKILL'))
            elif code not in _CLEAN_STOP and code not in child.spec.stop_codes:
                problems.append(ChildFailed(child, code, 'did not stop cleanly'))
        for child in self.children:
            if child.reader:
                child.reader.join(timeout=2.0)
        return problems

    def _stop_child(self, child: Child, timeouts_s: tuple[float, float]) -> int | None:
        """One child through the stages; its exit status (None: still running after SIGKILL)."""
        process = child.process
        stages = ((signal.SIGINT, timeouts_s[0]), (signal.SIGTERM, timeouts_s[1]),
                  (signal.SIGKILL, KILL_WAIT_S))
        for sig, timeout_s in stages:
            if self._interrupts.count >= KILL_AFTER_INTERRUPTS and sig != signal.SIGKILL:
                continue
            try:
                process.send_signal(sig)
            except ProcessLookupError:
                pass
            seen = self._interrupts.count
            deadline = time.monotonic() + timeout_s
            while True:
                try:
                    code = process.wait(timeout=min(_POLL_S, max(deadline - time.monotonic(),
                                                                 0.0)))
                except subprocess.TimeoutExpired:
                    code = None
                if code is not None:
                    child.fate = KILLED if sig == signal.SIGKILL else STOPPED
                    return code
                if time.monotonic() >= deadline:
                    break
                if self._interrupts.count != seen and sig != signal.SIGKILL:
                    if self._interrupts.count < KILL_AFTER_INTERRUPTS:
                        print(f'fly: hurrying: {child.spec.name} gets the next signal now',
                              file=sys.stderr, flush=True)
                    else:
                        print('fly: killing every node still running', file=sys.stderr,
                              flush=True)
                    break
        child.fate = RUNNING if process.poll() is None else KILLED
        return process.poll()
