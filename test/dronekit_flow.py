# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""DroneKit's standard flow against a vehicle at ``udpout:127.0.0.1:PORT``, as a child process.

connect(wait_ready=True), GUIDED, arm, simple_takeoff(ALT), watch the altitude, LAND, wait for
the disarm on the ground. Prints one JSON line of what it saw. A process of its own so that
DroneKit's ArduPilot dialect is the only one loaded in it.
"""
from __future__ import annotations

import json
import sys
import time

from dronekit import VehicleMode, connect

#: Bounds on each wait (s): generous for a loaded machine, never a verdict on speed.
WAIT_S = 120.0


def wait_for(predicate, what: str) -> None:
    deadline = time.monotonic() + WAIT_S
    while not predicate():
        if time.monotonic() > deadline:
            raise SystemExit(f'dronekit_flow: gave up waiting for {what}')
        time.sleep(0.05)


def main(port: int, altitude_m: float) -> dict:
    vehicle = connect(f'udpout:127.0.0.1:{port}', wait_ready=True, heartbeat_timeout=WAIT_S)
    seen = {'gps_fix': vehicle.gps_0.fix_type, 'heading': vehicle.heading,
            'parameters': len(vehicle.parameters), 'angle_max': vehicle.parameters['ANGLE_MAX']}
    wait_for(lambda: vehicle.is_armable, 'is_armable')
    vehicle.parameters['ANGLE_MAX'] = seen['angle_max']          # written back, REAL32
    seen['angle_max_after'] = vehicle.parameters['ANGLE_MAX']
    vehicle.mode = VehicleMode('GUIDED')
    wait_for(lambda: vehicle.mode.name == 'GUIDED', 'GUIDED')
    vehicle.armed = True
    wait_for(lambda: vehicle.armed, 'armed')
    vehicle.simple_takeoff(altitude_m)
    wait_for(lambda: vehicle.location.global_relative_frame.alt >= 0.95 * altitude_m,
             'the takeoff altitude')
    peak_m = 0.0
    end = time.monotonic() + 2.0                   # hold there a moment: no overshoot away
    while time.monotonic() < end:
        peak_m = max(peak_m, vehicle.location.global_relative_frame.alt)
        time.sleep(0.05)
    seen.update(peak_m=peak_m, home=vehicle.home_location is not None,
                heading_flying=vehicle.heading)
    vehicle.mode = VehicleMode('LAND')
    wait_for(lambda: not vehicle.armed, 'the disarm after LAND')
    # The heartbeat that says disarmed can come before the next position message: wait for the
    # position to say the vehicle is on the ground instead of reading one sent while landing.
    wait_for(lambda: abs(vehicle.location.global_relative_frame.alt) < 0.1,
             'the ground altitude after the disarm')
    seen.update(landed_alt_m=vehicle.location.global_relative_frame.alt,
                mode=vehicle.mode.name, armed=vehicle.armed)
    vehicle.close()
    return seen


if __name__ == '__main__':
    print(json.dumps(main(int(sys.argv[1]), float(sys.argv[2]))), flush=True)
