# Controller node parameters with a fault-tolerant ANFITSMC gain set (docs/CONTROLLERS.md,
# "Actuator faults beyond the paper's scenario"). Identical to config/controller.yaml except the
# ANFITSMC attitude reaching gain h (roll, pitch, yaw) = 112 instead of Table 2's 7.
# Why: with Table 2 a constant torque fault f is carried by h*s on the attitude surface, so s
# settles near -(f/I)/h and the attitude error must hold most of it until the integral in s takes
# over; above about 0.2 N*m of pitch torque (paper model) or 14 % loss of one motor (rigid body)
# that error exceeds what the tilt limit lets the vehicle hold and ANFITSMC diverges.
# Method: doubling h_attitude from 7 with every other gain at Table 2, the first value whose
# motor_loss flight (motor 1 at 70 % from 5 s) stays under 0.5 m position RMSE in every phase at
# 100, 250 and 1000 Hz control: 14 diverges, 28 and 56 survive with 9 m and 1.3 m, 112 passes.
# Fly it: python -m anfitsmc_ros.sim --scenario config/scenarios/motor_loss.yaml \
#   --controller anfitsmc --gains config/controller_fault_tolerant.yaml
# Per-axis gains are lists of six in the order x, y, z, roll, pitch, yaw.
# Position channels work in m, m/s, m/s^2; attitude channels in rad, rad/s, rad/s^2.
# Every number is a double (written with a decimal point) so ROS sees one type per parameter.
# Rules (checked at load, at start-up and on `ros2 param set`): anfitsmc.gain_rules().
/**/controller:
  ros__parameters:
    controller_type: anfitsmc          # anfitsmc | tsmc | ftsmc | pid | se3
    # No control_rate_hz: a simulated flight runs at its scenario's rate (sim and fly refuse a
    # gains file asking for another); the controller node's own default is 250 Hz.

    # ANFITSMC: Table 2 of the paper (docs/CONTROL_LAW.md#gains) except h on roll, pitch, yaw
    # (see above).
    anfitsmc:
      eta: [1.5, 1.5, 1.5, 3.0, 3.0, 3.0]          # weight of sig(e)^p (-)
      mu: [2.0, 2.0, 2.0, 2.5, 2.5, 2.5]           # weight of sig(de)^n (s^n per unit^(n-1))
      p: [1.5, 1.5, 1.5, 1.6, 1.6, 1.6]            # n < p < 2
      n: [1.45, 1.45, 1.45, 1.52, 1.52, 1.52]      # 1 < n < 2
      gamma: [0.4, 2.0, 0.5, 0.05, 0.01, 0.01]     # k_hat adaptation gain (0 freezes)
      lambda: [1.2, 1.2, 1.5, 0.01, 0.01, 0.01]    # sigma_hat adaptation gain (0 freezes)
      b: [0.02, 0.02, 0.02, 0.02, 0.02, 0.02]      # tanh boundary layer (surface units)
      h: [5.0, 5.0, 5.0, 112.0, 112.0, 112.0]      # linear reaching gain (1/s); Table 2 has 7
      k_max: [1.0, 1.0, 1.0, 0.1, 0.1, 0.1]        # projection bound of k_hat (N*s/m; N*m*s/rad)
      sigma_max: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0]   # bound of sigma_hat (m/s^2; rad/s^2)
      k_hat_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]     # drag estimates start unknown
      sigma_hat_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      epsilon: 1.0e-3                  # floor of |de| in |de|^(1-n) (unit/s)

    # The three baselines were tuned by one method and budget (docs/CONTROL_LAW.md#baselines;
    # repeat with `python -m anfitsmc_ros.tune_baselines --controller all`): coordinate
    # search of four group factors per law, 33 evaluations each, on the paper scenario WITHOUT
    # disturbances, cost = the worse position RMSE over the 20 s at 100 and 250 Hz control;
    # start points were hand-picked round numbers (tune.START_POINTS).
    # docs/CONTROLLERS.md gives the start points, the factors found and the costs.

    # TSMC baseline: s = de + beta sig(e)^(q/p), a = ... + k tanh(s/b).
    tsmc:
      beta: [0.7, 0.7, 0.7, 48.0, 48.0, 48.0]      # surface weight (unit^(1-q/p)/s)
      q_over_p: [0.6, 0.6, 0.6, 0.6, 0.6, 0.6]     # 0 < q/p < 1
      k: [8.0, 8.0, 8.0, 112.0, 112.0, 112.0]      # switching gain (m/s^2; rad/s^2)
      b: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]            # tanh boundary layer (unit/s)
      epsilon: 1.0e-3                  # floor of |e| in |e|^(q/p-1) (unit)

    # FTSMC baseline: s = de + alpha e + beta sig(e)^(q/p), ds/dt = -k1 s - k2 sig(s)^r.
    ftsmc:
      alpha: [5.6, 5.6, 5.6, 56.0, 56.0, 56.0]     # 1/s
      beta: [1.0, 1.0, 1.0, 5.0, 5.0, 5.0]         # unit^(1-q/p)/s
      q_over_p: [0.6, 0.6, 0.6, 0.6, 0.6, 0.6]     # 0 < q/p < 1
      k1: [7.0, 7.0, 7.0, 112.0, 112.0, 112.0]     # 1/s
      k2: [2.0, 2.0, 2.0, 5.0, 5.0, 5.0]           # unit^(1-r)/s^(2-r)
      r: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]            # 0 < r < 1
      epsilon: 1.0e-3                  # floor of |e| in |e|^(q/p-1) (unit)

    # Cascaded PID: position PID -> virtual acceleration, attitude PD (ki = 0) -> torque.
    pid:
      kp: [22.4, 22.4, 22.4, 1920.0, 1920.0, 480.0]   # 1/s^2
      ki: [0.5, 0.5, 0.5, 0.0, 0.0, 0.0]              # 1/s^3
      kd: [5.6, 5.6, 5.6, 10.0, 10.0, 5.0]              # 1/s

    # Geometric SE(3) (docs/CONTROL_LAW.md#baselines), the start point of its tuning: chosen,
    # not tuned; critically damped, position at 3 rad/s, roll/pitch at 20 rad/s, yaw at 10 rad/s.
    se3:
      k_error: [9.0, 9.0, 9.0, 400.0, 400.0, 100.0]     # kx/m (1/s^2); kR/J (1/s^2)
      k_rate: [6.0, 6.0, 6.0, 40.0, 40.0, 20.0]         # kv/m (1/s); kOmega/J (1/s)

    # Shared by every law (docs/CONTROL_LAW.md#allocation). Thrust and torque limits come from
    # the motor limits in config/vehicle.yaml: torques are limited to what the rotors can add to
    # the thrust.
    allocation:
      tilt_max_deg: 35.0                       # largest commanded |roll|, |pitch| (deg)
      vertical_accel_floor_mps2: 1.0           # floor of u_z + g (m/s^2): never inverted
      filter_natural_frequency_radps: 40.0     # roll/pitch command filter (rad/s)
      filter_damping: 0.9                      # (-)
