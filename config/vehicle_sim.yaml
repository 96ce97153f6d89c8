# The simulated vehicle behind MAVLink (mavlink_vehicle_sim): an autopilot profile in front of
# the rigid-body plant of config/vehicle.yaml, flying a scenario's initial state and disturbances.
/**/mavlink_vehicle_sim:
  ros__parameters:
    connection: 'udpout:127.0.0.1:14540'  # sends to the bridge's udpin port, as PX4 SITL does
    peer_address: ''                       # udpin: the one companion (HOST:PORT); '' = first valid
    peer_timeout_s: 3.0                    # udpin: a peer silent this long (s) is released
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
    # Inner loops: the firmware's attitude and rate controllers with its parameters, by name and
    # in its units (docs/HARDWARE.md#the-simulated-vehicles-inner-loops); the values are the
    # published defaults. Run at rate_hz. A name not listed keeps its default.
    px4:                                   # mc_att_control, mc_rate_control (profile px4)
      MC_ROLL_P: 6.5                       # attitude P (1/s)
      MC_PITCH_P: 6.5
      MC_YAW_P: 2.8
      MC_YAW_WEIGHT: 0.4                   # share of the yaw error taken with roll/pitch (0..1)
      MC_ROLLRATE_MAX: 220.0               # rate setpoint limits (deg/s)
      MC_PITCHRATE_MAX: 220.0
      MC_YAWRATE_MAX: 200.0
      MC_ROLLRATE_P: 0.15                  # rate PID, normalised torque per rad/s
      MC_ROLLRATE_I: 0.2
      MC_ROLLRATE_D: 0.003                 # D on the measured angular acceleration
      MC_ROLLRATE_FF: 0.0
      MC_ROLLRATE_K: 1.0                   # scales P, I and D
      MC_RR_INT_LIM: 0.3                   # integrator limit (normalised torque)
      MC_PITCHRATE_P: 0.15
      MC_PITCHRATE_I: 0.2
      MC_PITCHRATE_D: 0.003
      MC_PITCHRATE_FF: 0.0
      MC_PITCHRATE_K: 1.0
      MC_PR_INT_LIM: 0.3
      MC_YAWRATE_P: 0.2
      MC_YAWRATE_I: 0.1
      MC_YAWRATE_D: 0.0
      MC_YAWRATE_FF: 0.0
      MC_YAWRATE_K: 1.0
      MC_YR_INT_LIM: 0.3
      MC_YAW_TQ_CUTOFF: 2.0                # yaw torque low pass (Hz, 0 = off)
      IMU_DGYRO_CUTOFF: 30.0               # angular acceleration (D term) low pass (Hz, 0 = off)
    ardupilot:                             # AC_AttitudeControl_Multi (profile ardupilot)
      ATC_ANG_RLL_P: 4.5                   # angle P (1/s), through the square-root controller
      ATC_ANG_PIT_P: 4.5
      ATC_ANG_YAW_P: 4.5
      ATC_ACCEL_R_MAX: 110000.0            # acceleration limits (cdeg/s^2, 0 = none)
      ATC_ACCEL_P_MAX: 110000.0
      ATC_ACCEL_Y_MAX: 27000.0
      ATC_RATE_R_MAX: 0.0                  # rate target limits (deg/s, 0 = none)
      ATC_RATE_P_MAX: 0.0
      ATC_RATE_Y_MAX: 0.0
      ATC_INPUT_TC: 0.15                   # attitude input time constant (s)
      ATC_RATE_FF_ENAB: 1.0                # 1: shaped target, rate feed-forward; 0: steps
      ATC_RAT_RLL_P: 0.135                 # rate PID, normalised motor output per rad/s
      ATC_RAT_RLL_I: 0.135
      ATC_RAT_RLL_D: 0.0036
      ATC_RAT_RLL_FF: 0.0
      ATC_RAT_RLL_IMAX: 0.5
      ATC_RAT_RLL_FLTT: 20.0               # target, error, derivative filters (Hz, 0 = off)
      ATC_RAT_RLL_FLTE: 0.0
      ATC_RAT_RLL_FLTD: 20.0
      ATC_RAT_PIT_P: 0.135
      ATC_RAT_PIT_I: 0.135
      ATC_RAT_PIT_D: 0.0036
      ATC_RAT_PIT_FF: 0.0
      ATC_RAT_PIT_IMAX: 0.5
      ATC_RAT_PIT_FLTT: 20.0
      ATC_RAT_PIT_FLTE: 0.0
      ATC_RAT_PIT_FLTD: 20.0
      ATC_RAT_YAW_P: 0.18
      ATC_RAT_YAW_I: 0.018
      ATC_RAT_YAW_D: 0.0
      ATC_RAT_YAW_FF: 0.0
      ATC_RAT_YAW_IMAX: 0.5
      ATC_RAT_YAW_FLTT: 20.0
      ATC_RAT_YAW_FLTE: 2.5
      ATC_RAT_YAW_FLTD: 20.0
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
