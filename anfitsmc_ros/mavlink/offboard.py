# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The companion's offboard-mode request and the ArduPilot parameters it depends on.

- The offboard mode (PX4 OFFBOARD, ArduPilot GUIDED / GUIDED_NOGPS) is wanted on request and
  asked for by the link once the setpoint stream has run long enough; a refusal is retried
  after another full stream interval, up to ``mode_attempts`` times (:class:`OffboardMode`).
- ArduPilot: GUID_OPTIONS and ATC_ANGLE_BOOST are read first; GUIDED is not requested unless
  GUID_OPTIONS bit 3 makes ``thrust`` a thrust, a boost is warned about
  (:class:`ArduPilotParams`).
"""
from __future__ import annotations

import threading
from typing import Callable

from anfitsmc_ros.mavlink.commands import CommandRequest
from anfitsmc_ros.mavlink.modes import GUID_OPTIONS_THRUST

#: ArduPilot parameters the bridge reads before GUIDED: thrust semantics and angle boost.
ARDUPILOT_PARAMS = ('GUID_OPTIONS', 'ATC_ANGLE_BOOST')
PARAM_READ_ATTEMPTS = 5
PARAM_READ_PERIOD_S = 1.0

Event = Callable[[str, str], None]


class OffboardMode:
    """Whether the offboard mode is wanted, requested, active; its outcome for the waiters.

    Not thread-safe on its own: the link calls it under its lock. ``done`` is set when the
    mode was accepted or given up; ``text`` says which and why.
    """

    def __init__(self, on_event: Event):
        self._event = on_event
        self.wanted = False
        self.active = False
        self.attempt = 0
        self.request: CommandRequest | None = None
        self.ready_s: float | None = None     # a refused request is retried from then on
        self.accepted_s = 0.0
        self.done = threading.Event()
        self.text = ''
        #: Given up (refused past the attempts, or not to be asked for): ``text`` says why.
        self.gave_up = False

    def want(self) -> None:
        """Start over: wanted, not active, no attempt made."""
        self.wanted = True
        self.active = False
        self.attempt = 0
        self.ready_s = None
        self.text = ''
        self.gave_up = False
        self.done.clear()

    def drop(self) -> None:
        """Neither wanted nor active (another mode was asked for)."""
        self.wanted = self.active = False

    def give_up(self, text: str, level: str = 'error') -> None:
        """No longer wanted, for the reason ``text``; wakes the waiters."""
        self.wanted = False
        self.text = text
        self.gave_up = True
        if level:
            self._event(level, text)
        self.done.set()

    def answered(self, request: CommandRequest, now_s: float, mode_name: str,
                 retry_after_s: float, attempts: int) -> None:
        """Take in the autopilot's answer (or silence) to the mode request ``request``."""
        self.request = None
        if not self.wanted:
            return
        if request.accepted:
            self.wanted = False
            self.active = True
            self.accepted_s = now_s
            self.text = f'{mode_name} accepted'
            self._event('info', self.text)
            self.done.set()
            return
        self.attempt += 1
        text = request.text or f'{request.label}: no answer'
        if self.attempt >= attempts:
            self.give_up(text + f' (gave up after {self.attempt} attempts)')
            return
        # Refused (typically: the autopilot has not seen enough setpoints): stream on for
        # another full interval, then ask again.
        self.text = text
        self.ready_s = now_s + retry_after_s
        self._event('info', f'{text}; streaming on, retry {self.attempt + 1}/{attempts}')


class ArduPilotParams:
    """Reads GUID_OPTIONS and ATC_ANGLE_BOOST and judges whether GUIDED may be requested."""

    def __init__(self, on_event: Event):
        self._event = on_event
        self.values: dict[str, float] = {}
        self.reads = 0
        self._next_read_s = 0.0

    def due(self, now_s: float) -> list[str]:
        """Return the parameters to request now.

        Each is asked once a second, :data:`PARAM_READ_ATTEMPTS` times.
        """
        missing = [name for name in ARDUPILOT_PARAMS if name not in self.values]
        if not missing or self.reads >= PARAM_READ_ATTEMPTS or now_s < self._next_read_s:
            return []
        self.reads += 1
        self._next_read_s = now_s + PARAM_READ_PERIOD_S
        return missing

    def handle(self, name: str, value: float) -> None:
        """Handle a PARAM_VALUE: keep the first value of each parameter read, warn of a boost."""
        if name not in ARDUPILOT_PARAMS or name in self.values:
            return
        self.values[name] = float(value)
        self._event('info', f'autopilot {name} = {value:g}')
        if name == 'ATC_ANGLE_BOOST' and value >= 0.5:
            self._event('warn', 'ATC_ANGLE_BOOST is on: ArduPilot divides the thrust by '
                        'cos(tilt) again; set ATC_ANGLE_BOOST = 0 (docs/HARDWARE.md)')

    def waiting(self) -> bool:
        """Return True while GUID_OPTIONS is unknown and reads remain: judge it later."""
        return 'GUID_OPTIONS' not in self.values and self.reads < PARAM_READ_ATTEMPTS

    def guid_options_problem(self) -> str | None:
        """Why GUIDED must not be requested (thrust would be read as a climb rate), if so."""
        value = self.values.get('GUID_OPTIONS')
        if value is None:
            return ('GUID_OPTIONS could not be read: cannot tell whether ArduPilot takes the '
                    'thrust as thrust (set check_guid_options false only if you know it does)')
        if not int(value) & GUID_OPTIONS_THRUST:
            return (f'GUID_OPTIONS = {int(value)}: bit 3 (8) is clear, so ArduPilot would read '
                    'the thrust as a climb rate; set GUID_OPTIONS to include 8')
        return None
