"""Recorder throughput: messages/s and MB/s it writes with zero drops, on this machine.

    python benchmarks/bench_recorder.py [--repeats 3]

The stand-in flight publisher (test/flight_publisher.py: every topic of a flight, 7 messages a
control step) publishes over real DDS to a real ``recorder`` process on a private
ROS_DOMAIN_ID; the recorder is then stopped with SIGINT and its bag compared with what was
published. Two parts:

1. sustained: a shallow subscription queue (``--sustained-depth`` messages per topic) so no
   buffer hides a recorder that falls behind; the pace (control steps/s) rises until drops
   appear. Zero drops at a pace = the recorder keeps up with it for as long as it lasts.
2. burst: the shipped config (config/recorder.yaml, deep queue), a whole paper-length flight
   (5001 steps) published as fast as the publisher can: the queue absorbs what the recorder
   cannot write at once, the drain after SIGINT writes the rest.

Printed per row (medians over the repeats): offered messages/s, recorded messages/s and MB/s
(bag size over the publishing time), the worst run's drops, and the recorder's CPU time per
message (start-up and close included, so an upper bound).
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
             queue_depth: int | None = None) -> dict:
    bag_dir = workdir / f'bag_{rate_hz:g}_{len(list(workdir.iterdir()))}'
    depth = ['-p', f'queue_depth:={queue_depth}'] if queue_depth else []
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'anfitsmc_ros.nodes.recorder', '--ros-args',
         '--params-file', str(REPO / 'config' / 'recorder.yaml'),
         '-p', f'output_dir:={bag_dir}', '-p', 'use_sim_time:=true', *depth],
        env=env, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    publisher = subprocess.run(
        [sys.executable, str(REPO / 'test' / 'flight_publisher.py'), '--steps', str(steps),
         '--rate-hz', str(rate_hz)], env=env, cwd=REPO, capture_output=True, text=True,
        timeout=600)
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


def _row(label: str, runs: list[dict]) -> str:
    median = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
    drops = max(r['drops'] for r in runs)
    return (f'{label:>24} {median["messages"]:8.0f} {drops:7d} {median["offered_per_s"]:10.0f} '
            f'{median["recorded_per_s"]:10.0f} {median["mb_per_s"]:6.2f} '
            f'{median["cpu_us_per_msg"]:8.1f}')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--rates', default='250,500,1000,1500,2000',
                        help='sustained paces in control steps per second')
    parser.add_argument('--seconds', type=float, default=4.0, help='length of a sustained run')
    parser.add_argument('--sustained-depth', type=int, default=200,
                        help='subscription depth (messages per topic) in the sustained part')
    options = parser.parse_args()

    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(_claim_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=str(REPO), PYTHONUNBUFFERED='1')
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    print(f'machine: {platform.platform()}, {platform.processor() or platform.machine()}, '
          f'{os.cpu_count()} CPUs, Python {platform.python_version()}, '
          f'load average {os.getloadavg()[0]:.1f}')
    print(f'{"run":>24} {"messages":>8} {"drops":>7} {"offered/s":>10} {"recorded/s":>10} '
          f'{"MB/s":>6} {"CPU us/msg":>8}')
    with tempfile.TemporaryDirectory() as tmp:
        for rate in (float(r) for r in options.rates.split(',')):
            runs = [run_once(env, rate, int(rate * options.seconds), Path(tmp),
                             options.sustained_depth) for _ in range(options.repeats)]
            print(_row(f'sustained {rate:g} steps/s', runs), flush=True)
        runs = [run_once(env, 0.0, 5001, Path(tmp)) for _ in range(options.repeats)]
        print(_row('burst 5001 steps unpaced', runs), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
