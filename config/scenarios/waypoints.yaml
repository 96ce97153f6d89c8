# A square at 2 m with rest-to-rest minimum-jerk segments and a yaw turn, on the rigid-body model.
name: waypoints
description: Four corners of a 2 m square at 2 m altitude, 3 s per leg, yaw turning 90 degrees on the way.
duration_s: 16.0
physics_dt_s: 0.001
control_rate_hz: 250.0
model: rigid_body
initial_state:
  position_m: [0.0, 0.0, 2.0]
reference:
  type: waypoints
  waypoints:
    - {time_s: 1.0, position_m: [0.0, 0.0, 2.0], yaw_rad: 0.0}
    - {time_s: 4.0, position_m: [2.0, 0.0, 2.0], yaw_rad: 0.0}
    - {time_s: 7.0, position_m: [2.0, 2.0, 2.0], yaw_rad: 0.7853981633974483}
    - {time_s: 10.0, position_m: [0.0, 2.0, 2.0], yaw_rad: 1.5707963267948966}
    - {time_s: 13.0, position_m: [0.0, 0.0, 2.0], yaw_rad: 1.5707963267948966}
phases: [[0.0, 7.0], [7.0, 16.0]]
