# The paper's helix on the rigid-body model of an X frame: no disturbance, perfect state. The
# controllers read the layout from the vehicle and allocate for the X frame.
name: x_frame
description: X frame rigid body, paper helix, nothing else.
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
vehicle: {rotor_layout: x}
