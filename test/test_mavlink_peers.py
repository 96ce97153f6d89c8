# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Independent MAVLink peers against the simulated vehicle: MAVSDK and MAVProxy.

The vehicle is its command line (a real process, ``python -m anfitsmc_ros.mavlink.vehicle_sim``);
MAVSDK is its own ``mavsdk_server`` (C++, over gRPC) as a PX4 offboard client; MAVProxy is the
ground station and router. Every wait has a generous bound: verdicts are about what arrives,
never about how fast.
"""
from __future__ import annotations

import asyncio
import json
import math
import queue
import socket
import subprocess
import sys
import threading
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

WAIT_S = 60.0


def stop_mavproxy(proc: subprocess.Popen) -> None:
    """End a MAVProxy process: SIGTERM, then SIGKILL if it has not gone within 10 s.

    MAVProxy can sit in a module's wait after SIGTERM on a loaded machine; a test's teardown
    must not fail for that, nor leave the process behind.
    """
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=10)


def free_port(kind=socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


@pytest.fixture
def vehicle(ros_env):
    """Start the vehicle process (profile, extra CLI args); returns its UDP port."""
    started = []

    def start(profile: str, connection: str = 'udpin:127.0.0.1:0') -> int:
        proc = subprocess.Popen([sys.executable, '-m', 'anfitsmc_ros.mavlink.vehicle_sim',
                                 '--profile', profile, '--connection', connection],
                                env=ros_env, stdout=subprocess.PIPE, text=True)
        started.append(proc)
        record = json.loads(proc.stdout.readline())
        assert record['event'] == 'listening'
        return record['port']
    yield start
    for proc in started:
        stop_mavproxy(proc)


# --- MAVSDK ---------------------------------------------------------------------------------

async def first(stream, predicate=lambda _: True, timeout_s: float = WAIT_S):
    """Return the first item of an async telemetry stream that satisfies ``predicate``."""
    async def scan():
        async for item in stream:
            if predicate(item):
                return item
    return await asyncio.wait_for(scan(), timeout_s)


async def mavsdk_flight(port: int) -> dict:
    from mavsdk import System
    from mavsdk.offboard import Attitude, OffboardError
    from mavsdk.telemetry import FlightMode

    drone = System(port=free_port(socket.SOCK_STREAM))      # its own gRPC port
    seen: dict = {}
    try:
        await asyncio.wait_for(drone.connect(system_address=f'udpout://127.0.0.1:{port}'),
                               WAIT_S)
        await first(drone.core.connection_state(), lambda s: s.is_connected)
        tel = drone.telemetry
        seen['position'] = await first(tel.position())
        seen['attitude'] = await first(tel.attitude_euler())
        seen['battery'] = await first(tel.battery())
        seen['home'] = await first(tel.home())
        seen['in_air_before'] = (await first(tel.in_air()))
        seen['mode_before'] = await first(tel.flight_mode())
        seen['armable'] = (await first(tel.health(), lambda h: h.is_armable)).is_armable
        # Parameters: a REAL32 read, written and read back; an INT32 (PX4 bytewise) read.
        seen['xy_p'] = await drone.param.get_param_float('MPC_XY_P')
        await drone.param.set_param_float('MPC_XY_P', 1.25)
        seen['xy_p_set'] = await drone.param.get_param_float('MPC_XY_P')
        seen['loss_action'] = await drone.param.get_param_int('COM_OBL_RC_ACT')
        await drone.action.arm()
        await first(tel.armed(), lambda armed: armed)
        try:                                       # MAVSDK's own rule: no setpoint yet
            await drone.offboard.start()
            seen['start_without_setpoint'] = 'accepted'
        except OffboardError as err:
            seen['start_without_setpoint'] = err._result.result.name
        yaw_deg = seen['attitude'].yaw_deg
        await drone.offboard.set_attitude(Attitude(0.0, 0.0, yaw_deg, 0.5))
        try:                                       # the vehicle's rule: stream for 1 s first
            await drone.offboard.start()
            seen['start_at_once'] = 'accepted'
        except OffboardError as err:
            seen['start_at_once'] = err._result.result.name
        await asyncio.sleep(2.5)                   # the stream (20 Hz from MAVSDK) runs
        await drone.offboard.start()
        await first(tel.flight_mode(), lambda m: m == FlightMode.OFFBOARD)
        await drone.offboard.set_attitude(Attitude(8.0, 0.0, yaw_deg, 0.52))
        seen['rolled'] = await first(tel.attitude_euler(),
                                     lambda a: abs(a.roll_deg - 8.0) < 1.0)
        seen['in_air_flying'] = await first(tel.in_air(), lambda x: x)
        await drone.offboard.set_attitude(Attitude(0.0, 0.0, yaw_deg, 0.5))
        await drone.action.land()
        await first(tel.armed(), lambda armed: not armed, 2 * WAIT_S)
        seen['in_air_after'] = await first(tel.in_air(), lambda x: not x)
        seen['landed'] = await first(tel.position())
    finally:
        drone._stop_mavsdk_server()
    return seen


def test_mavsdk_flies_the_px4_profile_offboard(vehicle):
    port = vehicle('px4')
    seen = asyncio.run(asyncio.wait_for(mavsdk_flight(port), 6 * WAIT_S))
    assert seen['position'].latitude_deg == pytest.approx(47.397742, abs=1e-4)
    assert seen['position'].relative_altitude_m == pytest.approx(1.0, abs=0.1)  # on its stand
    assert seen['home'].absolute_altitude_m == pytest.approx(488.0, abs=0.01)
    assert seen['attitude'].yaw_deg == pytest.approx(90.0, abs=1.0)     # ENU yaw 0 = east
    assert 14.0 < seen['battery'].voltage_v < 16.9 and seen['armable']
    assert seen['xy_p'] > 0.0 and seen['xy_p_set'] == pytest.approx(1.25)
    assert seen['loss_action'] == 4                    # COM_OBL_RC_ACT Land (vehicle_sim.yaml)
    assert seen['mode_before'].name == 'POSCTL' and seen['in_air_before'] is False  # disarmed
    assert seen['start_without_setpoint'] == 'NO_SETPOINT_SET'
    assert seen['start_at_once'] != 'accepted'         # refused by the vehicle: too soon
    assert seen['rolled'].roll_deg == pytest.approx(8.0, abs=1.0)
    assert seen['in_air_after'] is False
    assert seen['landed'].relative_altitude_m == pytest.approx(0.0, abs=0.05)


# --- MAVProxy ------------------------------------------------------------------------------

#: MAVProxy 1.8.75 cannot send a PX4 mode by name, whatever the vehicle: its ``mode`` command
#: passes the entry of pymavlink's ``px4_map`` (a tuple: base_mode flags, main mode, sub mode)
#: to ``set_mode``, whose ``set_mode_px4`` unpacks names only, so COMMAND_LONG's param1 is
#: the tuple and packing fails ("required argument is not a float"); nothing is sent. This
#: start-up gives ``set_mode_px4`` the triple too (the fix MAVProxy needs) and then runs
#: MAVProxy unchanged, so the PX4 mode names reach the vehicle as PX4 takes them.
_MAVPROXY_PX4_MODES = """
from pymavlink import mavutil
_set_mode_px4 = mavutil.mavfile.set_mode_px4
def set_mode_px4(self, mode, custom_mode, custom_sub_mode):
    if isinstance(mode, tuple):
        mode, custom_mode, custom_sub_mode = mode
    _set_mode_px4(self, mode, custom_mode, custom_sub_mode)
