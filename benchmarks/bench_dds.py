# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Fast DDS timing with and without the package's profile (config/fastdds.xml).

    python benchmarks/bench_dds.py [--runs 6] [--domain-id N]

A reader process (a reliable subscription, as the recorder's) runs throughout; for each run a
writer process starts, creates a reliable publisher and times (1) how long after the
publisher's creation the reader is matched (discovery of a node started after the others, as
plant_sim is) and (2) how long ``wait_for_all_acked`` takes after 200 samples at 1 kHz (what
plant_sim and the controller wait at the end of a flight). Runs alternate the default timing
and the profile (both processes with it, as fly starts them), each on a fresh
ROS_DOMAIN_ID pair with localhost discovery. Prints every run and the medians.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from anfitsmc_ros.core.config import config_dir  # noqa: E402

READER = r"""
import sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64
rclpy.init()
node = rclpy.create_node('bench_dds_reader')
node.create_subscription(Float64, 'bench_dds', lambda _msg: None,
                         QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
print('ready', flush=True)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.1)
"""

WRITER = r"""
import json, time, rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64
rclpy.init()
node = rclpy.create_node('bench_dds_writer')
publisher = node.create_publisher(Float64, 'bench_dds', QoSProfile(
    depth=1000, reliability=ReliabilityPolicy.RELIABLE))
created = time.monotonic()
while publisher.get_subscription_count() < 1:
    rclpy.spin_once(node, timeout_sec=0.005)
matched_s = time.monotonic() - created
for k in range(200):
    publisher.publish(Float64(data=float(k)))
    time.sleep(0.001)
sent = time.monotonic()
acked = publisher.wait_for_all_acked(Duration(seconds=10))
print(json.dumps({'matched_s': matched_s, 'acked_s': time.monotonic() - sent, 'acked': acked}))
"""


def one_run(domain_id: int, profile: bool) -> dict:
    """Start a reader, then a writer; the writer's timings."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    env.pop('FASTDDS_DEFAULT_PROFILES_FILE', None)
    if profile:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(config_dir() / 'fastdds.xml')
    reader = subprocess.Popen([sys.executable, '-c', READER, '30'], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        reader.stdout.readline()        # its subscription exists
        time.sleep(1.0)                 # past its initial announcements: periodic ones only
        writer = subprocess.run([sys.executable, '-c', WRITER], env=env, capture_output=True,
                                text=True, timeout=60)
        if writer.returncode != 0:
            raise RuntimeError(f'writer failed: {writer.stderr.strip()[-400:]}')
        return json.loads(writer.stdout.splitlines()[-1])
    finally:
        reader.kill()
        reader.wait()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=6, help='runs of each kind (default 6)')
    parser.add_argument('--domain-id', type=int, default=150,
                        help='first ROS_DOMAIN_ID used (one per run; default 150)')
    args = parser.parse_args(argv)
    print(f'{platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}; '
          f'load average {os.getloadavg()[0]:.2f}')
    results: dict[str, list[dict]] = {'default': [], 'profile': []}
    domain = args.domain_id
    for _ in range(args.runs):
        for kind in results:
            result = one_run(domain, kind == 'profile')
            domain += 1
            results[kind].append(result)
            print(f'{kind:8s} matched after {result["matched_s"]:.3f} s, acknowledged after '
                  f'{result["acked_s"]:.3f} s{"" if result["acked"] else " (NOT all acked)"}',
                  flush=True)
    for kind, runs in results.items():
        print(f'{kind:8s} median: matched {statistics.median(r["matched_s"] for r in runs):.3f} '
              f's (max {max(r["matched_s"] for r in runs):.3f}), acknowledged '
              f'{statistics.median(r["acked_s"] for r in runs):.3f} s '
              f'(max {max(r["acked_s"] for r in runs):.3f})')
    print(f'load average {os.getloadavg()[0]:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
