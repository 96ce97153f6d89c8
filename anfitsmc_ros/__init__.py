# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""anfitsmc_ros: ANFITSMC quadcopter control for ROS 2 Jazzy.

``anfitsmc_ros.core`` is ROS-free (numpy and the standard library); ``anfitsmc_ros.nodes`` holds
the thin rclpy translators; ``anfitsmc_ros.mavlink`` the pymavlink side (no rclpy).
"""
__version__ = '0.1.0'
