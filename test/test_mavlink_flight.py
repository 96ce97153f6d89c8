# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""End to end through MAVLink, real processes over DDS and UDP.

Controller node -> bridge node -> UDP loopback -> simulated PX4 -> telemetry -> bridge ->
controller.

The tracking tests fly in real time (``--real-time``): their figures depend on the machine's
load, so they carry the ``realtime`` marker and ``make test`` leaves them out (``make
test-realtime``); lockstep flights are tested in test_mavlink_lockstep.py.

Bounds are the errors measured on this 2-core machine (docs/HARDWARE.md) with a margin of
about 2x for load from other processes; the batch simulator's are far tighter because it has no
autopilot inner loop, no link and no scheduling jitter.
"""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
import yaml

from anfitsmc_ros.core.config import config_dir
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.flight.mavlink_flight import fly_mavlink


def _helix_10s(tmp_path):
    """Write the paper's helix and disturbances (the first one from 5 s), cut to 10 s."""
    data = yaml.safe_load((config_dir() / 'scenarios' / 'paper.yaml').read_text())
    data.update(name='helix_10s', duration_s=10.0, phases=[[0.0, 5.0], [5.0, 10.0]])
    data['disturbances'] = [d for d in data['disturbances'] if d['start_s'] < 10.0]
    path = tmp_path / 'helix_10s.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.realtime
@pytest.mark.parametrize('name,bounds', [
    # (rmse_m, max_m) per phase. Measured (docs/HARDWARE.md), load average 4..6 on 2 cores:
    # hover 0.34 / 1.00 (the 1 m start offset), 0.03..0.06 / 0.06..0.14;
    # helix 0.15..0.60 / 0.49..1.64, 0.05..0.22 / 0.09..0.80.
    ('hover', [(0.6, 1.3), (0.15, 0.4)]),
    ('helix', [(0.9, 2.0), (0.45, 1.2)]),
])
def test_flight_through_mavlink_tracks(name, bounds, ros_env, tmp_path):
    if name == 'hover':
        # the user's entry point: fly --mavlink, metrics.json read back
        run = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.fly', '--mavlink',
                              '--real-time', '--scenario', 'hover', '--output', str(tmp_path),
                              '--no-report', '--quiet'],
                             env=ros_env, capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, run.stdout + run.stderr
        assert 'MAVLink, real time' in run.stdout
        (tmp_path / 'anfitsmc').rename(tmp_path / 'flight')
        entry = json.loads((tmp_path / 'flight' / 'metrics.json').read_text())['anfitsmc']
    else:
        path = _helix_10s(tmp_path)
        result = fly_mavlink(load_scenario(path), path, 'anfitsmc', tmp_path / 'flight', ros_env,
                             quiet=True, lockstep=False)
        entry = result.metrics['anfitsmc']
    phases = entry['phases']
    print(json.dumps([{k: phase[k] for k in ('start_s', 'end_s', 'samples', 'rmse_position_m',
                                             'max_position_error_m')} for phase in phases]))
    assert not entry['diverged']
    for phase, (rmse_m, max_m) in zip(phases, bounds):
        assert phase['samples'] > 100          # the phase was flown, not skipped
        assert phase['rmse_position_m'] < rmse_m, phase
        assert phase['max_position_error_m'] < max_m, phase
    assert (tmp_path / 'flight' / 'metrics.json').exists()
    assert (tmp_path / 'flight' / 'bag' / 'metadata.yaml').exists()


@pytest.mark.parametrize('victim', ['mavlink_vehicle_sim', 'mavlink_bridge'])
def test_fly_mavlink_names_a_child_that_died(victim, ros_env, tmp_path):
    import os
    import signal

    from test_fly import _children
    process = subprocess.Popen(
        [sys.executable, '-m', 'anfitsmc_ros.fly', '--mavlink', '--scenario', 'hover',
         '--output', str(tmp_path / 'out'), '--no-report'],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in process.stdout:         # until flight time has started
            if 'OFFBOARD through MAVLink' in line:
                break
        module = {'mavlink_vehicle_sim': 'anfitsmc_ros.mavlink.vehicle_sim',
                  'mavlink_bridge': 'anfitsmc_ros.nodes.mavlink_bridge'}[victim]
        pids = [pid for pid, cmd in _children(process.pid).items() if f'{module} ' in cmd]
        assert len(pids) == 1, _children(process.pid)
        os.kill(pids[0], signal.SIGKILL)
        stdout, stderr = process.communicate(timeout=90)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 1, stderr
    assert 'Traceback' not in stderr, stderr
    assert (f"fly: error: child '{victim}' exited during the flight with exit code -9 "
            '(killed by SIGKILL); end of ') in stderr
    assert _children(process.pid) == {}


def test_fly_ends_at_once_with_the_bridges_reason_when_offboard_is_refused(ros_env, tmp_path):
    # A vehicle that wants a setpoint stream longer than any flight before it takes OFFBOARD:
    # the bridge's attempts (mode_attempts, stream_before_mode_s apart) are all refused.
    params = yaml.safe_load((config_dir() / 'vehicle_sim.yaml').read_text())
    params['/**/mavlink_vehicle_sim']['ros__parameters']['offboard_stream_s'] = 1.0e6
    params_file = tmp_path / 'refusing_vehicle.yaml'
    params_file.write_text(yaml.safe_dump(params))
    process = subprocess.run(
        [sys.executable, '-m', 'anfitsmc_ros.fly', '--mavlink', '--scenario', 'hover',
         '--vehicle-params', str(params_file), '--output', str(tmp_path / 'out'),
         '--no-report'],
        env=ros_env, capture_output=True, text=True, timeout=300)
    from anfitsmc_ros.fly import EXIT_BRIDGE_GAVE_UP
    assert process.returncode == EXIT_BRIDGE_GAVE_UP, process.stderr
    # Ended on the bridge's event, with its reason, not on fly's OFFBOARD wait running out
    # ("no OFFBOARD within 60 s", exit 1).
    assert 'fly: error: the MAVLink bridge gave up before the flight (offboard_refused): ' \
        in process.stderr, process.stderr
    assert 'gave up after 3 attempts' in process.stderr, process.stderr
    assert 'no OFFBOARD within' not in process.stderr and 'Traceback' not in process.stderr
    log = (tmp_path / 'out' / 'anfitsmc' / 'logs' / 'mavlink_bridge.log').read_text()
    events = [json.loads(line) for line in log.splitlines() if line.startswith('{"event"')]
    gave_up = [e for e in events if e['event'] == 'gave_up']
    assert [e['state'] for e in gave_up] == ['offboard_refused'], log
    assert not any(e['event'] == 'offboard' for e in events)
