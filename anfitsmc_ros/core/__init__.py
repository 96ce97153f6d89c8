# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""ROS-free core: models, controllers, references, scenarios, metrics. Imports no rclpy."""
