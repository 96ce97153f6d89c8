# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Recorder throughput: messages/s and MB/s it writes with zero drops, on this machine.

    python benchmarks/bench_recorder.py [--repeats 3]

The stand-in flight publisher (test/flight_publisher.py: every topic of a flight, 8 messages a
control step) publishes over real DDS to a real ``recorder`` process (config/recorder.yaml) on
a private ROS_DOMAIN_ID; the recorder is then stopped with SIGINT and its bag compared with
what was published. Each pace (control steps per second; "burst" = a whole paper-length flight
of 5001 steps as fast as the publisher can) runs twice: with the package's publisher QoS
(nodes/qos.py) and with the publishers' history deepened to 1000, which tells drops on the
publishing side (a reliable KEEP_LAST writer overwrites samples the recorder has not yet
acknowledged) from drops in the recorder.

Printed per row (medians over the repeats): offered and recorded messages/s, MB/s (bag size
over the publishing time), the worst run's drops, and the recorder's CPU time per message
(start-up and close included, so an upper bound). Last, what a SIGKILL loses at 250 steps/s:
median and maximum steps lost over ``--kills`` runs (``--sigkill-only`` runs just that part):
steps the publisher had really sent by the kill minus those the repaired bag holds, beside the
publisher's own lag (steps a 250 Hz schedule would have sent but it had not: never published,
so not lost) and the documented bound (one flush period plus the subscription's queue_depth).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import signal
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / 'test'))

from anfitsmc_ros import bag  # noqa: E402
from conftest import _claim_domain_id  # noqa: E402  (the tests' private-domain lock)


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_once(env: dict, rate_hz: float, steps: int, workdir: Path,
             publisher_args: tuple = ()) -> dict:
    bag_dir = workdir / f'bag_{rate_hz:g}_{len(list(workdir.iterdir()))}'
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'anfitsmc_ros.nodes.recorder', '--ros-args',
         '--params-file', str(REPO / 'config' / 'recorder.yaml'),
         '-p', f'output_dir:={bag_dir}', '-p', 'use_sim_time:=true'],
        env=env, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    publisher = subprocess.run(
        [sys.executable, str(REPO / 'test' / 'flight_publisher.py'), '--steps', str(steps),
         '--rate-hz', str(rate_hz), *publisher_args], env=env, cwd=REPO, capture_output=True,
        text=True, timeout=600)
    if publisher.returncode != 0:
        recorder.kill()
        raise RuntimeError(f'publisher failed: {publisher.stderr}')
    result = json.loads(publisher.stdout.strip().splitlines()[-1])
    before = _children_cpu_s()
    recorder.send_signal(signal.SIGINT)
    recorder.wait(timeout=120)
    recorder_cpu_s = _children_cpu_s() - before
    recorded = bag.topic_counts(bag_dir)
    published = result['counts']
    total = sum(published.values())
    size_mb = sum(p.stat().st_size for p in bag_dir.iterdir()) / 1e6
    return {
        'messages': total,
        'drops': sum(max(0, n - recorded.get(t, 0)) for t, n in published.items()),
        'offered_per_s': total / result['wall_s'],
        'recorded_per_s': sum(recorded.values()) / result['wall_s'],
        'mb_per_s': size_mb / result['wall_s'],
        'bag_mb': size_mb,
        # Includes start-up and the bag's close; per message it is an upper bound.
        'cpu_us_per_msg': 1e6 * recorder_cpu_s / total,
    }


