# One rotor lost completely (0 %) from 2-8 s, "+" frame, the plant family (mass and inertia +-20 %, motor lag up to 20 ms, rotor drag, EKF-size odometry noise, told delay up to 8 ms) and the rotor fault observer and the three-rotor flight on. For choosing the three-rotor flight, never for judging.
name: fault_lost_train
description: >-
  One rotor lost completely (0 %) from 2-8 s, "+" frame, the plant family (mass and inertia +-20 %, motor lag up to 20 ms, rotor drag, EKF-size odometry noise, told delay up to 8 ms) and the rotor fault observer and the three-rotor flight on. For choosing the three-rotor flight, never for judging.
scenario: ../scenarios/motor_loss.yaml
samples: 64
seed: 7111
overrides:
  duration_s: 14.0
  phases: [[0.0, 2.0], [2.0, 14.0]]
  motor_faults:
    - {start_s: 5.0, motor: 1, effectiveness: 0.0}
  plant_vehicle:
    scale: {mass_kg: 1.0, inertia_kgm2: [1.0, 1.0, 1.0]}
  plant: {motor_time_constant_s: 0.0, rotor_drag_n_s_per_m: 0.0}
  sensing: {delay_s: 0.0, seed: 0}
success:
  position_error_below_m: 1.0
  from_s: first_disturbance
vary:
  - name: failed_motor
    unit: motor index, 1..4
    at: motor_faults[0].motor
    distribution: choice
    values: [1, 2, 3, 4]
  - name: fault_onset_s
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
  - name: rotor_drag_n_s_per_m
    unit: N*s/m (the controller knows none)
    at: plant.rotor_drag_n_s_per_m
    distribution: uniform
    low: 0.0
    high: 0.6
  - name: odometry_delay_s
    unit: s (whole control periods at 250 Hz; the controller is told it and predicts over it)
    at:
      - sensing.delay_s
      - controller.allocation.odometry_delay_s
    distribution: choice
    values: [0.0, 0.004, 0.008]
  - name: noise_seed
    unit: 1 (seed of the EKF-size odometry noise)
    at: sensing.seed
    distribution: integer
    low: 1000
    high: 1999
  - name: believed_motor_time_constant_s
    unit: s (the lag the controller believes the motors have; the middle of the drawn 0-20 ms)
    at: controller.allocation.motor_time_constant_s
    distribution: fixed
    value: 0.01
  - name: fault_tolerance
    unit: 1 (the rotor fault observer and re-allocation on; docs/FAULTS.md)
    at: controller.allocation.fault_tolerance
    distribution: fixed
    value: 1.0
  - name: three_rotor_flight
    unit: 1 (a lost rotor makes the vehicle spin on the three left; docs/FAULTS.md)
    at: controller.allocation.fault_three_rotor_flight
    distribution: fixed
    value: 1.0
