# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The output folder of ``fly``: what may be written into, and what an earlier run left.

What goes where, when an earlier output is reused and when a folder is refused: docs/NODES.md.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Sequence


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


#: Suffix of the folder a flight is flown into while an earlier one holds its place.
STAGING_SUFFIX = '.new'


def is_fly_output(folder: Path) -> bool:
    """Whether ``folder`` is an earlier output of fly: it holds fly's marker."""
    marker = folder / MARKER
    if not marker.is_file():
        return False
    try:
        return json.loads(marker.read_text(encoding='utf-8')).get('written_by') == WRITER
    except (OSError, ValueError, AttributeError):
        return False


def flight_folder(folder: Path, controller: str) -> Path:
    """Return where to fly ``controller``: its own folder, or beside the earlier flight there.

    An earlier flight stays in place until :func:`adopt_flight` replaces it with the new one.
    """
    final = folder / controller
    staging = folder / f'.{controller}{STAGING_SUFFIX}'
    _remove(staging)
    return staging if final.exists() or final.is_symlink() else final


def adopt_flight(folder: Path, controller: str, flown: Path) -> Path:
    """Put the complete flight in ``flown`` in ``controller``'s place; return that place.

    The earlier flight is moved aside, the new one renamed in, then the earlier one removed
    (renames within one folder: never a moment without a whole flight in place). The report
    no longer describes the folder and is removed.
    """
    final = folder / controller
    if flown == final:
        return final
    old = folder / f'.{controller}.old'
    _remove(old)
    final.rename(old)
    flown.rename(final)
    _remove(old)
    _remove(folder / REPORT_DIR)
    return final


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
        # The flights (and the report on them) are replaced one by one, each once its new
        # flight is complete (flight_folder, adopt_flight).
        _remove(folder / REPLAY_DIR)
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
