# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Running the cases of a campaign: in this process, on an embedded Dask cluster, or remote.

Each case (controller, sample) is one task; results are put back in (controller, sample)
order, and a case's numbers depend on the seed and its id only, so the table is the same
bit for bit whatever the workers.
"""
from __future__ import annotations

import csv
import math
import os
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from itertools import islice
from typing import Callable, Iterable, Iterator, TextIO

from anfitsmc_ros.campaign.outcome import fly_case
from anfitsmc_ros.campaign.spec import Campaign, check_samples

#: The folder that holds the ``anfitsmc_ros`` package: on the workers' PYTHONPATH.
PACKAGE_ROOT = Path(__file__).resolve().parents[2]


#: Most cases one Dask task flies.
CHUNK_CASES = 16


def default_workers() -> int:
    """Return the number of cores this process may run on (one worker process each)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:     # not Linux
        return os.cpu_count() or 1


class Progress:
    """A progress bar on a stream (stderr): redrawn in place on a terminal, else every 10 %."""

    def __init__(self, total: int, stream: TextIO | None = None, enabled: bool = True,
                 label: str = 'campaign', unit: str = 'flights'):
        self.total = total
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.label = label
        self.unit = unit
        self.done = 0
        self._start = time.monotonic()
        self._tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self._last_draw = -math.inf
        self._last_tenth = -1

    def advance(self, count: int = 1) -> None:
        """Count finished items (flights, figures) and redraw."""
        self.done += count
        if not self.enabled:
            return
        now = time.monotonic()
        finished = self.done >= self.total
        if self._tty:
            if finished or now - self._last_draw >= 0.1:   # at most 10 redraws a second
                self._last_draw = now
                self.stream.write('\r' + self.line(now))
                if finished:
                    self.stream.write('\n')
                self.stream.flush()
        else:
            tenth = (10 * self.done) // max(self.total, 1)
            if tenth != self._last_tenth:
                self._last_tenth = tenth
                self.stream.write(self.line(now) + '\n')
                self.stream.flush()

    def line(self, now: float | None = None) -> str:
        """Return the bar as text: ``campaign [####------] 12/40 flights 0:05 ETA 0:12``."""
        now = time.monotonic() if now is None else now
        elapsed_s = now - self._start
        share = self.done / self.total if self.total else 1.0
        filled = int(round(30 * share))
        eta = ('--:--' if self.done == 0
               else _clock(elapsed_s * (self.total - self.done) / self.done))
        return (f'{self.label} [{"#" * filled}{"-" * (30 - filled)}] {self.done}/{self.total} '
                f'{self.unit} {_clock(elapsed_s)} ETA {eta}')


def _clock(seconds: float) -> str:
    minutes, secs = divmod(int(round(seconds)), 60)
    return f'{minutes}:{secs:02d}'


def run_cases(campaign: Campaign, controllers: list[str], *, workers: int | None = None,
              scheduler: str | None = None,
              advance: Callable[[int], None] | None = None) -> list[dict]:
    """Fly every (controller, sample) of the campaign and return the rows in that order.

    Parameters
    ----------
    campaign : Campaign
        With ``samples`` and ``seed`` as they should be run.
    controllers : list of str
    workers : int, optional
        Embedded LocalCluster of this many worker processes (default: one per core); 0 flies
        the cases in this process, without Dask.
    scheduler : str, optional
        The address of a running Dask scheduler (``tcp://host:8786``); ``workers`` is then
        ignored. Its workers must be able to import this package.
    advance : callable, optional
        Called with 1 after each finished case (the progress bar).
    """
    check_samples(campaign.samples, 'samples')
    # Drawn as they are flown, never listed whole: a campaign's cases cost no memory up front.
    cases = ((name, sample, None) for name in controllers for sample in range(campaign.samples))
    total = len(controllers) * campaign.samples
    if scheduler is None and workers == 0:
        return fly_cases(campaign, cases, None, advance, total=total)
    with dask_client(workers, scheduler) as client:
        return fly_cases(campaign, cases, client, advance, total=total)


