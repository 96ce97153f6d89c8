# Hold a point on the paper's model: take-off transient from 1 m below, then a steady wind-like push.
name: hover
description: Start at rest 1 m below the setpoint (0, 0, 2), yaw 0; a constant 0.5 m/s^2 push on x from 5 s.
duration_s: 10.0
physics_dt_s: 0.001
control_rate_hz: 250.0
model: paper
initial_state:
  position_m: [0.0, 0.0, 1.0]
reference:
  type: hover
  position_m: [0.0, 0.0, 2.0]
  yaw_rad: 0.0
disturbances:
  - {start_s: 5.0, axes: [x], kind: constant, amplitude: 0.5}
phases: [[0.0, 5.0], [5.0, 10.0]]
