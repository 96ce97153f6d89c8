# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Rotor faults flown through ROS (``fly``, lockstep): the bag, the report, the batch numbers.

The plant's truth (``plant/motor_faults``) and the fault observer's estimate and decisions
(``controller/internals``) are in the bag; the report draws one against the other and names the
isolation time; a complete loss flown through ROS (on three rotors) is the batch simulator's
flight.
"""
from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

from anfitsmc_ros.bag import read_flight_log, read_motor_faults
from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.controllers import fault, load_gains
from anfitsmc_ros.core.scenario import load_scenario
from node_harness import CONFIG, REPO
from test_lockstep import assert_flight_is_the_batch_flight
from test_report import check_png

OBSERVER_GAINS = CONFIG / 'controller_fault_observer.yaml'
#: The issue's bound on the time from the onset to the decision naming the motor.
ISOLATION_S = 0.3


def short_fault_scenario(shipped: str, path: Path, duration_s: float) -> Path:
    """Write a shipped fault scenario cut to ``duration_s`` (its onset at 5 s is kept)."""
    data = yaml.safe_load((CONFIG / 'scenarios' / f'{shipped}.yaml').read_text())
    data['name'] = f'{shipped}_short'
    data['duration_s'] = duration_s
    data['phases'] = [[0.0, 5.0], [5.0, duration_s]]
    path.write_text(yaml.safe_dump(data))
    return path


def fly(ros_env, ros_domain_id, scenario_file: Path, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, '-m', 'anfitsmc_ros.fly', '--scenario', str(scenario_file),
         '--gains', str(OBSERVER_GAINS), '--domain-id', str(ros_domain_id),
         '--output', str(out), '--quiet'],
        env=ros_env, cwd=REPO, capture_output=True, text=True, timeout=600)


def test_the_observer_gains_are_the_shipped_gains_with_the_observer_on():
    shipped = load_gains()
    assert shipped['allocation']['fault_tolerance'] is False
    on = copy.deepcopy(shipped)
    on['allocation']['fault_tolerance'] = True
    assert load_gains(OBSERVER_GAINS) == on


def test_a_partial_loss_through_ros_reports_the_estimate_against_the_plant(
        ros_env, ros_domain_id, tmp_path):
    scenario_file = short_fault_scenario('motor_loss', tmp_path / 'loss.yaml', 7.0)
    out = tmp_path / 'flights'
    run = fly(ros_env, ros_domain_id, scenario_file, out)
    assert run.returncode == 0, run.stdout + run.stderr

    # The bag: the plant's truth at its first step and at the onset's, motor 1 at 0.7 from the
    # onset on; held, it gives every step's.
    bag_dir = out / 'anfitsmc' / 'bag'
    changes = read_motor_faults(bag_dir)
    log = read_flight_log(bag_dir)
    assert changes.t_s.tolist() == [0.0, 5.0]
    truth = changes.held_at(log.stamp_s)
    before = truth.t_s < 5.0
    assert np.all(truth.effectiveness[before] == 1.0)
    assert np.all(truth.effectiveness[~before] == [0.7, 1.0, 1.0, 1.0])
    assert np.all(np.isnan(truth.stuck_speed_radps))
    # The estimate converges on the truth after the onset; the others stay near 1.
    settled = log.stamp_s >= 6.0
    assert np.max(np.abs(log.rotor_effectiveness[settled] - truth.effectiveness[settled])) < 0.02

    report = json.loads((out / 'report' / 'metrics.json').read_text())
    faults = report['faults']
    assert (faults['onset_s'], faults['faulty_motor'], faults['truth']) == \
        (5.0, 1, 'effectiveness 0.7')
    assert (faults['declared'], faults['declared_motor'], faults['right_motor']) == \
        ('degraded', 1, True)
    assert 0.0 < faults['isolation_s'] <= ISOLATION_S
    assert faults['isolation_s'] == faults['declared_at_s'] - 5.0
    assert faults['final_decision'] == 'degraded' and faults['final_truth'] == [0.7, 1, 1, 1]
    assert abs(faults['final_estimate'][0] - 0.7) < 0.02
    figure = out / 'report' / 'rotor_faults.png'
    assert str(figure) in report['figures']
    check_png(figure)
    markdown = (out / 'report' / 'metrics.md').read_text()
    assert 'Plant: motor 1 at effectiveness 0.7 from 5 s (the onset).' in markdown
    assert (f"first decision **degraded, motor 1** at {faults['declared_at_s']:.3f} s; "
            f"isolation time {faults['isolation_s']:.3f} s, the faulty motor") in markdown


def test_a_complete_loss_through_ros_is_the_batch_flight_flown_on_three_rotors(
        ros_env, ros_domain_id, tmp_path):
    scenario_file = short_fault_scenario('motor_loss_complete', tmp_path / 'lost.yaml', 8.0)
    out = tmp_path / 'flights'
    run = fly(ros_env, ros_domain_id, scenario_file, out)
    batch = subprocess.run(
        [sys.executable, '-m', 'anfitsmc_ros.sim', '--scenario', str(scenario_file),
         '--gains', str(OBSERVER_GAINS), '--json'],
        env=ros_env, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert batch.returncode == 0, batch.stderr
    # The vehicle is kept (the flight on three rotors), and it is the batch simulator's flight.
    assert run.returncode == 0, run.stdout + run.stderr
    assert '0 late commands' in run.stdout
    sim_numbers = json.loads(batch.stdout)['anfitsmc']
    fly_numbers = json.loads((out / 'anfitsmc' / 'metrics.json').read_text())['anfitsmc']
    assert sim_numbers['diverged'] is False
    assert fly_numbers == sim_numbers
    scenario = load_scenario(scenario_file)
    batch_log, diverged = run_closed_loop(scenario, 'anfitsmc',
                                          gains=load_gains(OBSERVER_GAINS))
    assert not diverged
    assert_flight_is_the_batch_flight(out / 'anfitsmc', 'anfitsmc', batch_log, diverged,
                                      scenario.phases)

    # The bag: motor 1 declared lost within 0.3 s of the onset and held lost while the vehicle
    # spins, never another motor; the vehicle within 1 m of the helix from the onset on.
    log = read_flight_log(out / 'anfitsmc' / 'bag')
    decision, motor = log.fault_decision[:, 0], log.fault_motor[:, 0]
    assert np.all(decision[log.stamp_s < 5.0] == fault.NOMINAL)
    lost = np.flatnonzero(decision == fault.LOST)
    assert lost.size and 5.0 <= log.stamp_s[lost[0]] <= 5.0 + ISOLATION_S
    assert np.all(decision[lost[0]:] == fault.LOST)
    assert np.all(motor[decision != fault.NOMINAL] == 1)
    error_m = np.linalg.norm(log.position_desired_m - log.position_m, axis=1)
    assert np.max(error_m[log.stamp_s >= 5.0]) < 1.0
    # Yaw is given up: the heading turns through whole revolutions in the last second.
    yaw_rad = np.unwrap(log.euler_rad[:, 2])
    last_s = log.stamp_s >= log.stamp_s[-1] - 1.0
    assert abs(yaw_rad[last_s][-1] - yaw_rad[last_s][0]) > 4 * np.pi
    truth = read_motor_faults(out / 'anfitsmc' / 'bag')
    assert truth.t_s.tolist() == [0.0, 5.0] and truth.effectiveness[1].tolist() == [0, 1, 1, 1]
    assert log.rotor_effectiveness[-1, 0] < 0.05
    # The controller said so in its log, once, as an error naming the motor and the strategy.
    controller_log = (out / 'anfitsmc' / 'logs' / 'controller.log').read_text()
    assert controller_log.count('rotor fault observer: motor 1 lost') == 1
    assert 'the vehicle spins on the three rotors left' in controller_log
    faults = json.loads((out / 'report' / 'metrics.json').read_text())['faults']
    assert (faults['declared'], faults['declared_motor'], faults['right_motor']) == \
        ('lost', 1, True)
    assert faults['isolation_s'] == log.stamp_s[lost[0]] - 5.0
