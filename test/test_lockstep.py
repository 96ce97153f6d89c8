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
from anfitsmc_ros.core.metrics import compute_metrics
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
    ros_log = read_flight_log(out / 'anfitsmc' / 'bag')
    # The recorder missed nothing: every per-step topic has one message per step.
    counts = topic_counts(out / 'anfitsmc' / 'bag')
    for topic in ('odom', 'cmd_wrench', 'cmd_attitude', 'controller/internals',
                  'plant/disturbance', 'plant/motor_speeds', 'clock'):
        assert counts['/' + topic] == 1001, counts
    assert len(ros_log) == len(batch_log) == 1001
    assert_allclose(ros_log.stamp_s, batch_log.stamp_s, rtol=0, atol=0)
    assert_allclose(ros_log.position_desired_m, batch_log.position_desired_m, rtol=0, atol=0)
    # Bit for bit: the batch loop also sees the velocity as odometry carries it (body frame),
    # doubles cross DDS unchanged, and both sides use the same conversions and the same knots.
    for name in ('position_m', 'euler_rad', 'inputs', 'k_hat', 'sigma_hat', 'surface'):
        assert_allclose(getattr(ros_log, name), getattr(batch_log, name), rtol=0, atol=0,
                        err_msg=name)

    written = json.loads((out / 'anfitsmc' / 'metrics.json').read_text())
    assert list(written) == ['anfitsmc'] and written['anfitsmc']['diverged'] is False
    expected = compute_metrics(batch_log, scenario.phases)
    assert len(written['anfitsmc']['phases']) == len(expected) == 3
    for got, want in zip(written['anfitsmc']['phases'], expected):
        assert (got['start_s'], got['end_s']) == (want['start_s'], want['end_s'])
        assert got['rmse_position_m'] == want['rmse_position_m']
        assert got['k_hat_final'] == list(want['k_hat_final'])
    # fly printed the same per-phase table the batch simulator prints.
    assert f'{expected[0]["rmse_position_m"]:10.4f}'.strip() in run.stdout
