# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Flight orchestration for ``fly``.

Child processes, their command lines and events, progress, results, the simulated flight
(``simulated_flight.fly_one``) and the MAVLink flight (``mavlink_flight.fly_mavlink``). Imports
only ``core``, ``bag`` and pymavlink-level constants of ``mavlink``; never ``nodes`` (the
children are separate processes).
"""
