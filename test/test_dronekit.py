# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""DroneKit flies the simulated vehicle's ArduPilot profile: its standard flow, two processes.

The vehicle runs as its command line does; DroneKit (the maintained fork ``dronekit2``, which
installs on Python 3.10+ under the import name ``dronekit``) runs ``test/dronekit_flow.py``
in a child process and reports what it saw.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

FLOW = Path(__file__).with_name('dronekit_flow.py')


def test_dronekit_standard_flow_takes_off_to_two_metres_and_lands(ros_env):
    vehicle = subprocess.Popen([sys.executable, '-m', 'anfitsmc_ros.mavlink.vehicle_sim',
                                '--connection', 'udpin:127.0.0.1:0', '--profile', 'ardupilot'],
                               env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        listening = json.loads(vehicle.stdout.readline())
        flow = subprocess.run([sys.executable, str(FLOW), str(listening['port']), '2.0'],
                              env=ros_env, capture_output=True, text=True, timeout=900)
        assert flow.returncode == 0, flow.stderr[-2000:]
        seen = json.loads(flow.stdout.splitlines()[-1])
    finally:
        vehicle.terminate()
        vehicle.communicate(timeout=60)
    assert seen['gps_fix'] >= 3 and seen['heading'] is not None and seen['home']
    assert seen['parameters'] > 20
    assert seen['angle_max'] == round(seen['angle_max']) == seen['angle_max_after']
    assert seen['peak_m'] == pytest.approx(2.0, abs=0.3)
    assert seen['mode'] == 'LAND' and seen['armed'] is False
    assert abs(seen['landed_alt_m']) < 0.1