mavutil.mavfile.set_mode_px4 = set_mode_px4
import runpy
runpy.run_module('MAVProxy.mavproxy', run_name='__main__')
"""


def mavproxy(master: str, cwd, env, *args: str, px4_modes: bool = False) -> subprocess.Popen:
    """MAVProxy as a ground station on ``master``, fed commands on its stdin.

    Not ``--non-interactive``: that mode does not read stdin. Its output is read by a thread
    into ``proc.lines`` so that every wait is bounded. ``px4_modes``: with PX4 mode names
    (:data:`_MAVPROXY_PX4_MODES`).
    """
    start = ['-c', _MAVPROXY_PX4_MODES] if px4_modes else ['-m', 'MAVProxy.mavproxy']
    proc = subprocess.Popen([sys.executable, *start, f'--master={master}',
                             '--nowait', *args], cwd=cwd, env=env,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, bufsize=1)
    proc.lines = queue.Queue()
    threading.Thread(target=lambda: [proc.lines.put(line) for line in proc.stdout],
                     daemon=True).start()
    return proc


def send(proc: subprocess.Popen, line: str) -> None:
    proc.stdin.write(line + '\n')
    proc.stdin.flush()


def expect(proc: subprocess.Popen, needle: str, out: list, timeout_s: float = WAIT_S) -> str:
    """Read MAVProxy's output until some contains ``needle`` (within ``timeout_s``)."""
    end = time.monotonic() + timeout_s
    while (left := end - time.monotonic()) > 0:
        try:
            line = proc.lines.get(timeout=left)
        except queue.Empty:
            break
        out.append(line)
        if needle in line:
            return line
    raise AssertionError(f'{needle!r} not seen; MAVProxy said:\n' + ''.join(out[-40:]))


@pytest.mark.parametrize('profile,mode_cmd,mode_seen', [('ardupilot', 'mode GUIDED', 'GUIDED'),
                                                        ('px4', 'mode ALTCTL', 'ALTCTL')])
