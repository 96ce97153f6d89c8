# The tuner's search space and cost (python -m anfitsmc_ros.campaign.tune; docs/CONTROLLERS.md
# "Robust tuning"). Read by anfitsmc_ros.campaign.tune.load_space; unknown keys are refused.
#
# Each law declares its searched parameters in its module (core/controllers/laws/, `search`;
# the table of docs/CONTROLLERS.md lists them); a `laws:` mapping here (law -> list of
# {name, gain, axes, low, high} or {name, gain, axes, choices}, optionally `section`) replaces
# a law's list. A parameter sets one value on the listed `axes` of `gain` in `section`
# (default: the law's own section; `allocation` for the shared one), so a group such as "eta
# on roll, pitch, yaw" is one coordinate. Continuous parameters are searched
# in log space between `low` and `high` (both > 0); `choices` makes a discrete one (a switch).
# CMA-ES sees every coordinate scaled to [0, 10] (log(low) -> 0, log(high) -> 10; choices split
# [0, 10] into equal bins), which makes `sigma0` (in those units) the same share of every range.
# The start point is each gain's value in the start gains file (--gains, default
# config/controller.yaml: Table 2 for ANFITSMC, the coordinate-searched baselines), the
# geometric mean over the group's axes, clipped into [low, high] (0, an option switched off,
# starts at `low`). Gains not listed keep the start file's values. Every candidate is checked
# with the gain rules (core/controllers/gains.py, validate_gains): a candidate breaking one is
# not flown and costs more than any flown candidate can.
#
# The allocation section is shared by every law in one controller file, so nothing in it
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
