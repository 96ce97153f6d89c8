# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The companion's failsafes, checked by the link thread at every tick.

- No autopilot heartbeat for ``heartbeat_timeout_s``: report, stop streaming (the stream resumes
  with the next heartbeat).
- Setpoints older than ``setpoint_timeout_s`` while the bridge holds control (the autopilot
  accepted our OFFBOARD / GUIDED request and has not left the mode since): stop forwarding
  (latched until the mode is requested again) and ask for LAND (or hold).
- Stale setpoints before that are a stall of the stream, not a failsafe: the stream stops (a
  wanted mode is asked for only after a new stream has run ``stream_before_mode_s``), the stall
  is reported and counted (``stream_stalls``), and nothing is commanded. The autopilot is then
  still in the pilot's mode (POSCTL, LOITER): a LAND there would land a vehicle flown by hand.
"""
from __future__ import annotations

from typing import Any

#: The link the checks act on (:class:`~anfitsmc_ros.mavlink.link.MavlinkLink`): typed loosely
#: because link.py imports this module, and an import back would close a circle.
MavlinkLink = Any


def check_heartbeat(link: MavlinkLink, now_s: float) -> None:
    """Declare the link lost after ``heartbeat_timeout_s`` without an autopilot heartbeat."""
    if link.last_heartbeat_s is None or link.link_lost:
        return
    silence_s = now_s - link.last_heartbeat_s
    if silence_s <= link.config.heartbeat_timeout_s:
        return
    link.link_lost = True
    link.offboard.active = False
    link.stream_start_s = None
    link.counters['heartbeat_losses'] += 1
    link.last_error = (f'autopilot heartbeat lost ({silence_s:.1f} s without one): '
                       'streaming stopped')
    link.report('error', link.last_error)


def check_setpoints(link: MavlinkLink, now_s: float) -> None:
    """On stale setpoints: the failsafe action while we hold control, else stop the stream."""
    cfg = link.config
    if link.last_setpoint_s is None or link.failsafe:
        return
    age_s = now_s - link.last_setpoint_s
    if age_s <= cfg.setpoint_timeout_s:
        return
    if not link.offboard.active:
        if link.stream_start_s is not None:
            link.stream_start_s = None
            link.counters['stream_stalls'] += 1
            waiting = ('; the mode is asked for once a new stream has run'
                       if link.offboard.wanted else '')
            link.report('warn', f'setpoint stream stalled ({age_s:.2f} s > '
                        f'{cfg.setpoint_timeout_s} s) before the bridge holds control: stream '
                        f'stopped, nothing commanded{waiting}')
        return
    link.stream_start_s = None
    link.failsafe = True
    link.counters['failsafes'] += 1
    link.last_error = (f'setpoints stale ({age_s:.2f} s > {cfg.setpoint_timeout_s} s): '
                       f'forwarding stopped, {cfg.failsafe_action} requested')
    link.report('error', link.last_error)
    if cfg.failsafe_action == 'land':
        link.land()
    else:
        link.hold()