def test_mavproxy_sets_modes_arms_and_fetches_every_param(vehicle, profile, mode_cmd, mode_seen,
                                                          tmp_path, ros_env):
    from anfitsmc_ros.mavlink.sim import SimConfig
    from anfitsmc_ros.mavlink.sim.params import param_table
    port = vehicle(profile)
    count = len(param_table(SimConfig(profile=profile), profile))
    proc = mavproxy(f'udpout:127.0.0.1:{port}', tmp_path, ros_env, px4_modes=profile == 'px4')
    out: list = []
    try:
        expect(proc, 'Detected vehicle', out)
        send(proc, 'param fetch')
        expect(proc, f'Received {count} parameters', out)
        send(proc, mode_cmd)
        expect(proc, f'Mode {mode_seen}', out)
        send(proc, 'arm throttle')
        expect(proc, 'ARMED', out)
    finally:
        proc.stdin.close()
        stop_mavproxy(proc)


def _heartbeat_modes(client, seen: list, stop: threading.Event) -> None:
    """Stream a level attitude setpoint at 20 Hz; note each mode the vehicle's heartbeat says.

    PX4 takes OFFBOARD only after setpoints have streamed, as MAVSDK's and the bridge's do.
    """
    from anfitsmc_ros.mavlink import modes
    while not stop.is_set():
        client.mav.set_attitude_target_send(0, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5)
        msg = client.recv_match(type='HEARTBEAT', blocking=True, timeout=0.05)
        if msg is not None and msg.get_srcSystem() == 1 and msg.autopilot == \
                mavlink.MAV_AUTOPILOT_PX4:
            name = modes.mode_name(modes.PX4, msg.custom_mode)
            if not seen or seen[-1] != name:
                seen.append(name)


def test_mavproxy_switches_px4_modes_by_name(vehicle, tmp_path, ros_env):
    # MAVProxy's PX4 names (pymavlink's px4_map: base_mode flags, main, sub mode) as PX4
    # takes them; a companion streams setpoints through MAVProxy's output for OFFBOARD, and the
    # vehicle's own heartbeat (read by that companion, not MAVProxy's decoding) shows each mode.
    port = vehicle('px4')
    out_port = free_port()
    proc = mavproxy(f'udpout:127.0.0.1:{port}', tmp_path, ros_env,
                    f'--out=udpin:127.0.0.1:{out_port}', px4_modes=True)
    client = mavutil.mavlink_connection(f'udpout:127.0.0.1:{out_port}', source_system=1,
                                        source_component=191, dialect='common')
    seen: list = []
    stop = threading.Event()
    streamer = threading.Thread(target=_heartbeat_modes, args=(client, seen, stop), daemon=True)
    out: list = []
    try:
        expect(proc, 'Detected vehicle', out)
        streamer.start()
        for name, shown in (('ALTCTL', 'ALTCTL'), ('POSCTL', 'POSCTL'),
                            ('OFFBOARD', 'OFFBOARD'), ('LOITER', 'AUTO.LOITER')):
            send(proc, f'mode {name}')
            expect(proc, 'DO_SET_MODE: ACCEPTED', out)
            end = time.monotonic() + WAIT_S
            while (not seen or seen[-1] != shown) and time.monotonic() < end:
                time.sleep(0.1)
            assert seen and seen[-1] == shown, (name, seen, ''.join(out[-20:]))
        assert seen[-4:] == ['ALTCTL', 'POSCTL', 'OFFBOARD', 'AUTO.LOITER'], seen
        assert 'not a float' not in ''.join(out)
    finally:
        stop.set()
        if streamer.is_alive():
            streamer.join(timeout=10)
        client.close()
        proc.stdin.close()
        stop_mavproxy(proc)


def test_mavproxy_routes_telemetry_and_commands(vehicle, tmp_path, ros_env):
    port = vehicle('ardupilot')
    out_port = free_port()
    proc = mavproxy(f'udpout:127.0.0.1:{port}', tmp_path, ros_env,
                    f'--out=udpin:127.0.0.1:{out_port}')
    client = None
    try:
        out: list = []
        expect(proc, 'Detected vehicle', out)
        client = mavutil.mavlink_connection(f'udpout:127.0.0.1:{out_port}', source_system=254,
                                            dialect='common')
        end = time.monotonic() + WAIT_S
        heartbeat = None
        while heartbeat is None and time.monotonic() < end:
            client.mav.heartbeat_send(6, 8, 0, 0, 0)
            heartbeat = client.recv_match(type='HEARTBEAT', blocking=True, timeout=1.0)
        assert heartbeat is not None and heartbeat.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        ack = None
        while ack is None and time.monotonic() < end:     # ours, through the router
            client.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                         mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)
            ack = client.recv_match(type='COMMAND_ACK', blocking=True, timeout=1.0)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        home = client.recv_match(type='HOME_POSITION', blocking=True, timeout=WAIT_S)
        assert home is not None and math.isclose(home.latitude * 1e-7, 47.397742, abs_tol=1e-6)
    finally:
        if client is not None:
            client.close()
        proc.stdin.close()
        stop_mavproxy(proc)
