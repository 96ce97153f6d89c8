# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""A simulated vehicle behind a MAVLink endpoint: the rigid-body plant with its own autopilot.

The profiles' rules (modes, arming, failsafes, telemetry, signing): docs/HARDWARE.md, section 7.
Modules: :mod:`.config`, :mod:`.vehicle` (connection, failsafe, the period), :mod:`.commanding`
(setpoints, commands, arming, modes), :mod:`.control` (the loops), :mod:`.mixing`,
:mod:`.telemetry`; the command line is :mod:`anfitsmc_ros.mavlink.vehicle_sim`.
"""
from anfitsmc_ros.mavlink.sim.config import TELEMETRY_IDS, SimConfig
from anfitsmc_ros.mavlink.sim.vehicle import VehicleSim

__all__ = ['SimConfig', 'VehicleSim', 'TELEMETRY_IDS']
