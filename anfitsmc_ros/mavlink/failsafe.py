"""The companion's failsafes, checked by the link thread at every tick.

- No autopilot heartbeat for ``heartbeat_timeout_s``: report, stop streaming (the stream resumes
  with the next heartbeat).
- Setpoints older than ``setpoint_timeout_s`` while the offboard mode is wanted or active: stop
  forwarding (latched until the mode is requested again) and ask for LAND (or hold). Stale
  setpoints while nothing flies on them are only a pause of the stream.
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
    """Latch the failsafe and ask for the failsafe action when the setpoints went stale."""
    cfg = link.config
    if link.last_setpoint_s is None or link.stream_start_s is None:
        return
    age_s = now_s - link.last_setpoint_s
    if age_s <= cfg.setpoint_timeout_s:
        return
    link.stream_start_s = None
    if not (link.offboard.active or link.offboard.wanted):
        return                      # nothing flies on our setpoints: just a pause
    link.failsafe = True
    link.counters['failsafes'] += 1
    was_wanted = link.offboard.wanted
    link.last_error = (f'setpoints stale ({age_s:.2f} s > {cfg.setpoint_timeout_s} s): '
                       f'forwarding stopped, {cfg.failsafe_action} requested')
    link.report('error', link.last_error)
    if cfg.failsafe_action == 'land':
        link.land()
    else:
        link.hold()
    if was_wanted:
        link.offboard.give_up('stream stopped before the mode was accepted', level='')
