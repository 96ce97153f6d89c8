# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""MAVLink bridge: command -> packet latency (p50, p99) at 250 Hz and the bridge's CPU use.

    python benchmarks/bench_bridge.py [--seconds 10] [--rate 250]

Two measurements, each against a UDP peer on loopback that plays the autopilot (it sends a PX4
HEARTBEAT once a second and timestamps every SET_ATTITUDE_TARGET it receives):

1. ``link``: ``MavlinkLink.submit()`` called at the rate -> the packet in the peer's socket.
   The MAVLink part alone: build, encode, write.
2. ``node``: ``cmd_wrench`` + ``cmd_attitude`` published over DDS by a test node -> the packet.
   The whole bridge process (``python -m anfitsmc_ros.nodes.mavlink_bridge``) on a private
   ROS_DOMAIN_ID; its CPU use (user + system time over the run, from /proc) is the share of
   one core it took to carry the stream, its telemetry and heartbeats.

Both clocks are this process's ``time.monotonic_ns`` (peer and publisher live here). Printed:
p50, p99 and max latency (ms), packets matched, CPU share, and the machine.
"""
from __future__ import annotations

import argparse
import os
import platform
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / 'test'))

import anfitsmc_ros.mavlink  # noqa: E402,F401
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from anfitsmc_ros.core.config import config_dir, load_param_file  # noqa: E402
from anfitsmc_ros.mavlink.config import LinkConfig  # noqa: E402
from anfitsmc_ros.mavlink.link import MavlinkLink  # noqa: E402
from conftest import _claim_domain_id  # noqa: E402  (the tests' private-domain lock)

WEIGHT_N = 2.0 * 9.81
HOVER_THRUST = 0.5           # config/mavlink_bridge.yaml setpoint.hover_thrust
STEPS_CODED = 1000           # the command's step number rides in its thrust (mod 1000)


def thrust_of(step: int) -> float:
    """Return a thrust (N) whose normalised value tells the step.

    The normalised value is 0.25 + 0.5 * (step % 1000) / 1000.
    """
    return WEIGHT_N / HOVER_THRUST * (0.25 + 0.5 * (step % STEPS_CODED) / STEPS_CODED)


def step_of(thrust: float) -> int:
    return int(round((thrust - 0.25) / 0.5 * STEPS_CODED)) % STEPS_CODED


class AutopilotPeer:
    """A UDP socket that answers as a PX4 heartbeat source and timestamps setpoints."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.sock.settimeout(0.1)
        self.port = self.sock.getsockname()[1]
        self.arrivals_ns: list[int] = []
        self.address = None
        self._mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self._heartbeat = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 3, 3).pack(self._mav)
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        next_heartbeat = 0.0
        while self._running:
            try:
                data, address = self.sock.recvfrom(65535)
                now_ns = time.monotonic_ns()
            except socket.timeout:
                data = b''
            else:
                self.address = address
                for msg in self._parser.parse_buffer(data) or []:
                    if msg.get_type() == 'SET_ATTITUDE_TARGET':
                        self.arrivals_ns.append((step_of(msg.thrust), now_ns))
            if self.address and time.monotonic() >= next_heartbeat:
                next_heartbeat = time.monotonic() + 1.0
                self.sock.sendto(self._heartbeat, self.address)

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=1.0)
        self.sock.close()


def _paced(rate_hz: float, seconds: float, action) -> list[int]:
    """Call ``action(step)`` at ``rate_hz`` for ``seconds``; the monotonic ns of each call."""
    period_ns = int(1e9 / rate_hz)
    sent = []
    next_ns = time.monotonic_ns()
    for step in range(int(seconds * rate_hz)):
        while time.monotonic_ns() < next_ns:
            time.sleep(max(0.0, (next_ns - time.monotonic_ns()) / 1e9 - 0.0002))
        sent.append(time.monotonic_ns())
        action(step)
        next_ns += period_ns
    return sent


def _latencies(sent_ns: list[int], arrivals: list[tuple[int, int]]) -> np.ndarray:
    """Latency (ms) of each command whose packet arrived, matched by the coded step."""
    pending: dict[int, list[int]] = {}
    for step, t_ns in enumerate(sent_ns):
        pending.setdefault(step % STEPS_CODED, []).append(t_ns)
    latency = []
    for code, t_ns in arrivals:
        queue = pending.get(code)
        while queue and t_ns - queue[0] > 0.5e9 * STEPS_CODED / 250 / 2:
            queue.pop(0)             # a command whose packet never came
        if queue:
            latency.append((t_ns - queue.pop(0)) / 1e6)
    return np.asarray(latency)


