# The MAVLink bridge (mavlink_bridge): controller commands -> autopilot setpoints, telemetry -> odom.
# Hardware: set connection (and baud) for your link, setpoint.mode for your firmware (docs/HARDWARE.md).
/**/mavlink_bridge:
  ros__parameters:
    # connection: /dev/ttyAMA0 (serial), udpin:ADDR:PORT, udpout:HOST:PORT, tcp:HOST:PORT.
    # The default listens on this host only; read docs/HARDWARE.md before 0.0.0.0.
    connection: 'udpin:127.0.0.1:14540'
    peer_address: ''                       # udpin: the one peer (HOST:PORT); '' = first valid
    baud: 921600                           # serial links only (TELEM2 at MAV_1_CONFIG / SER_TEL2_BAUD)
    system_id: 0                           # autopilot system id; 0 = the first autopilot heartbeat's
    autopilot_component_id: 1              # component of the autopilot the commands go to (1 = MAV_COMP_ID_AUTOPILOT1)
    component_id: 191                      # MAV_COMP_ID_ONBOARD_COMPUTER; the system id is the vehicle's
    autopilot: 'auto'                      # auto | px4 | ardupilot (a mismatch is refused)
    ardupilot_mode: 'guided'               # guided (4) | guided_nogps (20)
    check_guid_options: true               # ArduPilot: refuse GUIDED unless GUID_OPTIONS bit 3 (thrust is thrust)
    telemetry_source: 'local_position'     # local_position (LOCAL_POSITION_NED + ATTITUDE_QUATERNION) | odometry (331)
    telemetry_rate_hz: 250.0               # requested with MAV_CMD_SET_MESSAGE_INTERVAL
    telemetry_max_age_s: 0.1               # a state whose position is older than its attitude by more (s, autopilot clock): not published, commands stopped, rates asked for again
    stream_before_mode_s: 1.2              # setpoints stream this long (s, > 1) before OFFBOARD / GUIDED is asked
    mode_attempts: 3                       # a refused mode request is retried after another stream interval
    setpoint_timeout_s: 0.3                # setpoints older than this (s): stop forwarding, failsafe_action
    failsafe_action: 'land'                # land | hold
    handback_action: 'hold'                # land | hold: when the companion cannot keep up or the telemetry is stale (hold: PX4 AUTO.LOITER, ArduPilot LOITER / ALT_HOLD)
    heartbeat_period_s: 1.0                # companion HEARTBEAT (type 18, autopilot 8)
    heartbeat_timeout_s: 5.0               # no autopilot heartbeat this long (~5 missed): link lost, streaming stops
    command_timeout_s: 0.5                 # wait for COMMAND_ACK before re-sending with confirmation + 1
    command_retries: 3                     # re-sends of a COMMAND_LONG without COMMAND_ACK
    arm_on_start: false                    # arm as soon as the autopilot is found (never by default)
    offboard_on_start: false               # request the offboard mode once the stream has run
    wait_for_subscribers: 1                # offboard_on_start waits for this many odom subscribers (controller, recorder)
    stamp_source: 'offboard'               # odom stamps: offboard (flight time, 0 when the mode is accepted; negative before) | ros (node clock)
    lockstep: false                        # against a lockstep vehicle sim: sim time, /clock
    vehicle_file: ''                       # '' = config/vehicle.yaml: mass and gravity for the normalisation
    diagnostics_period_s: 1.0              # /diagnostics period (s)
    handback:                              # real time: hand the vehicle back when one bound is passed (docs/HARDWARE.md, "Hand-back")
      enabled: true
      window_s: 1.0                        # the fractions below are over this much time (s)
      telemetry_gap_s: 0.1                 # no telemetry state for this long (s; 25 periods at 250 Hz)
      telemetry_lag_s: 0.1                 # a state this much later behind the autopilot clock than the least lag seen (s)
      answer_late_s: 0.02                  # a command later than this after its odometry is a missed control period (s)
      missed_fraction: 0.25                # missed periods over the states of the window
      lost_fraction: 0.2                   # autopilot messages lost in the window (MAVLink sequence numbers)
      heartbeat_gap_s: 2.5                 # no autopilot heartbeat for this long (s; 2.5 periods at 1 Hz)
      min_samples: 50                      # a fraction counts once its window holds this many samples
    signing:
      key_file: ''                         # file with the 32-byte key (raw or 64 hex digits); '' = signing off
      link_id: 1                           # MAVLink 2 signing link id of this companion (0..255)
    setpoint:
      mode: 'attitude'                     # attitude | rates | actuator (PX4 <= v1.13 only)
      normalisation: 'hover'               # hover: norm = hover_thrust * U1 / (m g) | max: norm = U1 / max_thrust_n
      hover_thrust: 0.5                    # the autopilot's hover throttle (PX4 MPC_THR_HOVER, ArduPilot MOT_THST_HOVER)
      max_thrust_n: 60.0                   # normalisation max: thrust of a normalised 1.0 (N)
      thrust_min: 0.0                      # clamp of the normalised thrust
      thrust_max: 1.0                      # (thrust_min .. thrust_max, 0..1)
      max_torque_nm: [3.37, 3.37, 1.146]   # actuator mode: torque of a normalised +-1 (N*m), roll pitch yaw: the rotor limits of config/vehicle.yaml
      rate_gain_per_s: [6.0, 6.0, 4.0]     # rates mode: body rate (rad/s) per rad of attitude error
      max_rate_radps: [3.5, 3.5, 2.0]      # rates mode clamp (rad/s)
