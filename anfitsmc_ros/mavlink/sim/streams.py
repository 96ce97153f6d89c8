# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""What the simulated vehicle streams and when: default rates per firmware, message intervals.

The firmwares' default rates and stream groups: docs/HARDWARE.md, section 7. The schedule runs
on the time it is given (``now_s``), never on a clock of its own.
"""
from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.sim.config import TELEMETRY_IDS

#: Each firmware's default rate (Hz) of every message the vehicle streams; absent = 0 (off).
DEFAULT_RATES_HZ = {
    modes.PX4: {'SYS_STATUS': 5.0, 'EXTENDED_SYS_STATE': 5.0, 'HOME_POSITION': 0.5,
                'BATTERY_STATUS': 0.5, 'GLOBAL_POSITION_INT': 50.0, 'LOCAL_POSITION_NED': 30.0,
                'ODOMETRY': 30.0, 'ATTITUDE': 100.0, 'ATTITUDE_QUATERNION': 50.0},
    modes.ARDUPILOT: {},
}
#: ArduPilot's stream groups (REQUEST_DATA_STREAM.req_stream_id) -> the messages modelled in each.
ARDUPILOT_DATA_STREAMS = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ('SYS_STATUS', 'GPS_RAW_INT'),
    mavlink.MAV_DATA_STREAM_POSITION: ('GLOBAL_POSITION_INT', 'LOCAL_POSITION_NED'),
    mavlink.MAV_DATA_STREAM_EXTRA1: ('ATTITUDE',),
    mavlink.MAV_DATA_STREAM_EXTRA2: ('VFR_HUD',),
    mavlink.MAV_DATA_STREAM_EXTRA3: ('BATTERY_STATUS', 'EKF_STATUS_REPORT'),
}
ARDUPILOT_DATA_STREAMS[mavlink.MAV_DATA_STREAM_ALL] = tuple(
    name for names in ARDUPILOT_DATA_STREAMS.values() for name in names)
#: MESSAGE_INTERVAL.interval_us is an int32: a longer interval could not be reported back.
INTERVAL_US_LIMIT = 2 ** 31
#: Slack (s) when a step lands on a due time up to float rounding (k * dt vs j * interval).
DUE_SLACK_S = 1e-9


class StreamSchedule:
    """Message intervals of one link and the messages due at a time.

    Parameters
    ----------
    profile : str
        ``px4`` or ``ardupilot``: whose defaults apply.
    overrides_hz : iterable of (str, float)
        (message name, Hz) pairs that replace the defaults (0 = off).
    """

    def __init__(self, profile: str, overrides_hz=()):
        rates = {**DEFAULT_RATES_HZ[profile], **dict(overrides_hz)}
        #: message id -> default interval (s), 0 = off; what an interval of 0 restores
        self.default_s = {mid: _interval_s(rates.get(name, 0.0))
                          for name, mid in TELEMETRY_IDS.items()}
        #: message id -> interval now (s), 0 = off
        self.intervals_s = dict(self.default_s)
        self._next_due: dict[int, float | None] = {mid: None for mid in self.intervals_s}

    def set_interval(self, msg_id: int, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 off, 0 the default, > 0 that interval (us).

        Returns the MAV_RESULT: DENIED for a message this vehicle does not stream, or for an
        interval the command does not define (below -1, not finite) or MESSAGE_INTERVAL could
        not report (its ``interval_us`` is an int32).
        """
        if msg_id not in self.intervals_s:
            return mavlink.MAV_RESULT_DENIED
        if interval_us == -1:
            self.intervals_s[msg_id] = 0.0
        elif interval_us == 0:
            self.intervals_s[msg_id] = self.default_s[msg_id]
        elif 0 < interval_us < INTERVAL_US_LIMIT:     # NaN compares False: refused below
            self.intervals_s[msg_id] = float(interval_us) * 1e-6
        else:
            return mavlink.MAV_RESULT_DENIED
        self._next_due[msg_id] = None  # the new rate starts now
        return mavlink.MAV_RESULT_ACCEPTED

    def interval_us(self, msg_id: int) -> int:
        """MESSAGE_INTERVAL.interval_us of a message: -1 off, else the interval (us)."""
        interval_s = self.intervals_s.get(msg_id, 0.0)
        return -1 if interval_s <= 0.0 else int(round(interval_s * 1e6))

    def request_data_stream(self, stream_id: int, rate_hz: float, start: bool) -> None:
        """ArduPilot's REQUEST_DATA_STREAM: a whole group at ``rate_hz`` (stop: off)."""
        names = ARDUPILOT_DATA_STREAMS.get(int(stream_id), ())
        interval_s = _interval_s(rate_hz) if start else 0.0
        for name in names:
            mid = TELEMETRY_IDS[name]
            self.intervals_s[mid] = interval_s
            self._next_due[mid] = None

    def due(self, now_s: float) -> list[int]:
        """Return the message ids due at ``now_s`` (each at most once), in TELEMETRY_IDS order.

        A message is sent at its first call, then every interval after; a link that fell more
        than an interval behind restarts from ``now_s`` instead of sending a burst.
        """
        out = []
        for mid, interval_s in self.intervals_s.items():
            if interval_s <= 0.0:
                continue
            next_s = self._next_due[mid]
            if next_s is None or now_s - next_s >= interval_s:
                next_s = now_s
            if now_s + DUE_SLACK_S >= next_s:
                out.append(mid)
                self._next_due[mid] = next_s + interval_s
        return out


def _interval_s(rate_hz: float) -> float:
    rate_hz = float(rate_hz)
    return 1.0 / rate_hz if rate_hz > 0.0 else 0.0
