# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Real-time MAVLink flights under load: each ends on the helix or in a declared hand-back.

    python benchmarks/bench_handback.py [--runs 10] [--duration 20] [--load 2] [--router]
        [--domain-id 78]

Flies ``--runs`` real-time ``fly --mavlink --real-time`` flights (PX4 profile, attitude mode)
of the paper helix cut to ``--duration`` s with ``--load`` busy-loop processes beside them (2:
as ``stress-ng --cpu 2`` on a 2-core machine), and counts how each ended:

- on the helix: flown to the end, every phase's position RMSE within ``RATIO_GOAL`` (1.5x) of
  the lockstep twin's (``run_mavlink_twin``, which a lockstep flight equals);
- declared hand-back: the bridge handed the vehicle to the autopilot (``handed_back``, the
  stale-telemetry or real-time rule) or its stale-setpoint failsafe acted (``failsafe``), with
  the reason on /diagnostics and in its log;
- off the helix: flown to the end, not diverged, but outside 1.5x;
- not flown: the bridge gave up before flight time started (the vehicle never left the
  autopilot's hands: no heartbeat, the mode refused);
- diverged: the flight's divergence test, or any other end in flight (a child failed, a
  timeout, the link lost).

The goal (docs/HARDWARE.md, "Hand-back"): none diverges. Not part of the test suite.
"""
from __future__ import annotations

import argparse
import collections
import multiprocessing
import os
import platform
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / 'benchmarks'))

from bench_mavlink_rt import RATIO_GOAL, _burn, helix_cut  # noqa: E402

from anfitsmc_ros.core.metrics import compute_metrics  # noqa: E402
from anfitsmc_ros.core.scenario import load_scenario  # noqa: E402
from anfitsmc_ros.flight.mavlink_flight import BridgeGaveUp, fly_mavlink  # noqa: E402
from anfitsmc_ros.flight.processes import ChildFailed, child_env  # noqa: E402
from anfitsmc_ros.mavlink.twin import run_mavlink_twin  # noqa: E402

ON_HELIX, HANDED_BACK, OFF_HELIX, DIVERGED, NOT_FLOWN = (
    'on the helix', 'declared hand-back', 'off the helix', 'diverged', 'not flown')
#: The bridge's gave-up states that are a declared hand-back to the autopilot.
HANDBACK_STATES = ('handed_back', 'failsafe')


def fly_once(scenario, path: Path, output: Path, env: dict, twin: list[float],
             timeout_s: float, router: str | None) -> tuple[str, str]:
    """Fly one real-time flight; return (outcome, detail)."""
    try:
        result = fly_mavlink(scenario, path, 'anfitsmc', output, env, quiet=True,
                             mode='attitude', lockstep=False, timeout_s=timeout_s,
                             router=router)
        entry = result.metrics['anfitsmc']
    except BridgeGaveUp as err:
        if not err.flying:
            return NOT_FLOWN, str(err)
        if err.state in HANDBACK_STATES:
            return HANDED_BACK, f'{err.state}: {err.reason}'
        return DIVERGED, str(err)
    except (ChildFailed, TimeoutError, KeyError) as err:
        return DIVERGED, f'failed: {err}'
    phases = [phase['rmse_position_m'] for phase in entry['phases'][:len(twin)]]
    detail = ', '.join(f'{v:.3f} m ({v / t:.2f}x)' for v, t in zip(phases, twin))
    if entry['diverged']:
        return DIVERGED, detail
    if all(v <= RATIO_GOAL * t for v, t in zip(phases, twin)):
        return ON_HELIX, detail
    return OFF_HELIX, detail


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit status (1 when a flight diverged)."""
    cli = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    cli.add_argument('--runs', type=int, default=10, help='real-time flights')
    cli.add_argument('--duration', type=float, default=20.0, help='flight length (s)')
    cli.add_argument('--load', type=int, default=2, help='busy-loop processes beside')
    cli.add_argument('--router', action='store_true',
                     help='fly through MAVProxy between bridge and vehicle')
    cli.add_argument('--domain-id', type=int, default=78)
    args = cli.parse_args(argv)
    if args.runs < 1 or args.duration <= 0.0 or args.load < 0:
        cli.error('--runs must be >= 1, --duration > 0, --load >= 0')
    router = 'mavproxy' if args.router else None
    env = child_env(args.domain_id)
    print(f'machine: {platform.node()}, {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.1f}; {args.runs} runs, {args.duration:g} s, '
          f'{args.load} busy loops, router={router}', flush=True)
    counts: collections.Counter = collections.Counter()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = helix_cut(folder, args.duration)
        scenario = load_scenario(path)
        twin_log, _ = run_mavlink_twin(path, 'anfitsmc', 'px4', 'attitude')
        twin = [p['rmse_position_m'] for p in compute_metrics(twin_log, scenario.phases)]
        print('lockstep twin RMSE per phase: ' + ', '.join(f'{t:.3f} m' for t in twin),
              flush=True)
        for run in range(args.runs):
            burners = [multiprocessing.get_context('spawn').Process(
                target=_burn, args=(args.duration + 90.0,)) for _ in range(args.load)]
            for burner in burners:
                burner.start()
            try:
                outcome, detail = fly_once(scenario, path, folder / f'run{run}', env, twin,
                                           args.duration + 90.0, router)
            finally:
                for burner in burners:
                    burner.terminate()
                    burner.join()
            counts[outcome] += 1
            print(f'run {run}: {outcome}: {detail}; load average {os.getloadavg()[0]:.1f}',
                  flush=True)
    print(f'{args.runs} real-time flights, {args.load} busy loops: ' + ', '.join(
        f'{name} {counts[name]}'
        for name in (ON_HELIX, HANDED_BACK, OFF_HELIX, DIVERGED, NOT_FLOWN)),
        flush=True)
    return 1 if counts[DIVERGED] else 0


if __name__ == '__main__':
    sys.exit(main())
