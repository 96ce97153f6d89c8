# The paper's helix on the rigid-body model; motor 1 (front) loses 30 % effectiveness at 5 s.
# Nothing in the controllers' model knows about motors: the loss shows up as a thrust deficit and
# a pitch torque the controller must reject.
name: motor_loss
description: Paper helix, rigid-body physics, motor 1 at 70 % thrust and torque from 5 s on.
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
motor_faults:
  - {start_s: 5.0, motor: 1, effectiveness: 0.7}
phases: [[0.0, 5.0], [5.0, 10.0], [10.0, 20.0]]