def fly_cases(campaign: Campaign, cases: Iterable[tuple[str, int, dict | None]], client=None,
              advance: Callable[[int], None] | None = None,
              total: int | None = None) -> list[dict]:
    """Fly the cases ``(controller, sample, gains or None)`` and return their rows in order.

    Parameters
    ----------
    campaign : Campaign
    cases : iterable of (str, int, dict or None)
        ``gains`` None flies the campaign's gains file (:func:`outcome.fly_case`). Taken as
        they are flown: at most a few chunks per worker are drawn ahead.
    client : distributed.Client, optional
        Flies the cases on its cluster, up to CHUNK_CASES a task; None flies them in this
        process.
    advance : callable, optional
        Called with 1 after each finished case (the progress bar).
    total : int, optional
        How many cases there are (default ``len(cases)``): sizes the chunks.
    """
    tick = advance or (lambda count: None)
    if client is None:
        rows = []
        for name, sample, gains in cases:
            rows.append(fly_case(campaign, name, sample, gains))
            tick(1)
        return rows
    from distributed import as_completed
    total = len(cases) if total is None else total  # type: ignore[arg-type]
    # Sent once to every worker instead of once per task.
    # hash=False: a new key per call; scattering equal data again would share the old key, and
    # releasing the old future (the previous generation of a tuning) would lose it.
    shared = client.scatter(campaign, broadcast=True, hash=False)
    # A flight takes tens of milliseconds, the scheduler's round trip per task a few: cases go
    # in chunks, enough of them to keep every worker busy to the end, and only a window of
    # chunks is drawn and submitted ahead of the finished ones.
    workers = max(1, len(client.scheduler_info().get('workers', {})))
    size = max(1, min(CHUNK_CASES, total // (4 * workers)))
    window = 8 * workers
    source = iter(cases)
    done: list[list[dict] | None] = []
    order: dict = {}
    running = as_completed()

    def submit() -> None:
        chunk = list(islice(source, size))
        if chunk:
            future = client.submit(_fly_chunk, shared, chunk, pure=False)
            order[future.key] = (len(done), len(chunk))
            done.append(None)
            running.add(future)

    for _ in range(window):
        submit()
    for future in running:
        index, count = order.pop(future.key)
        done[index] = future.result()
        tick(count)
        submit()
    return [row for chunk in done for row in chunk]


def _fly_chunk(campaign: Campaign, cases: list[tuple[str, int, dict | None]]) -> list[dict]:
    return [fly_case(campaign, name, sample, gains) for name, sample, gains in cases]


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None) -> Iterator:
    """Yield a Dask client: to ``scheduler``, or to an embedded LocalCluster of ``workers``.

    The embedded workers are processes (the flights are pure Python: threads would share one
    interpreter lock) with one thread each, started with this package on their PYTHONPATH
    and their scratch space in the temporary folder, not the current one.
    """
    import logging

    from distributed import Client, LocalCluster
    if scheduler is not None:
        with Client(scheduler) as client:
            _check_workers_import(client)
            yield client
        return
    path = os.pathsep.join(p for p in (str(PACKAGE_ROOT), os.environ.get('PYTHONPATH', ''))
                           if p)
    count = default_workers() if workers is None else int(workers)
    if count < 1:
        raise ValueError(f'an embedded cluster needs at least 1 worker, got {count}')
    cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR,
                           local_directory=tempfile.gettempdir(), env={'PYTHONPATH': path})
    with cluster, Client(cluster) as client:
        yield client


def _worker_can_import() -> str:
    import anfitsmc_ros.campaign.outcome as outcome
    return outcome.__file__


def _check_workers_import(client) -> None:
    """Fail early, naming the workers, when the remote ones cannot import the package."""
    try:
        client.run(_worker_can_import)
    except ImportError as err:
        raise RuntimeError('the Dask workers cannot import anfitsmc_ros: install this package '
                           f'(same version) on every worker ({err})') from err


def write_table(path: str | Path, columns: list[str], rows: list[dict]) -> None:
    """Write the rows as CSV: floats in their shortest round-trip form, NaN as ``nan``.

    ``repr`` of a float reads back to the same float, so the file holds the numbers bit for
    bit (pandas reads it; ``True``/``False`` come back as booleans).
    """
    with Path(path).open('w', encoding='utf-8', newline='') as stream:
        writer = csv.writer(stream, lineterminator='\n')
        writer.writerow(columns)
        for row in rows:
            writer.writerow([repr(row[c]) if isinstance(row[c], float) else row[c]
                             for c in columns])
