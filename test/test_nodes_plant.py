# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""plant_sim as a real process, with a test node playing the controller over DDS."""
from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, WrenchStamped
from nav_msgs.msg import Odometry
from numpy.testing import assert_allclose
from rosgraph_msgs.msg import Clock

from anfitsmc_ros.core.plant import make_plant
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.core.types import Command
from anfitsmc_ros.core.vehicle import load_vehicle
from anfitsmc_ros.nodes import messages
from anfitsmc_ros.nodes.qos import CLOCK_QOS, COMMAND_QOS, DIAGNOSTICS_QOS, ODOM_QOS, \
    PLANT_DATA_QOS
from node_harness import CONFIG, PERIOD_NS, RosPeer, node_argv, start, stop

STEPS = 50
SKIPPED = {7}          # odometry the test controller leaves unanswered


def _scenario(path):
    """Load the paper scenario cut to 0.2 s (50 steps), with its disturbances from 0.1 s."""
    data = yaml.safe_load((CONFIG / 'scenarios' / 'paper.yaml').read_text())
    data['duration_s'] = STEPS * PERIOD_NS / 1e9
    for term in data['disturbances']:
        term['start_s'] = 0.1
    data['phases'] = [[0.0, data['duration_s']]]
    path.write_text(yaml.safe_dump(data))
    return path


def _inputs(k: int) -> np.ndarray:
    """Return the test controller's command for step k: near hover, a bit different each step."""
    return np.array([19.62 + 0.5 * np.sin(0.3 * k), 0.002 * np.cos(k), -0.001 * k / STEPS, 1e-4])


class ControllerPeer(RosPeer):
    def __init__(self, domain_id: int, skipped=frozenset()):
        super().__init__(domain_id)
        self.skipped = skipped
        self.odometry: list[Odometry] = []
        self.clock: list[int] = []
        self.disturbance: list[AccelStamped] = []
        self.cmd_pub = self.node.create_publisher(WrenchStamped, 'cmd_wrench', COMMAND_QOS)
        self.node.create_subscription(Odometry, 'odom', self._on_odometry, ODOM_QOS)
        self.node.create_subscription(Clock, '/clock',
                                      lambda m: self.clock.append(messages.time_ns(m.clock)),
                                      CLOCK_QOS)
        self.node.create_subscription(AccelStamped, 'plant/disturbance', self.disturbance.append,
                                      PLANT_DATA_QOS)
        self.diagnostics: list[DiagnosticArray] = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append,
                                      DIAGNOSTICS_QOS)

    def _on_odometry(self, msg: Odometry) -> None:
        self.odometry.append(msg)
        t_ns = messages.time_ns(msg.header.stamp)
        k = t_ns // PERIOD_NS
        if k in self.skipped:
            return
        u = _inputs(k)
        command = Command(thrust_n=u[0], torque_nm=u[1:], attitude_wxyz=np.array([1.0, 0, 0, 0]))
        self.cmd_pub.publish(messages.command_to_wrench(command, t_ns))


def _summary(log_path) -> dict:
    lines = [json.loads(line) for line in log_path.read_text().splitlines()
             if line.startswith('{')]
    summaries = [line for line in lines if line.get('event') == 'summary']
    assert len(summaries) == 1, log_path.read_text()
    return summaries[0]


@pytest.fixture
def plant_run(ros_env, ros_domain_id, tmp_path):
    processes = []

    def run(peer: ControllerPeer, *params: str) -> dict:
        log = tmp_path / f'plant{len(processes)}.log'
        process = start(node_argv('plant_sim', ['vehicle.yaml', 'plant_sim.yaml'],
                                  f'plant_sim:scenario:={_scenario(tmp_path / "s.yaml")}',
                                  'plant_sim:settle_s:=0.2', *params), ros_env, log)
        processes.append(process)
        assert peer.spin_until(lambda: process.poll() is not None, timeout_s=120), \
            log.read_text()
        assert process.returncode == 0, log.read_text()
        peer.spin_for(0.2)
        return _summary(log)
    yield run
    for process in processes:
        stop(process)


def test_lockstep_steps_the_core_plant_with_each_command_and_counts_a_late_one(
        ros_domain_id, plant_run, tmp_path):
    peer = ControllerPeer(ros_domain_id, SKIPPED)
    try:
        summary = plant_run(peer, 'plant_sim:command_timeout_s:=0.3')
    finally:
        peer.close()
    assert summary['mode'] == 'lockstep'
    assert summary['late_commands'] == len(SKIPPED)
    assert summary['steps'] == STEPS and summary['commands'] == STEPS + 1 - len(SKIPPED)
    stamps = [messages.time_ns(m.header.stamp) for m in peer.odometry]
    assert stamps == [k * PERIOD_NS for k in range(STEPS + 1)]
    assert peer.clock == stamps
    # Independent: the core plant stepped with the same commands, the skipped one held.
    plant = make_plant(load_scenario(tmp_path / 's.yaml'), load_vehicle())
    held = None
    for k, msg in enumerate(peer.odometry):
        got = messages.odometry_to_state(msg)
        want = plant.state()
        assert_allclose(got.position_m, want.position_m, rtol=0, atol=1e-12)
        assert_allclose(got.velocity_mps, want.velocity_mps, rtol=0, atol=1e-12)
        assert_allclose(got.quaternion_wxyz, want.quaternion_wxyz, rtol=0, atol=0)
        assert_allclose(got.body_rates_radps, want.body_rates_radps, rtol=0, atol=0)
        if k < STEPS:
            held = held if k in SKIPPED else _inputs(k)
            plant.step(held, PERIOD_NS)
    # The lumped disturbance is published with the state it acts on (zero before 0.1 s).
    accel = [[m.accel.linear.x, m.accel.angular.z] for m in peer.disturbance]
    # Its linear part acts in the world frame, and the message says so.
    assert {m.header.frame_id for m in peer.disturbance} == {messages.WORLD_FRAME}
    assert len(accel) == STEPS + 1
    assert np.all(np.array(accel[:25]) == 0.0) and np.any(np.array(accel[25:]) != 0.0)


