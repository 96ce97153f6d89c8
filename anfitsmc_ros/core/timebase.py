# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Integer-nanosecond control time, so ROS stamps and the batch simulator agree bit for bit."""
from __future__ import annotations

NS_PER_S = 1_000_000_000


def control_period_ns(control_rate_hz: float) -> int:
    """Return the control period in whole nanoseconds (250 Hz -> 4_000_000)."""
    if not control_rate_hz > 0:
        raise ValueError(f'control rate must be > 0 Hz, got {control_rate_hz}')
    return int(round(NS_PER_S / control_rate_hz))


def step_time_ns(step: int, period_ns: int) -> int:
    """Time of control step ``step``."""
    return step * period_ns


def ns_to_s(t_ns: int) -> float:
    """Nanoseconds to float seconds, the one conversion every part uses."""
    return t_ns / NS_PER_S


def stamp_to_ns(sec: int, nanosec: int) -> int:
    """Convert a builtin_interfaces/Time (sec, nanosec) to integer nanoseconds."""
    return int(sec) * NS_PER_S + int(nanosec)


def ns_to_stamp(t_ns: int) -> tuple[int, int]:
    """Integer nanoseconds as (sec, nanosec) for builtin_interfaces/Time."""
    return divmod(int(t_ns), NS_PER_S)


def control_step_s(t_ns: int, last_ns: int | None, period_ns: int) -> float | None:
    """Time step (s) a controller integrates over from stamp ``last_ns`` to stamp ``t_ns``.

    None (the nominal period, ``ControllerBase.update``'s default) when there is no previous
    stamp or the stamps are exactly one period apart, so a nominal flight integrates with the
    very float the controller was built with and stays bit for bit the batch simulator's.
    Otherwise the stamp difference, converted once.
    """
    if last_ns is None or t_ns - last_ns == period_ns:
        return None
    return ns_to_s(t_ns - last_ns)
