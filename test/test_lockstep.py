# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""A lockstep flight through ROS equals the ROS-free batch simulator.

The flight is ``fly``: plant_sim, reference, controller and recorder as processes. Same log,
same per-phase metrics.
"""
from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import pytest
import yaml
from numpy.testing import assert_allclose

from anfitsmc_ros.bag import read_flight_log, topic_counts
from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.controllers import load_gains
from anfitsmc_ros.core.metrics import compute_metrics, json_safe
from anfitsmc_ros.core.scenario import load_scenario
from node_harness import CONFIG, REPO


def short_paper_scenario(path, duration_s: float = 4.0):
    """Write the paper scenario cut to ``duration_s``, its disturbance onsets moved earlier.

    The onsets (5 s, 10 s) move to 1.5 s and 3 s so the short flight still meets both.
    """
    data = yaml.safe_load((CONFIG / 'scenarios' / 'paper.yaml').read_text())
    data['name'] = 'paper_short'
    data['duration_s'] = duration_s
    for term in data['disturbances']:
        term['start_s'] = {5.0: 1.5, 10.0: 3.0}[term['start_s']]
    data['phases'] = [[0.0, 1.5], [1.5, 3.0], [3.0, duration_s]]
    path.write_text(yaml.safe_dump(data))
    return path


def short_sensed_scenario(path):
    """Write the short paper scenario seen through late, noisy odometry.

    8 ms (two periods) late, with the default EKF-size noise (core.sensing).
    """
    short_paper_scenario(path)
    data = yaml.safe_load(path.read_text())
    data['name'] = 'paper_short_sensed'
    data['sensing'] = {'delay_s': 0.008, 'seed': 3}
    path.write_text(yaml.safe_dump(data))
    return path


#: The topics a simulated flight publishes once per control step.
PER_STEP_TOPICS = ('odom', 'cmd_wrench', 'cmd_attitude', 'controller/internals',
                   'plant/disturbance', 'plant/motor_speeds', 'clock')


def assert_flight_is_the_batch_flight(flight_dir, controller: str, batch_log, batch_diverged,
                                      phases) -> None:
    """Check that a fly flight (``flight_dir``: bag, metrics.json) is the batch flight.

    Every per-step topic has one message per step the batch logged (the recorder missed
    nothing and both ended at the same step), the logs are equal bit for bit and the per-phase
    metrics fly wrote are the batch simulator's.
    """
    ros_log = read_flight_log(flight_dir / 'bag')
    counts = topic_counts(flight_dir / 'bag')
    for topic in PER_STEP_TOPICS:
        assert counts['/' + topic] == len(batch_log), (topic, counts)
    assert len(ros_log) == len(batch_log)
    assert_allclose(ros_log.stamp_s, batch_log.stamp_s, rtol=0, atol=0)
    assert_allclose(ros_log.position_desired_m, batch_log.position_desired_m, rtol=0, atol=0)
    # Bit for bit: the batch loop also sees the velocity as odometry carries it (body frame),
    # doubles cross DDS unchanged, and both sides use the same conversions and the same knots.
    for name in ('position_m', 'euler_rad', 'inputs', 'k_hat', 'sigma_hat', 'surface',
                 'rotor_effectiveness', 'fault_decision', 'fault_motor'):
        assert_allclose(getattr(ros_log, name), getattr(batch_log, name), rtol=0, atol=0,
                        err_msg=name)
    written = json.loads((flight_dir / 'metrics.json').read_text())
    assert list(written) == [controller]
    assert written[controller]['diverged'] is batch_diverged
    expected = json_safe(compute_metrics(batch_log, phases))
    assert written[controller]['phases'] == expected


@pytest.mark.parametrize('make_scenario, told_delay_s',
                         [(short_paper_scenario, None), (short_sensed_scenario, None),
                          (short_sensed_scenario, 0.008)],
                         ids=['perfect_state', 'delayed_noisy_odometry', 'predicted_odometry'])
def test_lockstep_flight_through_ros_equals_the_batch_simulator(ros_env, ros_domain_id, tmp_path,
                                                                make_scenario, told_delay_s):
    scenario_file = make_scenario(tmp_path / 'short.yaml')
    out = tmp_path / 'flights'
    gains, options = None, []
    if told_delay_s is not None:
        # The controller node told the latency (fly --gains): it predicts, as the batch does.
        data = yaml.safe_load((CONFIG / 'controller.yaml').read_text())
        data['/**/controller']['ros__parameters']['allocation']['odometry_delay_s'] = \
            told_delay_s
        gains_file = tmp_path / 'told.yaml'
        gains_file.write_text(yaml.safe_dump(data))
        gains = load_gains(gains_file)
        assert gains['allocation']['odometry_delay_s'] == told_delay_s
        options = ['--gains', str(gains_file)]
    run = subprocess.run(
        [sys.executable, '-m', 'anfitsmc_ros.fly', '--scenario', str(scenario_file),
         '--domain-id', str(ros_domain_id), '--output', str(out), '--no-report', '--quiet',
         *options], env=ros_env, cwd=REPO, capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stdout + run.stderr
    assert '0 late commands' in run.stdout

    scenario = load_scenario(scenario_file)
    batch_log, diverged = run_closed_loop(scenario, 'anfitsmc', gains=gains)
    assert not diverged
    if gains is not None:
        # The prediction acted: the same odometry, other commands.
        blind_log, _ = run_closed_loop(scenario, 'anfitsmc')
        assert not (blind_log.inputs == batch_log.inputs).all()
    if scenario.sensing is not None:
        # The odometry model acted: the controller saw other states than the perfect ones.
        perfect_log, _ = run_closed_loop(dataclasses.replace(scenario, sensing=None), 'anfitsmc')
        assert not (perfect_log.position_m == batch_log.position_m).all()
    assert len(batch_log) == 1001
    assert_flight_is_the_batch_flight(out / 'anfitsmc', 'anfitsmc', batch_log, diverged,
                                      scenario.phases)
    expected = compute_metrics(batch_log, scenario.phases)
    assert len(expected) == 3
    # fly printed the same per-phase table the batch simulator prints.
    assert f'{expected[0]["rmse_position_m"]:10.4f}'.strip() in run.stdout
