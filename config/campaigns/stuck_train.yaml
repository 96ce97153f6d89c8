# Stuck motors, the cases heading_lead_s (allocation) was chosen on: one rotor of the "+" frame
# held at a fixed speed on the paper's helix. Each is an emergency no law can fly as commanded:
# with one rotor fixed, thrust, roll and pitch take the other three, and yaw is given up (the
# vehicle spins at 20-40 rad/s). stuck_heldout.yaml and stuck_heldout_x.yaml judge the choice
# on cases it was not made on.
name: stuck_train
description: >-
  "+" frame, paper helix, one motor stuck at 330-390 rad/s (hover is about 405) from 3-6 s,
  plant mass off by up to 10 %. For choosing heading_lead_s.
scenario: ../scenarios/stuck_motor.yaml
samples: 48
seed: 3031
overrides:
  duration_s: 12.0
  phases: [[0.0, 3.0], [3.0, 12.0]]
  plant_vehicle:
    scale: {mass_kg: 1.0}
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
    low: 330.0
    high: 390.0
  - name: stuck_onset_s
    unit: s
    at: motor_faults[0].start_s
    distribution: uniform
    low: 3.0
    high: 6.0
  - name: mass_scale
    unit: 1 (plant mass / controller's)
    at: plant_vehicle.scale.mass_kg
    distribution: uniform
    low: 0.9
    high: 1.1
