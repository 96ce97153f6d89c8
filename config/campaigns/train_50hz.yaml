# train.yaml at 50 Hz odometry and control, as a slow MAVLink hop gives it. A retune of every law
# at that rate was trained here and not shipped: it kept fewer held-out vehicles than the
# shipped gains (docs/CONTROLLERS.md, "Control rate: 50 and 100 Hz").
# The delay is drawn in whole 20 ms periods (0 or 20 ms); everything else is train.yaml's.
# The training campaign of the tuner (python -m anfitsmc_ros.campaign.tune, docs/CONTROLLERS.md
# "Robust tuning"): 8 s of the paper's helix on the rigid body with a disturbance, a torque bias
# and a motor losing effectiveness, on a plant whose mass and inertia differ from the
# controller's. The held-out campaign (heldout.yaml) has the same structure, other seeds and
# wider ranges. Every candidate of the tuner flies samples 0 .. N-1 of this file: the same
# drawn cases (common random numbers).
#
# The plant family is in both files: every rotor lags its command (first-order, up to 25 ms
# here, 30 ms held out), rotor drag the controller does not model, and odometry as a flight
# stack delivers it (EKF-size noise with its own seed per sample, delayed by whole control
# periods, up to 20 ms in both: the delay the goals name). The X frame is judged, never trained on:
# heldout_x.yaml.
#
# Trained blind, flown told: here the controller is not told the delay, so its prediction
# (allocation.odometry_delay_s) is off and the gains must keep the vehicle on late odometry
# alone; the held-out files tell it each sample's delay. Gains tuned with the prediction on
# fitted this envelope tighter and kept fewer vehicles beyond it (docs/CONTROLLERS.md,
# "Late odometry: the prediction").
name: train_50hz
description: >-
  8 s of the paper helix on the "+" rigid body: a sinusoidal push and a torque bias from about
  2.5 s, one motor at 60-100 % from about 3 s, plant mass and inertia off the controller's by
  up to 20 %, motor lag up to 25 ms, unmodelled rotor drag, noisy odometry delayed up to 20 ms,
  start within 0.2 m of the helix. For tuning, not for judging.
scenario: ../scenarios/motor_loss.yaml
samples: 16
seed: 11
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
    low: 0.6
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
  - name: motor_time_constant_s
    unit: s (first-order lag of every rotor)
    at: plant.motor_time_constant_s
    distribution: uniform
    low: 0.0
    high: 0.025
    fault: increasing
  - name: rotor_drag_n_s_per_m
    unit: N*s/m (the controller knows none)
    at: plant.rotor_drag_n_s_per_m
    distribution: uniform
    low: 0.0
    high: 0.6
  - name: odometry_delay_s
    unit: s (whole control periods at 50 Hz; the controller is not told it)
    at: sensing.delay_s
    distribution: choice
    values: [0.0, 0.02]
    fault: increasing
  - name: noise_seed
    unit: 1 (seed of the EKF-size odometry noise)
    at: sensing.seed
    distribution: integer
    low: 0
    high: 999
