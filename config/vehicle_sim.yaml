# The simulated vehicle behind MAVLink (mavlink_vehicle_sim): an autopilot profile in front of
# the rigid-body plant of config/vehicle.yaml, flying a scenario's initial state and disturbances.
mavlink_vehicle_sim:
  ros__parameters:
    connection: 'udpin:127.0.0.1:14540'   # where the bridge reaches it (udpin: it answers the sender)
    profile: 'px4'                         # px4 | ardupilot: whose rules the autopilot keeps
    system_id: 1
    component_id: 1
    scenario: 'hover'                      # config/scenarios/<name>.yaml or a path: initial state, disturbances
    rate_hz: 250.0                         # autopilot loop and physics hand-over (Hz); RK4 at the scenario's step
    heartbeat_period_s: 1.0
    # Streams: the firmware's defaults (mavlink/sim/streams.py: PX4's onboard link; ArduPilot
    # Copter none until asked); entries here replace some (e.g. `ODOMETRY: 0.0`, Hz, 0 = off);
    # SET_MESSAGE_INTERVAL / REQUEST_DATA_STREAM change them at run time (the bridge asks for its own).
    telemetry_rates_hz: {}
    odometry_child_frame: 'body_frd'       # body_frd (PX4: velocity in the body) | local_ned
    # PX4 rules
    offboard_stream_s: 1.0                 # setpoints must have streamed this long before OFFBOARD is accepted (s)
    offboard_loss_timeout_s: 1.0           # COM_OF_LOSS_T (s)
    offboard_loss_action: 'land'           # COM_OBL_RC_ACT: land | hold
    # Setpoint decoding; must match config/mavlink_bridge.yaml (setpoint.hover_thrust, max_torque_nm)
    hover_thrust: 0.5                      # normalised thrust that carries the weight (MPC_THR_HOVER / MOT_THST_HOVER)
    max_torque_nm: [3.37, 3.37, 1.146]     # actuator mode: torque (N*m) of a normalised +-1, roll pitch yaw (rotor limits)
    # Inner loops of the simulated autopilot (per axis roll, pitch, yaw / x, y, z)
    attitude_gain_per_s: [20.0, 20.0, 8.0]     # rate setpoint (rad/s) per rad of attitude error
    rate_gain_per_s: [80.0, 80.0, 30.0]        # angular acceleration (rad/s^2) per rad/s of rate error
    max_rate_radps: [6.0, 6.0, 3.0]
    position_gain_per_s2: [2.0, 2.0, 4.0]      # own position hold (POSCTL, LOITER, LAND)
    velocity_gain_per_s: [2.5, 2.5, 3.5]
    max_tilt_rad: 0.6
    land_speed_mps: 0.7
    ground_z_m: 0.0                        # landing detected (and disarmed) at this height (m, ENU z)
    # ArduPilot rules
    guid_options: 8                        # GUID_OPTIONS; bit 3 (8): SET_ATTITUDE_TARGET.thrust is thrust, else climb rate
    guid_timeout_s: 3.0                    # GUID_TIMEOUT (s): then level and hold altitude
    angle_boost: false                     # ATC_ANGLE_BOOST: thrust / cos(tilt) when on
    climb_rate_up_mps: 2.5                 # climb-rate semantics: thrust 1.0 (PILOT_SPEED_UP)
    climb_rate_down_mps: 1.5               # thrust 0.0 (PILOT_SPEED_DN)
    signing_key_file: ''                   # file with the 32-byte MAVLink 2 signing key; '' = unsigned
    # Both
    home_lat_deg: 47.397742                # home = origin of the local ENU frame (PX4 SITL's default home)
    home_lon_deg: 8.545594
    home_alt_m: 488.0                      # m AMSL
    battery_cells: 4                       # LiPo 4S: 16.8 V full, 14.0 V empty (linear)
    battery_capacity_mah: 5000.0
    battery_current_a: 15.0                # drawn while armed
    rtl_altitude_m: 10.0                   # RTL climbs to this height above home (RTL_RETURN_ALT / RTL_ALT)
    position_estimate: true                # false: no GPS/vision, position modes refused
