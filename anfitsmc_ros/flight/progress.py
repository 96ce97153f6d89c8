# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The progress display of a simulated flight: plant_sim's progress events as one line."""
from __future__ import annotations

import sys
import time

from anfitsmc_ros.core import events


class Progress:
    """Shows ``progress`` events as one updating line (on a terminal) or a line every 5 s."""

    def __init__(self, label: str, quiet: bool = False):
        self.label = label
        self.quiet = quiet
        self._tty = sys.stdout.isatty()
        self._last = 0.0

    def __call__(self, event: dict) -> None:
        """Show a ``progress`` event; other events (and every event when quiet) are ignored."""
        if event['event'] != events.PROGRESS or self.quiet:
            return
        try:
            text = (f'[{self.label}] t = {float(event["t_s"]):6.2f} / '
                    f'{float(event["duration_s"]):g} s')
        except (KeyError, TypeError, ValueError):
            return      # a malformed progress line is not worth stopping a flight for
        now = time.monotonic()
        if self._tty:
            print('\r' + text, end='', flush=True)
        elif now - self._last >= 5.0:
            self._last = now
            print(text, flush=True)

    def done(self) -> None:
        """End the updating line (the flight is over)."""
        if self._tty and not self.quiet:
            print()
