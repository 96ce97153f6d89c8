# plant_sim node: the simulated vehicle and the clock of a simulated flight (docs/NODES.md).
# The vehicle itself comes from config/vehicle.yaml (pass both with --params-file).
/**/plant_sim:
  ros__parameters:
    scenario: ''                 # file, or a name in config/scenarios; '' = paper
    lockstep: true               # false = free-run on the wall clock (real-time factor 1)
    command_timeout_s: 1.0       # lockstep: longest wait for a step's command, then hold (s)
    wait_for_subscribers: 1      # odom subscribers before t_0 (controller; +1 with the recorder)
    start_timeout_s: 60.0        # give up (exit 3) if they do not come (s)
    settle_s: 0.5                # extra wait so every endpoint pair is matched before t_0 (s)
    progress_period_s: 1.0       # progress lines on stdout (s, wall clock)
    diagnostics_period_s: 1.0    # /diagnostics (s, wall clock)
