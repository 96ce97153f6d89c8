# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""MAVLink side of the package; pymavlink only, no rclpy.

Frames, setpoints, telemetry, the link state machine and a simulated vehicle.

MAVLink 2 is required (signing, ODOMETRY): pymavlink picks its wire version from the
``MAVLINK20`` environment variable when a dialect is loaded, so it is set here, before any module
of this package imports ``pymavlink.mavutil``.
"""
import os

os.environ.setdefault('MAVLINK20', '1')
