# The paper's helix on the "+" rigid body whose rotor speeds lag their commands by 20 ms.
name: motor_lag
description: Plus-frame rigid body, paper helix, first-order rotor-speed lag of 20 ms.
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
plant: {motor_time_constant_s: 0.02}
