# Controller node parameters with a candidate robust ANFITSMC gain set (docs/CONTROLLERS.md,
# "Robust law: attitude stiffness, leakage, dead zone"). Table 2 (config/controller_table2.yaml)
# except, on ANFITSMC only:
#   eta (roll, pitch, yaw) = 200 instead of 3: a stiff attitude surface, so a torque fault is
#     carried by a small attitude error (Table 2 loses the vehicle above 8-14 % loss of a motor);
#   sigma_leakage = 0.1 1/s on every axis: sigma_hat decays toward sigma_hat_initial with a 10 s
#     time constant instead of only growing under a model mismatch;
#   adaptation_deadzone = 0.02 (= b, the tanh boundary layer) on every axis: inside the boundary
#     layer nothing adapts, so noise-level surfaces do not ratchet the estimates;
#   allocation.anti_windup_per_channel = true: z keeps integrating while only the tilt clamps.
# How chosen: by hand from the batch-simulator measurements of docs/CONTROLLERS.md (eta_att in
# {25, 50, 100, 200}; sigma_leakage in {0.1, 0.5, 1}, dead zone in {0, 0.01, 0.02}) on the paper
# scenario, motor_loss (bisected tolerated loss at 100/250/1000 Hz) and a 1.3x mass and inertia
# plant mismatch; larger leakage lowers the sigma_hat peaks further but costs tracking. Not a
# tuning: a CMA-ES tuning of these gains comes later. Reproduce:
#   python benchmarks/robust_law.py paper|motor_loss|mismatch
# Per-axis gains are lists of six in the order x, y, z, roll, pitch, yaw.
# Position channels work in m, m/s, m/s^2; attitude channels in rad, rad/s, rad/s^2.
# Every number is a double (written with a decimal point) so ROS sees one type per parameter.
# Rules (checked at load, at start-up and on `ros2 param set`): anfitsmc.gain_rules().
/**/controller:
  ros__parameters:
    controller_type: anfitsmc          # anfitsmc | tsmc | ftsmc | pid | se3
    # No control_rate_hz: a simulated flight runs at its scenario's rate (sim and fly refuse a
    # gains file asking for another); the controller node's own default is 250 Hz.

    # ANFITSMC: Table 2 of the paper (docs/CONTROL_LAW.md#gains) except the attitude eta and the
    # robust adaptation (see above).
    anfitsmc:
      eta: [1.5, 1.5, 1.5, 200.0, 200.0, 200.0]    # weight of sig(e)^p (-); Table 2: 3
      mu: [2.0, 2.0, 2.0, 2.5, 2.5, 2.5]           # weight of sig(de)^n (s^n per unit^(n-1))
      p: [1.5, 1.5, 1.5, 1.6, 1.6, 1.6]            # n < p < 2
      n: [1.45, 1.45, 1.45, 1.52, 1.52, 1.52]      # 1 < n < 2
      gamma: [0.4, 2.0, 0.5, 0.05, 0.01, 0.01]     # k_hat adaptation gain (0 freezes)
      lambda: [1.2, 1.2, 1.5, 0.01, 0.01, 0.01]    # sigma_hat adaptation gain (0 freezes)
      b: [0.02, 0.02, 0.02, 0.02, 0.02, 0.02]      # tanh boundary layer (surface units)
      h: [5.0, 5.0, 5.0, 7.0, 7.0, 7.0]            # linear reaching gain (1/s)
      k_max: [1.0, 1.0, 1.0, 0.1, 0.1, 0.1]        # projection bound of k_hat (N*s/m; N*m*s/rad)
      sigma_max: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0]   # bound of sigma_hat (m/s^2; rad/s^2)
      k_hat_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]     # drag estimates start unknown
      sigma_hat_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      epsilon: 1.0e-3                  # floor of |de| in |de|^(1-n) (unit/s)
      sigma_leakage: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]     # sigma_hat leakage (1/s); Table 2: 0
      k_leakage: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]         # k_hat leakage (1/s); 0 = none
      adaptation_deadzone: [0.02, 0.02, 0.02, 0.02, 0.02, 0.02]  # no adaptation for |s| < it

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
      anti_windup_per_channel: true            # z holds on the thrust only; Table 2: false
