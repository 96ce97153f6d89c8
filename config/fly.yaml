# Node settings fly passes to every simulated flight (besides vehicle.yaml and controller.yaml).
# One file, several nodes: each node reads its own section.
/**/controller:
  ros__parameters:
    odom_timeout_s: 0.5              # stop commanding after this long without valid odometry (s)
    odom_future_tolerance_s: 0.5     # reject odometry stamped further ahead of the node clock (s)
    quaternion_norm_tolerance: 1.0e-3  # reject odometry whose |q| differs more from 1 (-)
    diagnostics_period_s: 1.0        # /diagnostics period (s, steady clock)