def test_diagnostics_carry_the_node_clock_and_the_fully_qualified_name(ros_domain_id,
                                                                       plant_run):
    peer = ControllerPeer(ros_domain_id)
    try:
        plant_run(peer, 'plant_sim:diagnostics_period_s:=0.05')
    finally:
        peer.close()
    ours = [(array.header.stamp, status) for array in peer.diagnostics
            for status in array.status if status.name == '/plant_sim: plant_sim']
    assert ours and ours[-1][1].message.startswith('finished')
    # Not on sim time: stamped with the wall clock like every other node, not with t_k.
    for stamp, _ in ours:
        assert abs(messages.time_ns(stamp) / 1e9 - time.time()) < 120.0


def test_real_time_reports_latency_and_missed_periods(ros_domain_id, plant_run):
    skipped = {5, 10, 15, 20, 25}
    peer = ControllerPeer(ros_domain_id, skipped)
    try:
        summary = plant_run(peer, 'plant_sim:lockstep:=false')
    finally:
        peer.close()
    assert summary['mode'] == 'real_time' and summary['steps'] == STEPS
    assert summary['missed_periods'] >= len(skipped)
    # How many answers come in time depends on the machine's load (none on a loaded one), so
    # the figures are held to their structure: counted answers only, ordered quantiles.
    assert 0 <= summary['commands'] <= STEPS + 1 - len(skipped)
    p50, p99, worst = (summary[f'latency_{k}_ms'] for k in ('p50', 'p99', 'max'))
    if summary['commands']:
        assert 0.0 < p50 <= p99 <= worst
    else:
        assert p50 is None and p99 is None and worst is None
    assert [messages.time_ns(m.header.stamp) for m in peer.odometry] == \
        [k * PERIOD_NS for k in range(STEPS + 1)]


def test_no_subscriber_before_the_start_timeout_exits_3(ros_env, tmp_path):
    log = tmp_path / 'plant.log'
    process = start(node_argv('plant_sim', ['vehicle.yaml', 'plant_sim.yaml'],
                              f'plant_sim:scenario:={_scenario(tmp_path / "s.yaml")}',
                              'plant_sim:start_timeout_s:=0.5'), ros_env, log)
    assert process.wait(timeout=60) == 3
    assert '0 of 1 odom subscribers' in log.read_text()


def test_bad_scenario_exits_2_naming_the_file_and_key(ros_env, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(_scenario(tmp_path / 's.yaml').read_text().replace('physics_dt_s: 0.001',
                                                                      'physics_dt_s: -1.0'))
    log = tmp_path / 'plant.log'
    process = start(node_argv('plant_sim', ['vehicle.yaml', 'plant_sim.yaml'],
                              f'plant_sim:scenario:={bad}'), ros_env, log)
    assert process.wait(timeout=60) == 2
    text = log.read_text()
    assert str(bad) in text and 'physics_dt_s' in text


def test_summary_line_is_strict_json_without_nan(capsys):
    from anfitsmc_ros.core.events import SUMMARY, emit_event
    from anfitsmc_ros.nodes.plant_sim import latency_stats
    emit_event(SUMMARY, {'steps': 3, **latency_stats([])})
    line = capsys.readouterr().out.strip()
    assert 'NaN' not in line
    record = json.loads(line, parse_constant=lambda name: pytest.fail(f'{name} in {line}'))
    assert record == {'event': 'summary', 'steps': 3, 'latency_p50_ms': None,
                      'latency_p99_ms': None, 'latency_max_ms': None}


@pytest.mark.parametrize('sig, code', [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_flight_stopped_midway_prints_its_summary_and_does_not_exit_0(ros_env, tmp_path,
                                                                        sig, code):
    # No controller: each lockstep step waits out its command timeout, so the flight is
    # still under way when the signal comes, whatever the machine's load.
    log = tmp_path / 'plant.log'
    process = start(node_argv('plant_sim', ['vehicle.yaml', 'plant_sim.yaml'],
                              f'plant_sim:scenario:={_scenario(tmp_path / "s.yaml")}',
                              'plant_sim:wait_for_subscribers:=0',
                              'plant_sim:command_timeout_s:=0.5',
                              'plant_sim:progress_period_s:=0.1'), ros_env, log)
    try:
        deadline = time.monotonic() + 120.0
        while '"progress"' not in log.read_text():
            assert process.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        process.send_signal(sig)
        assert process.wait(timeout=60) == code, log.read_text()
    finally:
        stop(process)
    summary = _summary(log)
    assert summary['interrupted'] is True
    assert summary['t_s'] < summary['duration_s']
    assert 'interrupted at t =' in log.read_text()
