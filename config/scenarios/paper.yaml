# The paper's simulation scenario (docs/CONTROL_LAW.md#paper-scenario).
name: paper
description: >-
  Helix x = 3 cos t, y = 3 sin t, z = 2 + 0.5 t, yaw 0.5 rad for 20 s on the paper's model.
  Lumped disturbances from 5 s, more from 10 s, written term by term as the paper states them.
duration_s: 20.0
physics_dt_s: 0.001          # RK4 at 1 kHz
control_rate_hz: 250.0       # 100 .. 1000 Hz must all stay stable
model: paper
initial_state:               # not in the paper: at rest at the helix start, all angles zero
  position_m: [3.0, 0.0, 2.0]
  velocity_mps: [0.0, 0.0, 0.0]
  euler_rad: [0.0, 0.0, 0.0]
  body_rates_radps: [0.0, 0.0, 0.0]
reference:
  type: helix
  radius_m: 3.0
  angular_rate_radps: 1.0
  start_altitude_m: 2.0
  climb_rate_mps: 0.5
  yaw_rad: 0.5
# Lumped accelerations (m/s^2 on x, y, z; rad/s^2 on roll, pitch, yaw); sin(3 pi t) = 1.5 Hz.
disturbances:
  # From 5 s: sin(3 pi t) on each position channel, cos(3 pi t) on each attitude channel.
  - {start_s: 5.0, axes: [x, y, z], kind: sin, amplitude: 1.0, frequency_hz: 1.5}
  - {start_s: 5.0, axes: [roll, pitch, yaw], kind: cos, amplitude: 1.0, frequency_hz: 1.5}
  # From 10 s, added: 2 sin(3 pi t) + sin(3 pi t) + 0.12 on position ...
  - {start_s: 10.0, axes: [x, y, z], kind: sin, amplitude: 2.0, frequency_hz: 1.5}
  - {start_s: 10.0, axes: [x, y, z], kind: sin, amplitude: 1.0, frequency_hz: 1.5}
  - {start_s: 10.0, axes: [x, y, z], kind: constant, amplitude: 0.12}
  # ... and 2 sin(3 pi t) + cos(3 pi t) + 0.5 on attitude.
  - {start_s: 10.0, axes: [roll, pitch, yaw], kind: sin, amplitude: 2.0, frequency_hz: 1.5}
  - {start_s: 10.0, axes: [roll, pitch, yaw], kind: cos, amplitude: 1.0, frequency_hz: 1.5}
  - {start_s: 10.0, axes: [roll, pitch, yaw], kind: constant, amplitude: 0.5}
actuator_faults: []
phases: [[0.0, 5.0], [5.0, 10.0], [10.0, 20.0]]
