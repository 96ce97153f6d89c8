# The paper's helix on the "+" rigid body with rotor drag and quadratic body drag, which the
# controllers' model (linear drag of 0.01 N*s/m) does not know.
name: drag
description: Plus-frame rigid body, paper helix, rotor drag 0.6 N*s/m and body drag 0.03 N*s^2/m^2.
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
plant: {rotor_drag_n_s_per_m: 0.6, body_drag_quadratic_n_s2_per_m2: 0.03}
