# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The event stream from one child to ``fly``: its stdout lines, parsed (``core.events``)."""
from __future__ import annotations

import threading
import time
from typing import Callable

from anfitsmc_ros.core.events import parse_event


class EventStream:
    """Collects the events of one child's stdout (a :class:`ChildSpec` ``on_line``).

    ``on_event`` (optional) is called with each event as it arrives (the progress display);
    lines that are not events are ignored.
    """

    def __init__(self, on_event: Callable[[dict], None] | None = None):
        self.events: list[dict] = []
        self._on_event = on_event
        self._changed = threading.Event()

    def __call__(self, line: str) -> None:
        """Keep the event of one stdout line, if it is one, and hand it to ``on_event``."""
        event = parse_event(line)
        if event is None:
            return
        self.events.append(event)
        self._changed.set()
        if self._on_event is not None:
            self._on_event(event)

    def first(self, name: str) -> dict | None:
        """Return the first event called ``name`` so far, or None."""
        return next((e for e in self.events if e['event'] == name), None)

    def wait(self, name: str | tuple[str, ...], timeout_s: float,
             alive: Callable[[], bool]) -> dict | None:
        """Wait for the first event called ``name``: at most ``timeout_s``, while ``alive()``.

        ``name`` may be a tuple of names: the first event of any of them. Returns it, or None.
        """
        names = (name,) if isinstance(name, str) else tuple(name)
        end = time.monotonic() + timeout_s
        while True:
            event = next((e for e in self.events if e['event'] in names), None)
            if event is not None or not alive() or time.monotonic() >= end:
                return event
            self._changed.wait(0.05)
            self._changed.clear()
