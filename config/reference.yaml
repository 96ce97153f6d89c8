# reference node: the scenario's trajectory, sampled into knots and published once (latched).
/**/reference:
  ros__parameters:
    scenario: ''                 # file, or a name in config/scenarios; '' = paper
    knot_rate_hz: 0.0            # 0 = the scenario's control rate (knots on the control steps)
    start_time_s: 0.0            # header.stamp of the trajectory (s)
