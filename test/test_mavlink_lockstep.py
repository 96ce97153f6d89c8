# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Lockstep MAVLink flights: repeatable, load-independent, and equal to the batch twin.

Real processes: controller and bridge over DDS, the bridge and the vehicle sim over UDP
loopback, the recorder's bag read back. The twin (``sim --autopilot``) is the same closed loop
in one process (anfitsmc_ros/mavlink/twin.py).
"""
from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from anfitsmc_ros.bag import read_flight_log
from anfitsmc_ros.core.config import config_dir
from anfitsmc_ros.core.metrics import compute_metrics
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.flight.mavlink_flight import fly_mavlink
from anfitsmc_ros.mavlink.twin import run_mavlink_twin

REPO = Path(__file__).resolve().parents[1]
#: The lockstep flight and the twin differ only by float arithmetic order, never by time.
TOLERANCE_M = 1e-6


def _helix_cut(tmp_path, duration_s: float = 3.5):
    """Write the paper's helix cut to ``duration_s`` (before the first disturbance), two phases."""
    data = yaml.safe_load((config_dir() / 'scenarios' / 'paper.yaml').read_text())
    data.update(name='helix_cut', duration_s=duration_s,
                phases=[[0.0, duration_s / 2], [duration_s / 2, duration_s]])
    path = tmp_path / 'helix_cut.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _fly(path, tmp_path, name, env, **kwargs):
    result = fly_mavlink(load_scenario(path), path, 'anfitsmc', tmp_path / name, env,
                         quiet=True, timeout_s=120.0, **kwargs)
    return result, (tmp_path / name / 'metrics.json').read_text()


def _assert_equals_twin(result, path, profile, mode):
    flown = read_flight_log(result.bag_dir)
    twin, diverged = run_mavlink_twin(path, 'anfitsmc', profile, mode)
    assert not diverged
    assert len(flown) == len(twin) == 3.5 * 250 + 1
    np.testing.assert_array_equal(flown.stamp_s, twin.stamp_s)
    np.testing.assert_allclose(flown.position_m, twin.position_m, rtol=0, atol=TOLERANCE_M)
    scenario = load_scenario(path)
    flown_phases = result.metrics['anfitsmc']['phases']
    for got, want in zip(flown_phases, compute_metrics(twin, scenario.phases)):
        assert abs(got['rmse_position_m'] - want['rmse_position_m']) < TOLERANCE_M, (got, want)


@pytest.fixture(scope='module')
def quiet_flight(tmp_path_factory):
    """Return the helix cut flown once (PX4, attitude): ``(scenario, result, metrics.json)``.

    Flown once for the tests that compare another flight of it with this one.
    """
    from conftest import _claim_domain_id
    tmp_path = tmp_path_factory.mktemp('quiet_flight')
    env = dict(os.environ, ROS_DOMAIN_ID=str(_claim_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1',
               PYTHONPATH=os.pathsep.join(filter(None, [str(REPO),
                                                        os.environ.get('PYTHONPATH')])))
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    path = _helix_cut(tmp_path)
    result, metrics_json = _fly(path, tmp_path, 'quiet', env)
    return path, result, metrics_json


def test_lockstep_mavlink_is_repeatable_and_equals_the_twin(quiet_flight, ros_env, tmp_path):
    path, first, first_json = quiet_flight
    _, second_json = _fly(path, tmp_path, 'second', ros_env)
    assert first_json == second_json
    _assert_equals_twin(first, path, 'px4', 'attitude')


def _burn(seconds: float) -> None:
    import time
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def test_lockstep_mavlink_under_load_is_the_same_flight(quiet_flight, ros_env, tmp_path):
    path, _, quiet_json = quiet_flight
    # A CPU-burning process beside the flight, bounded in time (it ends by itself).
    burner = multiprocessing.get_context('spawn').Process(target=_burn, args=(120.0,))
    burner.start()
    try:
        _, loaded_json = _fly(path, tmp_path, 'loaded', ros_env)
        assert burner.is_alive()        # the load really ran for the whole flight
    finally:
        burner.terminate()
        burner.join()
    assert loaded_json == quiet_json


@pytest.mark.parametrize('profile,mode', [('ardupilot', 'attitude'), ('px4', 'rates')])
def test_lockstep_mavlink_equals_the_twin(profile, mode, ros_env, tmp_path):
    path = _helix_cut(tmp_path)
    result, _ = _fly(path, tmp_path, 'flight', ros_env, profile=profile, mode=mode)
    _assert_equals_twin(result, path, profile, mode)


def test_sim_cli_flies_the_twin(tmp_path):
    path = _helix_cut(tmp_path)
    positions = tmp_path / 'positions.npz'
    run = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.sim', '--scenario', str(path),
                          '--autopilot', 'px4', '--bridge-mode', 'actuator', '--json',
                          '--positions', str(positions)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    phases = json.loads(run.stdout)['anfitsmc']['phases']
    twin, _ = run_mavlink_twin(path, 'anfitsmc', 'px4', 'actuator')
    want = compute_metrics(twin, load_scenario(path).phases)
    assert [p['rmse_position_m'] for p in phases] == [p['rmse_position_m'] for p in want]
    # the twin is the MAVLink loop, not the batch simulator's direct one
    direct = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.sim', '--scenario', str(path),
                             '--json'], capture_output=True, text=True, timeout=120)
    assert json.loads(direct.stdout)['anfitsmc']['phases'][0]['rmse_position_m'] != \
        phases[0]['rmse_position_m']
    assert np.load(positions)['anfitsmc_position_m'].shape == (len(twin), 3)


@pytest.mark.parametrize('profile', ['px4', 'ardupilot'])
def test_lockstep_mavlink_through_mavproxy_equals_the_twin(profile, ros_env, tmp_path):
    # MAVProxy between bridge and vehicle, as on a companion computer: it forwards the frames
    # unchanged and adds its own traffic (GCS heartbeats, stream and parameter requests; an
    # ArduPilot streams what it is asked for), which must not change a single step.
    path = _helix_cut(tmp_path)
    result, _ = _fly(path, tmp_path, 'routed', ros_env, profile=profile, router='mavproxy')
    _assert_equals_twin(result, path, profile, 'attitude')
    routed = tmp_path / 'routed'
    assert (routed / 'mav.tlog').stat().st_size > 0       # the router really carried it
    assert 'mavlink_router.log' in {p.name for p in (routed / 'logs').iterdir()}
