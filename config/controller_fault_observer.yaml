# Controller node parameters with the rotor fault observer and re-allocation on
# (allocation.fault_tolerance, docs/FAULTS.md): config/controller.yaml with that one value
# changed, every gain the same (test/test_fault_flight.py holds them equal). Fly it:
#   python -m anfitsmc_ros.fly --scenario motor_loss_complete \
#       --gains config/controller_fault_observer.yaml --output DIR
#   python -m anfitsmc_ros.sim --scenario config/scenarios/motor_loss_complete.yaml \
#       --gains config/controller_fault_observer.yaml --json
#
# Controller node parameters: the law to fly and every law's gains (docs/CONTROL_LAW.md).
# Per-axis gains are lists of six in the order x, y, z, roll, pitch, yaw.
# Position channels work in m, m/s, m/s^2; attitude channels in rad, rad/s, rad/s^2.
# Every number is a double (written with a decimal point) so ROS sees one type per parameter.
# Rules (checked at load, at start-up and on `ros2 param set`): anfitsmc.gain_rules().
#
# The shipped gains of all five laws are robustly tuned by one method and one budget
# (docs/CONTROLLERS.md, "Robust tuning"): CMA-ES (cma 4.6.0), popsize 12 x 20 generations =
# 240 evaluations per law, seed 1, on samples 0..31 of config/campaigns/train.yaml (seed 11:
# the rigid body with a push, a torque bias, a motor at 60-100 %, mass and inertia +-20 %,
# motor lag up to 25 ms, rotor drag, noisy odometry delayed up to 20 ms that the controller is
# NOT told of: trained blind, flown told, see docs/CONTROLLERS.md#late-odometry-the-prediction),
# cost = P90 position RMSE after the first disturbance + 1e-4 m per N*m/s of torque chattering
# + 1 m per lost vehicle, searched parameters in config/tuning/space.yaml, start point
# config/controller_table2.yaml; judged on config/campaigns/heldout.yaml and heldout_x.yaml,
# which tell the controller each sample's delay (README). Reproduce:
#   python -m anfitsmc_ros.campaign.tune --controller all --train-samples 32 \
#       --heldout-samples 64 --popsize 12 --generations 20 --seed 1 \
#       --gains config/controller_table2.yaml --output DIR
# then copy each law's section of DIR/controller_<law>.yaml here. The paper's Table 2 (and the
# earlier baselines) are config/controller_table2.yaml.
/**/controller:
  ros__parameters:
    controller_type: anfitsmc          # anfitsmc | tsmc | ftsmc | pid | se3
    # No control_rate_hz: a simulated flight runs at its scenario's rate (sim and fly refuse a
    # gains file asking for another); the controller node's own default is 250 Hz.

    # ANFITSMC (docs/CONTROL_LAW.md), robust options on: leakage and dead zone tuned.
    # Training cost 6.0176 (5 lost of 32, blind); held-out cost 0.2928 (0 lost of 64, told).
    anfitsmc:
      eta: [1.3431372269383592, 1.3431372269383592, 1.3431372269383592, 98.92190186407237,
        98.92190186407237, 98.92190186407237]
      mu: [0.836638996661066, 0.836638996661066, 0.836638996661066, 4.063932599742133,
        4.063932599742133, 4.063932599742133]
      p: [1.5, 1.5, 1.5, 1.6, 1.6, 1.6]
      n: [1.45, 1.45, 1.45, 1.52, 1.52, 1.52]
      gamma: [0.4, 2.0, 0.5, 0.05, 0.01, 0.01]
      lambda: [0.0860787508729333, 0.0860787508729333, 0.0860787508729333,
        0.00309459569173644, 0.00309459569173644, 0.00309459569173644]
      b: [0.02, 0.02, 0.02, 0.02, 0.02, 0.02]
      h: [2.476967477126884, 2.476967477126884, 2.476967477126884, 18.387108338197226,
        18.387108338197226, 18.387108338197226]
      k_max: [1.0, 1.0, 1.0, 0.1, 0.1, 0.1]
      sigma_max: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
      k_hat_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      sigma_hat_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      epsilon: 0.001
      sigma_leakage: [0.00626137522475361, 0.00626137522475361, 0.00626137522475361,
        0.00626137522475361, 0.00626137522475361, 0.00626137522475361]
      k_leakage: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      adaptation_deadzone: [0.0013610675882472646, 0.0013610675882472646,
        0.0013610675882472646, 0.0013610675882472646, 0.0013610675882472646,
        0.0013610675882472646]

    # TSMC baseline: s = de + beta sig(e)^(q/p), a = ... + k tanh(s/b).
    # Training cost 3.6913 (3 lost of 32, blind); held-out cost 0.6222 (0 lost of 64, told).
    tsmc:
      beta: [1.9078673712389427, 1.9078673712389427, 1.9078673712389427, 94.21295266628047,
        94.21295266628047, 94.21295266628047]
      q_over_p: [0.7641147836268397, 0.7641147836268397, 0.7641147836268397,
        0.7641147836268397, 0.7641147836268397, 0.7641147836268397]
      k: [7.2917657995907215, 7.2917657995907215, 7.2917657995907215, 223.6642119064115,
        223.6642119064115, 223.6642119064115]
      b: [1.4164697619110294, 1.4164697619110294, 1.4164697619110294, 0.059691509832856225,
        0.059691509832856225, 0.059691509832856225]
      epsilon: 0.001

    # FTSMC baseline: s = de + alpha e + beta sig(e)^(q/p), ds/dt = -k1 s - k2 sig(s)^r.
    # Training cost 6.0195 (5 lost of 32, blind); held-out cost 5.4211 (5 lost of 64, told).
    ftsmc:
      alpha: [1.6213452745758181, 1.6213452745758181, 1.6213452745758181,
        8.351765092322296, 8.351765092322296, 8.351765092322296]
      beta: [0.3128394308040709, 0.3128394308040709, 0.3128394308040709,
        0.5958048258043758, 0.5958048258043758, 0.5958048258043758]
      q_over_p: [0.6, 0.6, 0.6, 0.6, 0.6, 0.6]
      k1: [4.182658585205603, 4.182658585205603, 4.182658585205603, 48.397216251588084,
        48.397216251588084, 48.397216251588084]
      k2: [0.8011352444842449, 0.8011352444842449, 0.8011352444842449, 2.1547537490415984,
        2.1547537490415984, 2.1547537490415984]
      r: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
      epsilon: 0.001

    # Cascaded PID: position PID -> virtual acceleration, attitude PD -> torque.
    # Training cost 6.0160 (5 lost of 32, blind); held-out cost 4.4439 (4 lost of 64, told).
    pid:
      kp: [7.80685354906775, 7.80685354906775, 7.80685354906775, 563.4467335546952,
        563.4467335546952, 107.69154276247679]
      ki: [1.087420325430262, 1.087420325430262, 1.087420325430262, 0.0, 0.0, 0.0]
      kd: [5.385941228715029, 5.385941228715029, 5.385941228715029, 96.52285539448036,
        96.52285539448036, 30.044674965849214]

    # Geometric SE(3) (docs/CONTROL_LAW.md#baselines): tuned by the same run's method and budget
    # (--controller se3, start point the se3 section of config/controller_table2.yaml).
    # Training cost 0.2586 (0 lost of 32, blind); held-out cost 5.3798 (5 lost of 64, told).
    se3:
      k_error: [26.12494692573289, 26.12494692573289, 26.12494692573289, 462.9684608373444,
        462.9684608373444, 44.23624975051286]
      k_rate: [8.410333330032616, 8.410333330032616, 8.410333330032616, 43.25168662815133,
        43.25168662815133, 29.905219160104927]

    # Shared by every law (docs/CONTROL_LAW.md#allocation). Thrust and torque limits come from
    # the motor limits in config/vehicle.yaml: torques are limited to what the rotors can add to
    # the thrust.
    allocation:
      tilt_max_deg: 35.0                       # largest commanded |roll|, |pitch| (deg)
      vertical_accel_floor_mps2: 1.0           # floor of u_z + g (m/s^2): never inverted
      filter_natural_frequency_radps: 40.0     # roll/pitch command filter (rad/s)
      filter_damping: 0.9                      # (-)
      # The odometry's latency (s), which every update first predicts the state over
      # (docs/CONTROL_LAW.md#late-odometry): 0 for odometry of the present (the paper, plant_sim
      # without sensing:), else what the estimator's output lags the vehicle by.
      odometry_delay_s: 0.0
      # The motors' first-order lag the prediction believes in (s; only with a delay above):
      # the middle of the training campaign's 0-25 ms. Set your vehicle's.
      motor_time_constant_s: 0.0125
      # The tilt is commanded for the heading the vehicle will have this long ahead at its
      # present yaw rate (s; docs/CONTROLLERS.md#a-stuck-motor-the-heading-lead): it changes
      # little while yaw is held, and keeps a vehicle whose stuck rotor makes it spin.
      # Chosen on config/campaigns/stuck_train.yaml (0-60 ms), judged on stuck_heldout*.yaml.
      # The gains above were tuned without it; with it ANFITSMC's training cost is 5.0155 (4 lost
      # of 32) instead of 6.0176 (5 lost).
      heading_lead_s: 0.03
      # The rotor fault observer and re-allocation (docs/FAULTS.md): on in this file.
      fault_tolerance: true
