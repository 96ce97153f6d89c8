# The tuner's search space and cost (python -m anfitsmc_ros.campaign.tune; docs/CONTROLLERS.md
# "Robust tuning"). Read by anfitsmc_ros.campaign.tune.load_space; unknown keys are refused.
#
# Each law lists its searched parameters. A parameter sets one value on the listed `axes` of
# `gain` in `section` (default: the law's own section; `allocation` for the shared one), so a
# group such as "eta on roll, pitch, yaw" is one coordinate. Continuous parameters are searched
# in log space between `low` and `high` (both > 0); `choices` makes a discrete one (a switch).
# CMA-ES sees every coordinate scaled to [0, 10] (log(low) -> 0, log(high) -> 10; choices split
# [0, 10] into equal bins), which makes `sigma0` (in those units) the same share of every range.
# The start point is each gain's value in the start gains file (--gains, default
# config/controller.yaml: Table 2 for ANFITSMC, the coordinate-searched baselines), the
# geometric mean over the group's axes, clipped into [low, high] (0, an option switched off,
# starts at `low`). Gains not listed keep the start file's values. Every candidate is checked
# with the gain rules of core/controllers/gains.py (validate_gains): a candidate breaking one is
# not flown and costs more than any flown candidate can.
#
# The allocation section is shared by the four laws in one controller file, so nothing in it
# is searched: each law is tuned (and shipped) with the same allocation, the start file's.
sigma0: 2.0
cost:
  # cost = P90 of r_i + chattering_weight * mean of c_i + lost_penalty * (lost vehicles), where
  # over the campaign's samples i: r_i = the position RMSE from the first disturbance on (m) of
  # a flight that met the success rule, else the success bound (m); c_i = the total variation
  # per second of U2 + U3 + U4 from the first disturbance on (N*m/s), averaged over the
  # successful flights; a vehicle is lost when its flight diverged or went past the bound.
  percentile: 90.0
  # 1000 N*m/s of torque chattering costs as much as 0.1 m of position RMSE.
  chattering_weight_m_per_nm_per_s: 1.0e-4
  lost_penalty_m: 1.0
laws:
  anfitsmc:
    - {name: eta_position, gain: eta, axes: [0, 1, 2], low: 0.2, high: 20.0}
    - {name: eta_attitude, gain: eta, axes: [3, 4, 5], low: 1.0, high: 1000.0}
    - {name: mu_position, gain: mu, axes: [0, 1, 2], low: 0.05, high: 10.0}
    - {name: mu_attitude, gain: mu, axes: [3, 4, 5], low: 0.05, high: 10.0}
    - {name: h_position, gain: h, axes: [0, 1, 2], low: 0.5, high: 50.0}
    - {name: h_attitude, gain: h, axes: [3, 4, 5], low: 0.5, high: 500.0}
    - {name: lambda_position, gain: lambda, axes: [0, 1, 2], low: 0.05, high: 20.0}
    - {name: lambda_attitude, gain: lambda, axes: [3, 4, 5], low: 0.001, high: 1.0}
    - {name: sigma_leakage, gain: sigma_leakage, axes: [0, 1, 2, 3, 4, 5], low: 0.001,
       high: 1.0}
    - {name: adaptation_deadzone, gain: adaptation_deadzone, axes: [0, 1, 2, 3, 4, 5],
       low: 0.0001, high: 0.05}
  tsmc:
    - {name: beta_position, gain: beta, axes: [0, 1, 2], low: 0.05, high: 20.0}
    - {name: beta_attitude, gain: beta, axes: [3, 4, 5], low: 1.0, high: 500.0}
    - {name: k_position, gain: k, axes: [0, 1, 2], low: 0.5, high: 50.0}
    - {name: k_attitude, gain: k, axes: [3, 4, 5], low: 5.0, high: 1000.0}
    - {name: b_position, gain: b, axes: [0, 1, 2], low: 0.005, high: 2.0}
    - {name: b_attitude, gain: b, axes: [3, 4, 5], low: 0.005, high: 2.0}
    - {name: q_over_p, gain: q_over_p, axes: [0, 1, 2, 3, 4, 5], low: 0.3, high: 0.95}
  ftsmc:
    - {name: alpha_position, gain: alpha, axes: [0, 1, 2], low: 0.5, high: 50.0}
    - {name: alpha_attitude, gain: alpha, axes: [3, 4, 5], low: 5.0, high: 500.0}
    - {name: beta_position, gain: beta, axes: [0, 1, 2], low: 0.05, high: 20.0}
    - {name: beta_attitude, gain: beta, axes: [3, 4, 5], low: 0.5, high: 100.0}
    - {name: k1_position, gain: k1, axes: [0, 1, 2], low: 0.5, high: 50.0}
    - {name: k1_attitude, gain: k1, axes: [3, 4, 5], low: 5.0, high: 1000.0}
    - {name: k2_position, gain: k2, axes: [0, 1, 2], low: 0.1, high: 20.0}
    - {name: k2_attitude, gain: k2, axes: [3, 4, 5], low: 0.5, high: 100.0}
  pid:
    - {name: kp_position, gain: kp, axes: [0, 1, 2], low: 1.0, high: 200.0}
    - {name: ki_position, gain: ki, axes: [0, 1, 2], low: 0.01, high: 20.0}
    - {name: kd_position, gain: kd, axes: [0, 1, 2], low: 0.5, high: 50.0}
    - {name: kp_roll_pitch, gain: kp, axes: [3, 4], low: 50.0, high: 20000.0}
    - {name: kd_roll_pitch, gain: kd, axes: [3, 4], low: 1.0, high: 500.0}
    - {name: kp_yaw, gain: kp, axes: [5], low: 10.0, high: 10000.0}
    - {name: kd_yaw, gain: kd, axes: [5], low: 0.5, high: 500.0}
