# The paper's scenario with its disturbance and fault sizes and onsets drawn, flown on the
# rigid-body model with a motor losing effectiveness, a plant heavier or lighter than the
# controller believes and a start off the helix. Everything else is paper.yaml's.
name: paper_faults
description: >-
  The paper's helix, disturbances and faults (docs/CONTROL_LAW.md#paper-scenario) with their
  amplitudes and onsets drawn; rigid-body physics with one motor losing up to 20 % from about
  10 s; plant mass and inertia off the controller's by a few per cent; start position drawn.
scenario: ../scenarios/paper.yaml
samples: 200
seed: 1
overrides:
  model: rigid_body
  motor_faults:
    - {start_s: 10.0, motor: 1, effectiveness: 1.0}
  plant_vehicle:
    scale: {mass_kg: 1.0, inertia_kgm2: [1.0, 1.0, 1.0]}
success:                        # the default rule, written out
  position_error_below_m: 1.0
  from_s: first_disturbance
vary:
  # The disturbances from about 5 s: sin(3 pi t) on x, y, z and cos(3 pi t) on the angles.
  - name: disturbance_onset_s
    unit: s
    at:
      - disturbances[0].start_s
      - disturbances[1].start_s
    distribution: uniform
    low: 4.0
    high: 6.0
  - name: disturbance_position_mps2
    unit: m/s^2
    at: disturbances[0].amplitude
    distribution: uniform
    low: 0.5
    high: 1.5
  - name: disturbance_attitude_radps2
    unit: rad/s^2
    at: disturbances[1].amplitude
    distribution: uniform
    low: 0.5
    high: 1.5
  # The faults added at about 10 s (the six terms of paper.yaml from 10 s move together).
  - name: fault_onset_s
    unit: s
    at:
      - disturbances[2].start_s
      - disturbances[3].start_s
      - disturbances[4].start_s
      - disturbances[5].start_s
      - disturbances[6].start_s
      - disturbances[7].start_s
    distribution: uniform
    low: 9.0
    high: 11.0
  - name: fault_position_mps2
    unit: m/s^2
    at: disturbances[2].amplitude
    distribution: uniform
    low: 1.0
    high: 3.0
  - name: fault_position_bias_mps2
    unit: m/s^2
    at: disturbances[4].amplitude
    distribution: normal
    mean: 0.12
    std: 0.05
    low: 0.0
    high: 0.3
  - name: fault_attitude_radps2
    unit: rad/s^2
    at: disturbances[5].amplitude
    distribution: uniform
    low: 1.0
    high: 3.0
  - name: fault_attitude_bias_radps2
    unit: rad/s^2
    at: disturbances[7].amplitude
    distribution: normal
    mean: 0.5
    std: 0.15
    low: 0.0
    high: 1.0
  # One motor loses effectiveness (ANFITSMC with Table 2 holds up to about 8 %).
  - name: failed_motor
    unit: motor index, 1..4
    at: motor_faults[0].motor
    distribution: choice
    values: [1, 2, 3, 4]
  - name: motor_effectiveness
    unit: 1 (share of the healthy thrust and torque)
    at: motor_faults[0].effectiveness
    distribution: uniform
    low: 0.8
    high: 1.0
    fault: decreasing     # the loss grows as the effectiveness falls
  - name: motor_loss_onset_s
    unit: s
    at: motor_faults[0].start_s
    distribution: uniform
    low: 8.0
    high: 12.0
  # The plant against the vehicle the controller believes in.
  - name: mass_scale
    unit: 1 (plant mass / controller's)
    at: plant_vehicle.scale.mass_kg
    distribution: normal
    mean: 1.0
    std: 0.05
    low: 0.85
    high: 1.15
  - name: inertia_x_scale
    unit: 1 (plant Ixx / controller's)
    at: plant_vehicle.scale.inertia_kgm2[0]
    distribution: normal
    mean: 1.0
    std: 0.1
    low: 0.7
    high: 1.3
  - name: inertia_y_scale
    unit: 1 (plant Iyy / controller's)
    at: plant_vehicle.scale.inertia_kgm2[1]
    distribution: normal
    mean: 1.0
    std: 0.1
    low: 0.7
    high: 1.3
  - name: inertia_z_scale
    unit: 1 (plant Izz / controller's)
    at: plant_vehicle.scale.inertia_kgm2[2]
    distribution: normal
    mean: 1.0
    std: 0.1
    low: 0.7
    high: 1.3
  # The start, off the helix's first point (3, 0, 2) m.
  - name: initial_x_m
    unit: m
    at: initial_state.position_m[0]
    distribution: uniform
    low: 2.8
    high: 3.2
  - name: initial_y_m
    unit: m
    at: initial_state.position_m[1]
    distribution: uniform
    low: -0.2
    high: 0.2
  - name: initial_z_m
    unit: m
    at: initial_state.position_m[2]
    distribution: uniform
    low: 1.8
    high: 2.2
