# What a real quadcopter has, together: X frame, 20 ms rotor-speed lag, rotor and body drag,
# 100 Hz odometry (hence 100 Hz control) 10 ms late with EKF-size noise. No disturbance.
name: realistic
description: X frame, 20 ms motor lag, drag, 100 Hz odometry with 10 ms delay and EKF-size noise.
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
vehicle: {rotor_layout: x}
plant: {motor_time_constant_s: 0.02, rotor_drag_n_s_per_m: 0.6,
        body_drag_quadratic_n_s2_per_m2: 0.03}
sensing: {delay_s: 0.01, seed: 1}
