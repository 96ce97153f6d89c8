# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``mavlink_vehicle_sim``: the simulated PX4/ArduPilot vehicle (:mod:`anfitsmc_ros.mavlink.sim`).

Run it with ``mavlink_vehicle_sim --ros-args --params-file config/vehicle_sim.yaml`` (as
``ros2 run`` and ``fly`` do; by default it sends to the bridge's listening port 14540) or
``python -m anfitsmc_ros.mavlink.vehicle_sim --connection udpin:127.0.0.1:14550`` (listening
itself). It prints one JSON line ``{"event": "listening", "port": N}`` once its socket is open
(after its kernels are compiled or loaded: ``kernels_ready_s``), and ``{"event": "stopped",
...counters}`` at exit, on Ctrl-C and SIGTERM alike.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from pathlib import Path

from anfitsmc_ros.core.config import config_dir, load_param_file
from anfitsmc_ros.core.entry import command, freeze_heap
from anfitsmc_ros.core.events import LISTENING, STOPPED, emit_event
from anfitsmc_ros.mavlink.modes import PROFILES
from anfitsmc_ros.mavlink.sim import SimConfig, VehicleSim
from anfitsmc_ros.mavlink.sim.vehicle import warm_up

NODE_NAME = 'mavlink_vehicle_sim'
#: What the first log line promises: loading the compiled kernels from the cache takes about a
#: second; compiling them after a change of the core's sources takes this long on a busy 2-core
#: machine (measured 95 s at load 5-9).
COLD_COMPILE_ESTIMATE_S = 100


#: ``--resend-s`` bounds (s): below the lower one a lockstep step is re-sent faster than the
#: bridge can answer (a busy loop); above the upper one a lost datagram stalls the flight.
RESEND_S_RANGE = (0.01, 60.0)


def _positive_s(text: str) -> float:
    """Read a finite duration > 0 s (argparse type: argparse names the option)."""
    value = float(text)     # argparse turns the ValueError into "invalid value"
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f'{text!r}: must be a finite number of seconds > 0')
    return value


def _resend_s(text: str) -> float:
    low, high = RESEND_S_RANGE
    value = float(text)
    if not low <= value <= high:    # also refuses nan
        raise argparse.ArgumentTypeError(f'{text!r}: must be within [{low:g}, {high:g}] s')
    return value


def parser() -> argparse.ArgumentParser:
    """Build the command line; ``--ros-args --params-file F`` parses as ``--params-file F``.

    The vehicle is a plain pymavlink process, not a ROS node: of the ROS arguments it takes
    only the param file, and any other one is refused rather than silently ignored.
    """
    cli = argparse.ArgumentParser(prog=NODE_NAME, description=__doc__.split('\n')[0])
    cli.add_argument('--ros-args', action='store_true',
                     help='accepted so that `ros2 run ... --ros-args --params-file F` works')
    cli.add_argument('--params-file', help='ROS 2 param file with a mavlink_vehicle_sim section '
                                           '(default config/vehicle_sim.yaml)')
    cli.add_argument('--connection', help='override: pymavlink connection string')
    cli.add_argument('--profile', choices=PROFILES, help='override: autopilot to behave as')
    cli.add_argument('--scenario', help='override: scenario name or file')
    cli.add_argument('--duration', type=_positive_s, default=None,
                     help='stop after this many s (lockstep: of flight time, once its last '
                          'step is answered)')
    cli.add_argument('--lockstep', action='store_true',
                     help='sim time: each step waits for the setpoint answering its telemetry')
    cli.add_argument('--resend-s', type=_resend_s, default=0.2,
                     help='lockstep: re-send a step unanswered this long (s, wall clock)')
    return cli


@command(NODE_NAME)
def main(argv: list[str] | None = None) -> int:
    """``mavlink_vehicle_sim``: run the simulated vehicle until Ctrl-C (or ``--duration``)."""
    args = parser().parse_args(sys.argv[1:] if argv is None else argv)
    # Said first: a peer waiting for the first heartbeat must know why it does not come yet.
    print(f'{NODE_NAME}: loading the compiled plant and autopilot before the first heartbeat '
          f'(about 1 s from the kernel cache; up to about {COLD_COMPILE_ESTIMATE_S} s to '
          f'compile after a change of the core)', file=sys.stderr, flush=True)
    path = Path(args.params_file) if args.params_file else config_dir() / 'vehicle_sim.yaml'
    # A bad file or value is a ConfigError / ValueError, a port that cannot be opened an
    # OSError: one line and exit 2 (the command wrapper).
    params = load_param_file(path, NODE_NAME)
    for key in ('connection', 'profile', 'scenario'):
        if getattr(args, key):
            params[key] = getattr(args, key)
    config = SimConfig.from_params(params, str(path))
    started_s = time.monotonic()
    warm_up(config)
    ready_s = time.monotonic() - started_s
    sim = VehicleSim(config, lockstep=args.lockstep)
    port = sim.open()
    freeze_heap()       # no full collection over the kernels' objects mid-flight
    print(f'{NODE_NAME}: kernels ready in {ready_s:.1f} s', file=sys.stderr, flush=True)
    # SIGTERM (a supervisor, ``fly`` shutting down) ends the loop as Ctrl-C does, so the
    # counters of the run are still written.
    signal.signal(signal.SIGTERM, lambda _signum, _frame: sim.request_stop())
    emit_event(LISTENING, {'port': port, 'profile': sim.config.profile,
                           'kernels_ready_s': round(ready_s, 3)})
    try:
        if args.lockstep:
            sim.run_lockstep(args.duration, args.resend_s)
        else:
            sim.run(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        emit_event(STOPPED, sim.counters)
        sim.conn.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
