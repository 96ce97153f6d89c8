# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The companion's per-step state, ROS-free: the bridge node and the batch twin both use it.

- :class:`CommandPairer`: ``cmd_wrench`` + ``cmd_attitude`` halves with one stamp -> one
  command (the wrench alone in actuator mode); stale halves are dropped, newest wins.
- :class:`LockstepStamps`: lockstep telemetry stamps (sim time since the autopilot's boot) ->
  flight time (0 at the first telemetry after the offboard mode was accepted), on the control
  grid; tells a new step from a re-sent one, and gives the stamp a setpoint must carry back.
- :func:`preflight_command`: what the companion streams before it flies (PX4 accepts OFFBOARD
  only over a running stream): the weight as thrust, the present attitude, no torque.
"""
from __future__ import annotations

import threading

import numpy as np

from anfitsmc_ros.core.timebase import NS_PER_S
from anfitsmc_ros.core.types import VehicleState

#: Commands (stamps) waiting for their other half; 64 = 0.26 s at 250 Hz, longer is stale anyway.
PAIRING_WINDOW = 64
NEW, REPEAT, STALE, PREFLIGHT = 'new', 'repeat', 'stale', 'preflight'


class CommandPairer:
    """Pairs the two halves of a controller command by stamp.

    Parameters
    ----------
    needs_attitude : bool
        False in actuator mode: the wrench alone is a command.
    window : int
        Unmatched stamps kept; older ones are dropped (never queued: newest wins).
    """

    def __init__(self, needs_attitude: bool, window: int = PAIRING_WINDOW):
        self.needs_attitude = needs_attitude
        self.window = window
        self._pending: dict[int, list] = {}
        self._lock = threading.Lock()
        self._last_paired_ns: int | None = None
        self.dropped = 0            # halves or commands older than the newest paired one

    def add(self, stamp_ns: int, slot: int, value) -> tuple[list, list] | None:
        """Add a half (slot 0: ``[U1..U4]``, 1: quaternion wxyz); the command once complete.

        Returns ``(inputs, attitude_wxyz)`` when ``stamp_ns`` is complete, else None. A half
        older than the last paired command is dropped and counted: a stale command is never
        sent after a newer one.
        """
        with self._lock:
            if self._last_paired_ns is not None and stamp_ns < self._last_paired_ns:
                self.dropped += 1
                return None
            entry = self._pending.setdefault(stamp_ns, [None, None])
            entry[slot] = value
            inputs, attitude = entry
            if inputs is None or (self.needs_attitude and attitude is None):
                if len(self._pending) > self.window:     # unmatched halves: newest only
                    for old in sorted(self._pending)[:-self.window]:
                        del self._pending[old]
                        self.dropped += 1
                return None
            for old in [s for s in self._pending if s <= stamp_ns]:
                del self._pending[old]
            self._last_paired_ns = stamp_ns
        return list(inputs), list(attitude) if attitude is not None else [1.0, 0.0, 0.0, 0.0]


class LockstepStamps:
    """Lockstep stamps: the autopilot's sim time (us since boot) <-> flight time (ns).

    Parameters
    ----------
    rate_hz : float
        The control rate: flight stamps are whole steps of ``round(1e9 / rate_hz)`` ns.
    """

    def __init__(self, rate_hz: float):
        self.period_ns = int(round(NS_PER_S / float(rate_hz)))
        self.epoch_us: int | None = None        # sim time of flight time 0
        self.last_us: int | None = None
        self.repeats = 0                        # re-sent telemetry (the same stamp again)
        self.stale = 0                          # telemetry older than the last one

    def update(self, stamp_us: int, flying: bool) -> tuple[str, int | None]:
        """Classify a telemetry stamp: ``(kind, flight_ns)``.

        ``kind`` is :data:`NEW` (a step to answer), :data:`REPEAT` (the last one again),
        :data:`STALE` (older) or :data:`PREFLIGHT` (new, but flight time has not started);
        ``flying`` says whether the offboard mode is active (its first new stamp is time 0).
        """
        if self.last_us is not None and stamp_us <= self.last_us:
            if stamp_us == self.last_us:
                self.repeats += 1
                return REPEAT, self.flight_ns(stamp_us)
            self.stale += 1
            return STALE, None
        self.last_us = stamp_us
        if self.epoch_us is None and flying:
            self.epoch_us = stamp_us
        if self.epoch_us is None:
            return PREFLIGHT, None
        return NEW, self.flight_ns(stamp_us)

    def flight_ns(self, stamp_us: int) -> int | None:
        """Flight time (ns, on the control grid) of a sim-time stamp; None before the flight."""
        if self.epoch_us is None:
            return None
        steps = round((stamp_us - self.epoch_us) * 1000 / self.period_ns)
        return steps * self.period_ns

    def stamp_us(self, flight_ns: int) -> int:
        """Return the sim-time stamp (us since boot) a setpoint answering ``flight_ns`` carries."""
        return self.epoch_us + flight_ns // 1000


def preflight_command(state: VehicleState, mass_kg: float, gravity_mps2: float
                      ) -> tuple[float, np.ndarray, np.ndarray]:
    """``(thrust_n, torque_nm, attitude_wxyz)`` streamed before flight: hold what is."""
    return mass_kg * gravity_mps2, np.zeros(3), np.asarray(state.quaternion_wxyz, dtype=float)
