# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The output folder of ``fly``: what may be written into, and what an earlier run left.

``fly --output DIR`` writes ``DIR/flight.json`` (the marker: which run wrote the folder, and
each flight's verdict), ``DIR/<controller>/{bag,metrics.json,logs}``, ``DIR/report/`` and,
for a replayed campaign sample, ``DIR/replay/`` (the case's files). A folder is an earlier
output of fly when it holds the marker, or only that layout (folders made before the marker
existed). Such a folder is reused: each controller flown now replaces its folder whole, and
the report and the replay folder are removed (the report is written again from this run's
bags), so nothing stale stays mixed with the new flights. Any other folder that holds files is
refused unless the user says ``--overwrite`` (then only those same entries are replaced).
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Sequence

from anfitsmc_ros.core.controllers import CONTROLLER_TYPES

#: The marker fly writes at the top of its output folder.
MARKER = 'flight.json'
#: What the marker's ``written_by`` says.
WRITER = 'anfitsmc_ros.fly'
#: The report's folder in the output.
REPORT_DIR = 'report'
#: The files of a replayed campaign sample (``fly --campaign FILE --replay ID``) in the output.
REPLAY_DIR = 'replay'
#: What a flight's folder holds.
FLIGHT_ENTRIES = ('bag', 'metrics.json', 'logs')


class OutputError(Exception):
    """The output folder cannot be used (the message names it and says why)."""


def is_fly_output(folder: Path) -> bool:
    """Whether ``folder`` is an earlier output of fly (its marker, or only fly's layout)."""
    marker = folder / MARKER
    if marker.is_file():
        try:
            return json.loads(marker.read_text(encoding='utf-8')).get('written_by') == WRITER
        except (OSError, ValueError, AttributeError):
            return False
    entries = list(folder.iterdir())
    flights = [e for e in entries if e.is_dir() and e.name in CONTROLLER_TYPES]
    if not flights:
        return False
    for entry in entries:
        if entry.name == REPORT_DIR and entry.is_dir():
            continue
        if entry not in flights or not {p.name for p in entry.iterdir()} <= set(FLIGHT_ENTRIES):
            return False
    return True


def prepare_output(folder: Path, controllers: Sequence[str], overwrite: bool,
                   run: dict) -> None:
    """Make ``folder`` ready for a run flying ``controllers``; write the marker (``run``).

    Raises
    ------
    OutputError
        ``folder`` is a file, cannot be created or written, or holds files that are not an
        earlier output of fly (and ``overwrite`` is false). Nothing is removed then.
    """
    if folder.exists() and not folder.is_dir():
        raise OutputError(f'--output {folder}: is a file, not a folder')
    try:
        folder.mkdir(parents=True, exist_ok=True)
        holds_files = any(folder.iterdir())
        if holds_files and not overwrite and not is_fly_output(folder):
            raise OutputError(
                f'--output {folder}: the folder holds files and is not an earlier output of '
                f'fly (no {MARKER}); choose another folder or pass --overwrite')
        # Written first: it proves the folder is writable before anything is removed.
        write_marker(folder, run)
        # A replayed sample's files describe the run that wrote them: never left to another.
        for name in [*controllers, REPORT_DIR, REPLAY_DIR]:
            _remove(folder / name)
    except OSError as err:
        raise OutputError(f'--output {folder}: cannot write there ({err.strerror or err})') \
            from None


def write_marker(folder: Path, run: dict) -> None:
    """``folder/flight.json``: ``{"written_by": "anfitsmc_ros.fly", **run}``."""
    text = json.dumps({'written_by': WRITER, **run}, indent=1, allow_nan=False) + '\n'
    (folder / MARKER).write_text(text, encoding='utf-8')


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()