def sigkill_loss(env: dict, workdir: Path) -> dict:
    """Count the steps published before a SIGKILL of the recorder that reindex cannot bring back.

    Returns ``lost`` (steps sent by the kill, not in the repaired bag), ``lag`` (steps the
    250 Hz schedule had due but the publisher had not yet sent), the recorder's
    ``flush_s`` and ``queue_depth``.
    """
    import bisect
    import time
    import yaml
    bag_dir = workdir / f'killed_{len(list(workdir.iterdir()))}'
    config = REPO / 'config' / 'recorder.yaml'
    section = yaml.safe_load(config.read_text())['/**/recorder']['ros__parameters']
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'anfitsmc_ros.nodes.recorder', '--ros-args', '--params-file',
         str(config), '-p', f'output_dir:={bag_dir}', '-p', 'use_sim_time:=true'],
        env=env, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    publisher = subprocess.Popen(
        [sys.executable, str(REPO / 'test' / 'flight_publisher.py'), '--steps', '2000',
         '--rate-hz', '250', '--publish-times'], env=env, cwd=REPO, stdout=subprocess.PIPE,
        text=True)
    mcap = bag_dir / f'{bag_dir.name}.mcap'
    while not mcap.exists() or mcap.stat().st_size < 1_000_000:
        time.sleep(0.05)
    time.sleep(1.234)   # somewhere between two flushes
    killed_at = time.monotonic()
    recorder.kill()
    recorder.wait()
    out, _ = publisher.communicate(timeout=600)
    report = json.loads(out.strip().splitlines()[-1])
    due = int((killed_at - report['start_monotonic']) * 250) + 1
    sent = bisect.bisect_right(report['internals_sent_s'], killed_at)
    recovered = bag.reindex(bag_dir)['/controller/internals']
    return {'lost': sent - recovered, 'lag': max(0, due - sent),
            'flush_s': section['flush_period_s'], 'queue_depth': section['queue_depth']}


def _row(label: str, runs: list[dict]) -> str:
    median = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
    drops = max(r['drops'] for r in runs)
    return (f'{label:>34} {median["messages"]:8.0f} {drops:7d} {median["offered_per_s"]:10.0f} '
            f'{median["recorded_per_s"]:10.0f} {median["mb_per_s"]:6.2f} '
            f'{median["cpu_us_per_msg"]:8.1f}')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--rates', default='250,1000,2000,0',
                        help='paces in control steps per second (0 = burst)')
    parser.add_argument('--seconds', type=float, default=4.0, help='length of a paced run')
    parser.add_argument('--kills', type=int, default=5, help='SIGKILL runs')
    parser.add_argument('--sigkill-only', action='store_true',
                        help='skip the throughput rows, measure only what a SIGKILL loses')
    options = parser.parse_args()

    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(_claim_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=str(REPO), PYTHONUNBUFFERED='1')
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    print(f'machine: {platform.platform()}, {platform.processor() or platform.machine()}, '
          f'{os.cpu_count()} CPUs, Python {platform.python_version()}, '
          f'load average {os.getloadavg()[0]:.1f}')
    print(f'{"run":>34} {"messages":>8} {"drops":>7} {"offered/s":>10} {"recorded/s":>10} '
          f'{"MB/s":>6} {"CPU us/msg":>8}')
    with tempfile.TemporaryDirectory() as tmp:
        rates = [] if options.sigkill_only else options.rates.split(',')
        for rate in (float(r) for r in rates):
            steps = int(rate * options.seconds) if rate else 5001
            label = f'{rate:g} steps/s' if rate else 'burst 5001 steps'
            for publisher_args, qos in (((), 'package QoS'),
                                        (('--publisher-depth', '1000'), 'pub. depth 1000')):
                runs = [run_once(env, rate, steps, Path(tmp), publisher_args=publisher_args)
                        for _ in range(options.repeats)]
                print(_row(f'{label}, {qos}', runs), flush=True)
        losses = [sigkill_loss(env, Path(tmp)) for _ in range(options.kills)]
        steps = [loss['lost'] for loss in losses]
        first = losses[0]
        bound = int(first['flush_s'] * 250) + first['queue_depth']
        print(f'SIGKILL at 250 steps/s, flush_period_s {first["flush_s"]:g}, queue_depth '
              f'{first["queue_depth"]}, {len(steps)} kills: steps sent and lost {steps}: median '
              f'{statistics.median(steps):g} ({statistics.median(steps) / 250:.3f} s of flight), '
              f'max {max(steps)} ({max(steps) / 250:.3f} s); bound {bound} steps (one flush '
              f'period + queue_depth); publisher lag at the kill (due, not yet sent: not lost) '
              f'{[loss["lag"] for loss in losses]}; load average {os.getloadavg()[0]:.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