def _row(label: str, latency_ms: np.ndarray, offered: int, extra: str = '') -> None:
    print(f'{label:6s} p50 {np.percentile(latency_ms, 50):7.3f} ms  p99 '
          f'{np.percentile(latency_ms, 99):7.3f} ms  max {latency_ms.max():7.3f} ms  '
          f'{len(latency_ms)}/{offered} packets{extra}')


def bench_link(rate_hz: float, seconds: float) -> np.ndarray:
    peer = AutopilotPeer()
    params = load_param_file(config_dir() / 'mavlink_bridge.yaml', 'mavlink_bridge')
    params['connection'] = f'udpout:127.0.0.1:{peer.port}'
    link = MavlinkLink(LinkConfig.from_params(params, 2.0, 9.81))
    link.open()
    try:
        deadline = time.monotonic() + 5.0
        while link.flavour is None and time.monotonic() < deadline:
            time.sleep(0.01)
        if link.flavour is None:
            raise RuntimeError('the link never saw the peer heartbeat')
        q = np.array([1.0, 0.0, 0.0, 0.0])
        torque = np.zeros(3)
        sent = _paced(rate_hz, seconds, lambda step: link.submit(thrust_of(step), torque, q))
        time.sleep(0.2)
        latency = _latencies(sent, peer.arrivals_ns)
        _row('link', latency, len(sent))
        return latency
    finally:
        link.close()
        peer.close()


def _cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def bench_node(rate_hz: float, seconds: float) -> tuple[np.ndarray, float]:
    from geometry_msgs.msg import QuaternionStamped, WrenchStamped
    from node_harness import RosPeer

    from anfitsmc_ros.nodes.qos import COMMAND_QOS
    domain = _claim_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(REPO), env.get('PYTHONPATH', '')]))
    peer = AutopilotPeer()
    bridge = subprocess.Popen(
        [sys.executable, '-m', 'anfitsmc_ros.nodes.mavlink_bridge', '--ros-args',
         '--params-file', str(config_dir() / 'mavlink_bridge.yaml'),
         '-p', f'mavlink_bridge:connection:=udpout:127.0.0.1:{peer.port}'],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ros = RosPeer(domain, 'bench_bridge')
    try:
        wrench_pub = ros.node.create_publisher(WrenchStamped, 'cmd_wrench', COMMAND_QOS)
        attitude_pub = ros.node.create_publisher(QuaternionStamped, 'cmd_attitude', COMMAND_QOS)
        ready = ros.spin_until(lambda: wrench_pub.get_subscription_count() > 0
                               and attitude_pub.get_subscription_count() > 0
                               and peer.address is not None, 30.0)
        if not ready:
            raise RuntimeError('the bridge did not come up')
        time.sleep(1.5)                       # heartbeat seen, telemetry requests done

        def publish(step: int):
            wrench, attitude = WrenchStamped(), QuaternionStamped()
            wrench.header.stamp.sec = attitude.header.stamp.sec = 1 + step // 250
            wrench.header.stamp.nanosec = attitude.header.stamp.nanosec = (step % 250) * 4_000_000
            wrench.wrench.force.z = thrust_of(step)
            attitude.quaternion.w = 1.0
            wrench_pub.publish(wrench)
            attitude_pub.publish(attitude)

        peer.arrivals_ns.clear()
        cpu0, wall0 = _cpu_s(bridge.pid), time.monotonic()
        sent = _paced(rate_hz, seconds, publish)
        time.sleep(0.3)
        cpu_share = (_cpu_s(bridge.pid) - cpu0) / (time.monotonic() - wall0)
        latency = _latencies(sent, peer.arrivals_ns)
        _row('node', latency, len(sent), f'  bridge CPU {100 * cpu_share:5.1f} % of one core')
        return latency, cpu_share
    finally:
        ros.close()
        bridge.send_signal(2)
        try:
            bridge.wait(10)
        except subprocess.TimeoutExpired:
            bridge.kill()
        peer.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--rate', type=float, default=250.0)
    args = parser.parse_args()
    print(f'machine: {platform.platform()}, {platform.processor() or platform.machine()}, '
          f'{os.cpu_count()} CPUs, Python {platform.python_version()}, load '
          f'{os.getloadavg()[0]:.2f}')
    print(f'{args.rate:g} Hz for {args.seconds:g} s, SET_ATTITUDE_TARGET over UDP loopback')
    link = bench_link(args.rate, args.seconds)
    node, cpu = bench_node(args.rate, args.seconds)
    print(f'median of both: link p50 {statistics.median(link.tolist()):.3f} ms, '
          f'node p50 {statistics.median(node.tolist()):.3f} ms, bridge CPU {100 * cpu:.1f} %')
    return 0


if __name__ == '__main__':
    sys.exit(main())
