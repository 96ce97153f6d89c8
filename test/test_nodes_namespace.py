# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Two vehicles on one ROS domain, one namespace each (/uav1, /uav2).

Reference, controller and plant_sim are started directly with ``-r __ns:=...``, the shipped
param files and the documented overrides. Each flies its own scenario (a different hover point)
and its own law, and neither sees the other's topics.

Lockstep needs no /clock (plant_sim waits for each command, the controller's control time is the
odometry stamp), so both plants fly lockstep; /clock is one topic for the whole domain and rclpy
cannot remap it for sim time, so no node here runs on sim time (docs/NODES.md, "Namespaces").
"""
from __future__ import annotations

import json

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.nodes import messages
from anfitsmc_ros.nodes.qos import COMMAND_QOS, DIAGNOSTICS_QOS, ODOM_QOS
from node_harness import CONFIG, PERIOD_NS, RosPeer, node_argv, start, stop

DURATION_S = 0.6
STEPS = round(DURATION_S * 1e9) // PERIOD_NS
HOVER_X_M = {'uav1': 0.0, 'uav2': 5.0}
LAW = {'uav1': 'pid', 'uav2': 'ftsmc'}


def _scenario(path, vehicle: str):
    """Hover at (x, 0, 2) from rest at (x, 0, 1.9), no disturbances, DURATION_S long."""
    data = yaml.safe_load((CONFIG / 'scenarios' / 'hover.yaml').read_text())
    x = HOVER_X_M[vehicle]
    data.update(name=f'hover_{vehicle}', duration_s=DURATION_S, disturbances=[],
                phases=[[0.0, DURATION_S]])
    data['initial_state'] = {'position_m': [x, 0.0, 1.9]}
    data['reference']['position_m'] = [x, 0.0, 2.0]
    path.write_text(yaml.safe_dump(data))
    return path


def _summary(log_path) -> dict:
    lines = [json.loads(line) for line in log_path.read_text().splitlines()
             if line.startswith('{')]
    return [line for line in lines if line.get('event') == 'summary'][-1]


def test_two_vehicles_in_two_namespaces_fly_their_own_scenarios(ros_env, ros_domain_id,
                                                                tmp_path):
    peer = RosPeer(ros_domain_id)
    odometry = {v: [] for v in HOVER_X_M}
    wrenches = {v: [] for v in HOVER_X_M}
    statuses = []
    wrench_subs = []
    for vehicle in HOVER_X_M:
        peer.node.create_subscription(Odometry, f'/{vehicle}/odom', odometry[vehicle].append,
                                      ODOM_QOS)
        wrench_subs.append(peer.node.create_subscription(
            WrenchStamped, f'/{vehicle}/cmd_wrench', wrenches[vehicle].append, COMMAND_QOS))
    peer.node.create_subscription(DiagnosticArray, '/diagnostics',
                                  lambda m: statuses.extend(m.status), DIAGNOSTICS_QOS)
    # uav2's law comes from a param file keyed like the shipped ones (any namespace).
    ftsmc = tmp_path / 'ftsmc.yaml'
    ftsmc.write_text('/**/controller:\n  ros__parameters:\n    controller_type: ftsmc\n')
    processes, plants, plant_argv = [], {}, {}
    try:
        for vehicle in HOVER_X_M:
            ns = ['-r', f'__ns:=/{vehicle}']
            scenario = _scenario(tmp_path / f'{vehicle}.yaml', vehicle)
            # Both documented override forms: node-qualified and plain, on the node's own line.
            reference = node_argv('reference', ['reference.yaml'],
                                  f'reference:scenario:={scenario}') + ns
            controller = node_argv('controller', ['vehicle.yaml', 'controller.yaml', 'fly.yaml'],
                                   *(['controller:controller_type:=pid']
                                     if vehicle == 'uav1' else [])) + ns
            if vehicle == 'uav2':
                controller += ['--params-file', str(ftsmc)]
            plant = node_argv('plant_sim', ['vehicle.yaml', 'plant_sim.yaml'],
                              f'scenario:={scenario}', 'wait_for_subscribers:=2',
                              'settle_s:=0.3') + ns
            for name, argv in (('reference', reference), ('controller', controller)):
                processes.append(start(argv, ros_env, tmp_path / f'{vehicle}_{name}.log'))
            plant_argv[vehicle] = plant
        # plant_sim waits for its odometry subscribers (controller and this peer), but nothing
        # waits for this peer to match the controllers' commands: do that before any flight
        # starts, so that on a slow machine no command flies by unseen.
        assert peer.spin_until(lambda: all(sub.get_publisher_count() == 1
                                           for sub in wrench_subs), timeout_s=60)
        for vehicle, argv in plant_argv.items():
            plants[vehicle] = start(argv, ros_env, tmp_path / f'{vehicle}_plant_sim.log')
            processes.append(plants[vehicle])
        assert peer.spin_until(lambda: all(p.poll() is not None for p in plants.values()),
                               timeout_s=180), 'the flights did not end'
        peer.spin_for(0.5)
        for vehicle, process in plants.items():
            log = tmp_path / f'{vehicle}_plant_sim.log'
            assert process.returncode == 0, log.read_text()
            summary = _summary(log)
            assert summary['scenario'] == f'hover_{vehicle}'
            assert summary['steps'] == STEPS and summary['commands'] == STEPS + 1
            assert summary['late_commands'] == summary['stale_commands'] == 0
        # Each namespace carries its own vehicle only: one answer per odometry, no crossing.
        stamps = [k * PERIOD_NS for k in range(STEPS + 1)]
        for vehicle in HOVER_X_M:
            assert [messages.time_ns(m.header.stamp) for m in odometry[vehicle]] == stamps
            assert [messages.time_ns(m.header.stamp) for m in wrenches[vehicle]] == stamps
            assert peer.node.count_publishers(f'/{vehicle}/cmd_wrench') == 1
            last = messages.odometry_to_state(odometry[vehicle][-1]).position_m
            assert abs(last[0] - HOVER_X_M[vehicle]) < 0.05 and abs(last[1]) < 0.05, last
            assert 1.85 < last[2] < 2.1, last
            # And exactly the flight the batch simulator gives for this vehicle's own scenario
            # and law: the namespace changed nothing but the names.
            batch_log, diverged = run_closed_loop(
                load_scenario(tmp_path / f'{vehicle}.yaml'), LAW[vehicle])
            assert not diverged
            np.testing.assert_allclose(last, batch_log.position_m[-1], rtol=0, atol=1e-9)
            ours = [s for s in statuses if s.name == f'/{vehicle}/controller: controller']
            assert ours and {s.hardware_id for s in ours} == {LAW[vehicle]}
            # Each node says which name it runs under and which param files applied to it.
            log = (tmp_path / f'{vehicle}_plant_sim.log').read_text()
            assert f'/{vehicle}/plant_sim: param files applied: vehicle.yaml, plant_sim.yaml' \
                in log
    finally:
        for process in processes:
            stop(process)
        peer.close()
