"""ROS-free core: models, controllers, references, scenarios, metrics. Imports no rclpy."""
