"""Thin rclpy nodes: each translates messages to and from the ROS-free core (``anfitsmc_ros.core``)."""
