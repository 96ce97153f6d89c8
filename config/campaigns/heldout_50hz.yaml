# heldout.yaml at 50 Hz odometry and control, as a slow MAVLink hop gives it: the laws are
# judged at that rate here, and so was a 50 Hz retune, not shipped since it kept fewer vehicles
# than the shipped gains (docs/CONTROLLERS.md, "Control rate: 50 and 100 Hz").
# The delay is drawn in whole 20 ms periods (0 or 20 ms); everything else is heldout.yaml's.
# The held-out campaign of the tuner (python -m anfitsmc_ros.campaign.tune): train.yaml's
# structure with another seed and wider ranges, so the tuned gains are judged on cases they were
# not chosen on, some beyond what they saw (a larger loss of a motor, heavier and lighter
# plants, stronger pushes, earlier and later onsets). The structure is kept identical to
# train.yaml so that both change together.
#
# The goals of the shipped gains are measured here: up to 50 % loss of one motor, mass and
# inertia off by up to 30 %, motor lag up to 30 ms, odometry delay up to 20 ms (with EKF-size
# noise). heldout_x.yaml is this file on the X frame.
name: heldout_50hz
description: >-
  train.yaml with wider ranges and another seed: push 0.25-2 m/s^2 and torque bias up to
  1.5 rad/s^2 from 1.5-3.5 s, one motor at 50-100 % from 2-5 s, plant mass and inertia off by
  up to 30 %, motor lag up to 30 ms, rotor drag up to 0.9 N*s/m, odometry delay up to 20 ms, start
  within 0.3 m. For
  judging tuned gains, never for tuning.
scenario: ../scenarios/motor_loss.yaml
samples: 32
seed: 2027
overrides:
  duration_s: 8.0
  control_rate_hz: 50.0
  phases: [[0.0, 2.5], [2.5, 8.0]]
  initial_state: {position_m: [3.0, 0.0, 2.0], euler_rad: [0.0, 0.0, 0.0]}
  disturbances:
    - {start_s: 2.5, axes: [x, y, z], kind: sin, amplitude: 1.0, frequency_hz: 1.5}
    - {start_s: 2.5, axes: [roll, pitch, yaw], kind: constant, amplitude: 0.5}
  motor_faults:
    - {start_s: 3.0, motor: 1, effectiveness: 1.0}
  plant_vehicle:
    scale: {mass_kg: 1.0, inertia_kgm2: [1.0, 1.0, 1.0]}
  plant: {motor_time_constant_s: 0.0, rotor_drag_n_s_per_m: 0.0}
  sensing: {delay_s: 0.0, seed: 0}
success:
  position_error_below_m: 1.0
  from_s: first_disturbance
vary:
  - name: disturbance_onset_s
    unit: s
    at:
      - disturbances[0].start_s
      - disturbances[1].start_s
    distribution: uniform
    low: 1.5
    high: 3.5
  - name: push_mps2
    unit: m/s^2
    at: disturbances[0].amplitude
    distribution: uniform
    low: 0.25
    high: 2.0
  - name: torque_bias_radps2
    unit: rad/s^2
    at: disturbances[1].amplitude
    distribution: uniform
    low: 0.0
    high: 1.5
  - name: failed_motor
    unit: motor index, 1..4
    at: motor_faults[0].motor
    distribution: choice
    values: [1, 2, 3, 4]
  - name: motor_effectiveness
    unit: 1 (share of the healthy thrust and torque)
    at: motor_faults[0].effectiveness
    distribution: uniform
    low: 0.5
    high: 1.0
    fault: decreasing     # the loss grows as the effectiveness falls
  - name: motor_loss_onset_s
    unit: s
    at: motor_faults[0].start_s
    distribution: uniform
    low: 2.0
    high: 5.0
  - name: mass_scale
    unit: 1 (plant mass / controller's)
    at: plant_vehicle.scale.mass_kg
    distribution: uniform
    low: 0.7
    high: 1.3
  - name: inertia_x_scale
    unit: 1 (plant Ixx / controller's)
    at: plant_vehicle.scale.inertia_kgm2[0]
    distribution: uniform
    low: 0.7
    high: 1.3
  - name: inertia_y_scale
    unit: 1 (plant Iyy / controller's)
    at: plant_vehicle.scale.inertia_kgm2[1]
    distribution: uniform
    low: 0.7
    high: 1.3
  - name: inertia_z_scale
    unit: 1 (plant Izz / controller's)
    at: plant_vehicle.scale.inertia_kgm2[2]
    distribution: uniform
    low: 0.7
    high: 1.3
  - name: initial_x_m
    unit: m
    at: initial_state.position_m[0]
    distribution: uniform
    low: 2.7
    high: 3.3
  - name: initial_z_m
    unit: m
    at: initial_state.position_m[2]
    distribution: uniform
    low: 1.7
    high: 2.3
  - name: motor_time_constant_s
    unit: s (first-order lag of every rotor)
    at: plant.motor_time_constant_s
    distribution: uniform
    low: 0.0
    high: 0.03
    fault: increasing
  - name: rotor_drag_n_s_per_m
    unit: N*s/m (the controller knows none)
    at: plant.rotor_drag_n_s_per_m
    distribution: uniform
    low: 0.0
    high: 0.9
  - name: odometry_delay_s
    unit: s (whole control periods at 50 Hz; the controller is told it and predicts over it)
    at:
      - sensing.delay_s
      - controller.allocation.odometry_delay_s
    distribution: choice
    values: [0.0, 0.02]
    fault: increasing
  - name: believed_motor_time_constant_s
    unit: s (the lag the controller's prediction believes the motors have; the middle of
      train.yaml's 0-25 ms, since the controller does not know the drawn one)
    at: controller.allocation.motor_time_constant_s
    distribution: fixed
    value: 0.0125
  - name: noise_seed
    unit: 1 (seed of the EKF-size odometry noise)
    at: sensing.seed
    distribution: integer
    low: 1000
    high: 1999
