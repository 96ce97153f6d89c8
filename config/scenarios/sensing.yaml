# The paper's helix on the "+" rigid body seen through a flight stack's odometry: 100 Hz (the
# control rate: the controller answers each odometry), 10 ms late, EKF-size noise (defaults).
name: sensing
description: Plus-frame rigid body, paper helix, 100 Hz odometry, 10 ms delay, default EKF-size noise.
duration_s: 20.0
physics_dt_s: 0.001
control_rate_hz: 100.0
model: rigid_body
initial_state:
  position_m: [3.0, 0.0, 2.0]
reference:
  type: helix
  radius_m: 3.0
  angular_rate_radps: 1.0
  start_altitude_m: 2.0
  climb_rate_mps: 0.5
  yaw_rad: 0.5
phases: [[0.0, 5.0], [5.0, 10.0], [10.0, 20.0]]
sensing: {delay_s: 0.01, seed: 1}
