# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""COMMAND_LONG with acknowledgement: send, wait for COMMAND_ACK, re-send, give up.

The retries, the queue per command id and which ACK answers a command: docs/HARDWARE.md,
section 5.
"""
from __future__ import annotations

import threading
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.mavlink import modes


class CommandRequest:
    """One COMMAND_LONG in flight: wait on :meth:`wait`, then read ``result`` / ``text``."""

    def __init__(self, command: int, params: tuple, label: str):
        self.command = command
        self.params = params
        self.label = label
        self.confirmation = 0
        self.deadline_s = 0.0
        self.result: int | None = None      # MAV_RESULT, or None while pending / on timeout
        self.text = ''
        self.done = threading.Event()
        self.on_done: Callable[['CommandRequest'], None] | None = None

    @property
    def accepted(self) -> bool:
        """True when the autopilot answered MAV_RESULT_ACCEPTED."""
        return self.result == mavlink.MAV_RESULT_ACCEPTED

    def wait(self, timeout_s: float | None = None) -> bool:
        """Block until answered or given up; True when accepted."""
        self.done.wait(timeout_s)
        return self.accepted


class CommandEngine:
    """The commands in flight to one autopilot, their retries and their answers.

    Not thread-safe on its own: the link calls every method under its lock.

    Parameters
    ----------
    send : callable
        ``send(request)`` writes the request's COMMAND_LONG (with its current confirmation).
    clock : callable
        Monotonic seconds.
    timeout_s : float
        How long to wait for a COMMAND_ACK before re-sending.
    retries : int
        Re-sends before giving up.
    counters : dict
        The link's counters: ``commands_sent``, ``commands_refused``, ``commands_timed_out``,
        ``acks_ignored``.
    on_problem : callable
        ``on_problem(text)`` for a refusal or a command given up.
    """

    def __init__(self, send: Callable[[CommandRequest], None], clock: Callable[[], float],
                 timeout_s: float, retries: int, counters: dict[str, int],
                 on_problem: Callable[[str], None]):
        self._send = send
        self._clock = clock
        self._timeout_s = timeout_s
        self._retries = retries
        self._counters = counters
        self._on_problem = on_problem
        self._pending: dict[int, CommandRequest] = {}
        self._queued: list[CommandRequest] = []

    def submit(self, command: int, params: tuple, label: str | None = None,
               on_done: Callable[[CommandRequest], None] | None = None) -> CommandRequest:
        """Send a COMMAND_LONG (params 1..7, the rest 0) now, or queue it behind its id."""
        params = tuple(float(p) for p in params) + (0.0,) * (7 - len(params))
        request = CommandRequest(command, params, label or modes.command_name(command))
        request.on_done = on_done
        if command in self._pending:
            self._queued.append(request)
        else:
            self._transmit(request)
        return request

    def handle_ack(self, msg, own_ids: tuple[int, int]) -> None:
        """Answer the pending request a COMMAND_ACK names, if the ACK is addressed to us.

        ``own_ids`` is our (system, component); an ACK for anyone else, or for no request in
        flight, is counted in ``acks_ignored``. The caller checks that the autopilot sent it.
        """
        target = (getattr(msg, 'target_system', 0), getattr(msg, 'target_component', 0))
        request = self._pending.get(msg.command)
        if request is None or target not in (own_ids, (0, 0)):
            self._counters['acks_ignored'] += 1
            return
        if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
            request.deadline_s = self._clock() + self._timeout_s
            return
        del self._pending[msg.command]
        request.result = msg.result
        if request.accepted:
            request.text = f'{request.label}: accepted'
        else:
            self._counters['commands_refused'] += 1
            request.text = f'{request.label} refused: {modes.result_name(msg.result)}'
            self._on_problem(request.text)
        self._finish(request)

    def retry(self, now_s: float) -> None:
        """Re-send each request whose ACK is overdue; give up after the last retry."""
        for request in list(self._pending.values()):
            if now_s < request.deadline_s:
                continue
            if request.confirmation < self._retries:
                request.confirmation += 1
                request.deadline_s = now_s + self._timeout_s
                self._send(request)
                self._counters['commands_sent'] += 1
            else:
                del self._pending[request.command]
                self._counters['commands_timed_out'] += 1
                request.text = (f'{request.label}: no COMMAND_ACK after '
                                f'{request.confirmation + 1} attempts')
                self._on_problem(request.text)
                self._finish(request)

    def _transmit(self, request: CommandRequest) -> None:
        self._pending[request.command] = request
        request.deadline_s = self._clock() + self._timeout_s
        self._send(request)
        self._counters['commands_sent'] += 1

    def _finish(self, request: CommandRequest) -> None:
        request.done.set()
        if request.on_done is not None:
            request.on_done(request)
        for queued in list(self._queued):
            if queued.command not in self._pending:
                self._queued.remove(queued)
                self._transmit(queued)
