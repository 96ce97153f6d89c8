# The paper's helix on the "+" rigid body; motor 3 (back) sticks at 350 rad/s (its hover
# speed is about 405 rad/s) from 5 s on.
name: stuck_motor
description: Plus-frame rigid body, paper helix, motor 3 stuck at 350 rad/s from 5 s.
duration_s: 20.0
physics_dt_s: 0.001
control_rate_hz: 250.0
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
motor_faults:
  - {start_s: 5.0, motor: 3, stuck_speed_radps: 350.0}
