# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``mavlink_vehicle_sim``: the simulated PX4/ArduPilot vehicle (:mod:`anfitsmc_ros.mavlink.sim`).

Run it with ``mavlink_vehicle_sim --ros-args --params-file config/vehicle_sim.yaml`` (as
``ros2 run`` and ``fly`` do) or ``python -m anfitsmc_ros.mavlink.vehicle_sim --connection
udpin:127.0.0.1:14540``. It prints one JSON line ``{"event": "listening", "port": N}`` once its
socket is open, and ``{"event": "stopped", ...counters}`` at exit.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from anfitsmc_ros.core.config import config_dir, load_param_file
from anfitsmc_ros.core.entry import command
from anfitsmc_ros.core.events import LISTENING, STOPPED, emit_event
from anfitsmc_ros.mavlink.modes import PROFILES
from anfitsmc_ros.mavlink.sim import SimConfig, VehicleSim

NODE_NAME = 'mavlink_vehicle_sim'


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
    path = Path(args.params_file) if args.params_file else config_dir() / 'vehicle_sim.yaml'
    # A bad file or value is a ConfigError / ValueError, a port that cannot be opened an
    # OSError: one line and exit 2 (the command wrapper).
    params = load_param_file(path, NODE_NAME)
    for key in ('connection', 'profile', 'scenario'):
        if getattr(args, key):
            params[key] = getattr(args, key)
    sim = VehicleSim(SimConfig.from_params(params, str(path)), lockstep=args.lockstep)
    port = sim.open()
    emit_event(LISTENING, {'port': port, 'profile': sim.config.profile})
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
