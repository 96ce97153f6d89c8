# A small campaign for the tests: 2.5 s of the helix on the rigid body, every distribution.
name: smoke
description: >-
  The first 2.5 s of the motor-loss scenario with the push, the motor loss, the mass and the
  start position drawn; few samples, so the tests run in seconds.
scenario: ../scenarios/motor_loss.yaml
samples: 6
seed: 7
overrides:
  duration_s: 2.5
  phases: [[0.0, 1.0], [1.0, 2.5]]
  initial_state: {position_m: [3.0, 0.0, 2.0], euler_rad: [0.0, 0.0, 0.0]}
  disturbances:
    - {start_s: 1.0, axes: [x], kind: constant, amplitude: 0.5}
  motor_faults:
    - {start_s: 1.0, motor: 1, effectiveness: 0.8}
  plant_vehicle:
    scale: {mass_kg: 1.0}
success:
  position_error_below_m: 0.4
  from_s: first_disturbance
vary:
  - name: push_onset_s
    unit: s
    at: disturbances[0].start_s
    distribution: uniform
    low: 0.8
    high: 1.6
  - name: push_mps2
    unit: m/s^2
    at: disturbances[0].amplitude
    distribution: uniform
    low: 0.0
    high: 2.0
  - name: motor_loss_onset_s
    unit: s
    at: motor_faults[0].start_s
    distribution: uniform
    low: 0.6
    high: 1.4
  - name: failed_motor
    unit: motor index, 1..4
    at: motor_faults[0].motor
    distribution: choice
    values: [1, 2, 3, 4]
    weights: [2.0, 1.0, 1.0, 1.0]
  - name: motor_effectiveness
    unit: 1 (share of the healthy thrust and torque)
    at: motor_faults[0].effectiveness
    distribution: uniform
    low: 0.5
    high: 1.0
    fault: decreasing     # the loss grows as the effectiveness falls
  - name: mass_scale
    unit: 1 (plant mass / controller's)
    at: plant_vehicle.scale.mass_kg
    distribution: normal
    mean: 1.0
    std: 0.05
    low: 0.9
    high: 1.1
  - name: initial_x_m
    unit: m
    at: initial_state.position_m[0]
    distribution: uniform
    low: 2.8
    high: 3.2
  - name: initial_yaw_rad
    unit: rad
    at: initial_state.euler_rad[2]
    distribution: fixed
    value: 0.0
