# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The event lines a child process prints on stdout for ``fly``: one JSON object per line.

:func:`emit_event` writes them, :func:`parse_event` reads them; the events in use and their
fields: docs/ARCHITECTURE.md, "Child events".
"""
from __future__ import annotations

import json
import sys
from typing import Any, Mapping, TextIO

from anfitsmc_ros.core.metrics import json_safe

PROGRESS, SUMMARY, OFFBOARD, LISTENING, STOPPED, RECORDING, GAVE_UP = (
    'progress', 'summary', 'offboard', 'listening', 'stopped', 'recording', 'gave_up')
#: The key that names the event in a line.
EVENT_KEY = 'event'


def format_event(name: str, fields: Mapping[str, Any] | None = None) -> str:
    """One event line (no newline): ``{"event": name, **fields}`` as strict JSON.

    Raises
    ------
    ValueError
        If ``name`` is empty or ``fields`` has a key ``event`` (it would hide the name).
    """
    if not name:
        raise ValueError('an event needs a name')
    fields = dict(fields or {})
    if EVENT_KEY in fields:
        raise ValueError(f'event {name!r}: a field may not be called {EVENT_KEY!r}')
    return json.dumps(json_safe({EVENT_KEY: name, **fields}), allow_nan=False)


def emit_event(name: str, fields: Mapping[str, Any] | None = None,
               stream: TextIO | None = None) -> None:
    """Write one event line to ``stream`` (default stdout) and flush it (``fly`` waits on it)."""
    stream = sys.stdout if stream is None else stream
    stream.write(format_event(name, fields) + '\n')
    stream.flush()


def parse_event(line: str) -> dict | None:
    """Parse the event of one stdout line (a dict with a str ``event`` key); None if none."""
    try:
        record = json.loads(line)
    except (ValueError, RecursionError):    # a child's line is not trusted to be anything
        return None
    if not isinstance(record, dict) or not isinstance(record.get(EVENT_KEY), str):
        return None
    return record
