# The paper's helix on the rigid-body model; motor 1 (front) stops producing anything at 5 s.
# Fly it with the rotor fault observer on (docs/FAULTS.md, "Through ROS and MAVLink"):
#   python -m anfitsmc_ros.fly --scenario motor_loss_complete \
#       --gains config/controller_fault_observer.yaml --output DIR
# No law keeps the vehicle yet: it is lost after the onset, and the flight ends where the state
# is judged diverged (non-finite, > 50 m from the reference or tilted past 90 deg), through ROS
# as in the batch simulator.
name: motor_loss_complete
description: Paper helix, rigid-body physics, motor 1 lost completely (effectiveness 0) from 5 s.
duration_s: 20.0
physics_dt_s: 0.001
control_rate_hz: 250.0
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
motor_faults:
  - {start_s: 5.0, motor: 1, effectiveness: 0.0}
phases: [[0.0, 5.0], [5.0, 10.0], [10.0, 20.0]]
