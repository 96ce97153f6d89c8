# stuck_train.yaml with another seed and wider ranges: a rotor stuck below or above hover,
# earlier and later onsets, mass and inertia off by up to 20 %, motor lag up to 20 ms. For
# judging heading_lead_s, never for choosing it. stuck_heldout_x.yaml is this file on the X frame.
name: stuck_heldout
description: >-
  "+" frame, paper helix, one motor stuck at 310-440 rad/s (hover is about 405) from 2-8 s,
  plant mass and inertia off by up to 20 %, motor lag up to 20 ms. For judging, never for
  choosing.
scenario: ../scenarios/stuck_motor.yaml
samples: 48
seed: 3037
overrides:
  duration_s: 14.0
  phases: [[0.0, 3.0], [3.0, 14.0]]
  plant_vehicle:
    scale: {mass_kg: 1.0, inertia_kgm2: [1.0, 1.0, 1.0]}
  plant: {motor_time_constant_s: 0.0}
success:
  position_error_below_m: 2.0
  from_s: first_disturbance
vary:
  - name: stuck_motor
    unit: motor index, 1..4
    at: motor_faults[0].motor
    distribution: choice
    values: [1, 2, 3, 4]
  - name: stuck_speed_radps
    unit: rad/s (the rotor's speed from the onset on, whatever is commanded)
    at: motor_faults[0].stuck_speed_radps
    distribution: uniform
    low: 310.0
    high: 440.0
  - name: stuck_onset_s
    unit: s
    at: motor_faults[0].start_s
    distribution: uniform
    low: 2.0
    high: 8.0
  - name: mass_scale
    unit: 1 (plant mass / controller's)
    at: plant_vehicle.scale.mass_kg
    distribution: uniform
    low: 0.8
    high: 1.2
  - name: inertia_x_scale
    unit: 1 (plant Ixx / controller's)
    at: plant_vehicle.scale.inertia_kgm2[0]
    distribution: uniform
    low: 0.8
    high: 1.2
  - name: inertia_y_scale
    unit: 1 (plant Iyy / controller's)
    at: plant_vehicle.scale.inertia_kgm2[1]
    distribution: uniform
    low: 0.8
    high: 1.2
  - name: inertia_z_scale
    unit: 1 (plant Izz / controller's)
    at: plant_vehicle.scale.inertia_kgm2[2]
    distribution: uniform
    low: 0.8
    high: 1.2
  - name: motor_time_constant_s
    unit: s (first-order lag of every rotor)
    at: plant.motor_time_constant_s
    distribution: uniform
    low: 0.0
    high: 0.02
