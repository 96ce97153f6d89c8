# The training campaign of the tuner (python -m anfitsmc_ros.campaign.tune, docs/CONTROLLERS.md
# "Robust tuning"): 8 s of the paper's helix on the rigid body with a disturbance, a torque bias
# and a motor losing effectiveness, on a plant whose mass and inertia differ from the
# controller's. The held-out campaign (heldout.yaml) has the same structure, other seeds and
# wider ranges. Every candidate of the tuner flies samples 0 .. N-1 of this file: the same
# drawn cases (common random numbers).
#
# Adding a quantity the core learns later (X frame, motor lag, drag, sensing delay or noise) is
# one `vary:` entry here and in heldout.yaml, with `at:` its scenario path (a
# `plant_vehicle.scale.<field>` factor, or the new scenario key). A path must exist in the base
# scenario, so a key the base scenario does not have yet also needs its nominal value in
# `overrides:` (as `plant_vehicle.scale` below holds mass and inertia at 1.0).
name: train
description: >-
  8 s of the paper helix on the rigid body: a sinusoidal push and a torque bias from about
  2.5 s, one motor at 75-100 % from about 3 s, plant mass and inertia off the controller's by
  up to 10 and 20 %, start within 0.2 m of the helix. For tuning, not for judging.
scenario: ../scenarios/motor_loss.yaml
samples: 16
seed: 11
overrides:
  duration_s: 8.0
  phases: [[0.0, 2.5], [2.5, 8.0]]
  initial_state: {position_m: [3.0, 0.0, 2.0], euler_rad: [0.0, 0.0, 0.0]}
  disturbances:
    - {start_s: 2.5, axes: [x, y, z], kind: sin, amplitude: 1.0, frequency_hz: 1.5}
    - {start_s: 2.5, axes: [roll, pitch, yaw], kind: constant, amplitude: 0.5}
  motor_faults:
    - {start_s: 3.0, motor: 1, effectiveness: 1.0}
  plant_vehicle:
    scale: {mass_kg: 1.0, inertia_kgm2: [1.0, 1.0, 1.0]}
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
    low: 2.0
    high: 3.0
  - name: push_mps2
    unit: m/s^2
    at: disturbances[0].amplitude
    distribution: uniform
    low: 0.5
    high: 1.5
  - name: torque_bias_radps2
    unit: rad/s^2
    at: disturbances[1].amplitude
    distribution: uniform
    low: 0.0
    high: 1.0
  - name: failed_motor
    unit: motor index, 1..4
    at: motor_faults[0].motor
    distribution: choice
    values: [1, 2, 3, 4]
  - name: motor_effectiveness
    unit: 1 (share of the healthy thrust and torque)
    at: motor_faults[0].effectiveness
    distribution: uniform
    low: 0.75
    high: 1.0
    fault: decreasing     # the loss grows as the effectiveness falls
  - name: motor_loss_onset_s
    unit: s
    at: motor_faults[0].start_s
    distribution: uniform
    low: 2.5
    high: 4.0
  - name: mass_scale
    unit: 1 (plant mass / controller's)
    at: plant_vehicle.scale.mass_kg
    distribution: uniform
    low: 0.9
    high: 1.1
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
  - name: initial_x_m
    unit: m
    at: initial_state.position_m[0]
    distribution: uniform
    low: 2.8
    high: 3.2
  - name: initial_z_m
    unit: m
    at: initial_state.position_m[2]
    distribution: uniform
    low: 1.8
    high: 2.2
