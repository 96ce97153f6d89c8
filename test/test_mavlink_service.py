# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The bridge as it is met in service: --help, default ports, namespaces, shipped param files.

Real processes on real DDS and real MAVLink bytes: the simulated vehicles run in this test
process on ports the system chose, the bridges are started as a user would start them.
"""
from __future__ import annotations

import socket
import subprocess
import sys
import time

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry

import anfitsmc_ros.mavlink  # noqa: F401
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import config_dir, load_param_file
from anfitsmc_ros.flight.commands import free_udp_port, router_argv
from anfitsmc_ros.mavlink.config import LinkConfig
from anfitsmc_ros.mavlink.link import MavlinkLink
from anfitsmc_ros.mavlink.sim import SimConfig, VehicleSim
from anfitsmc_ros.mavlink.sim.telemetry import heartbeat
from anfitsmc_ros.nodes.qos import DIAGNOSTICS_QOS, ODOM_QOS

from node_harness import REPO, RosPeer, start, stop
from test_mavlink_link import wait_for
from test_mavlink_peers import stop_mavproxy

LOCAL_POSITION = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
NODE_MODULES = ('mavlink_bridge', 'controller', 'plant_sim', 'reference')
#: The param files of nodes that may run in a namespace, and the node each one is for.
NODE_PARAM_FILES = {'mavlink_bridge.yaml': 'mavlink_bridge', 'recorder.yaml': 'recorder',
                    'vehicle_sim.yaml': 'mavlink_vehicle_sim'}


@pytest.mark.parametrize('module', NODE_MODULES)
def test_help_prints_usage_and_exits_without_starting_the_node(ros_env, module):
    done = subprocess.run([sys.executable, '-m', f'anfitsmc_ros.nodes.{module}', '--help'],
                          env=ros_env, capture_output=True, text=True, timeout=60,
                          stdin=subprocess.DEVNULL, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f'usage: {module} [--ros-args'), done.stdout
    assert f'config/{module}.yaml' in done.stdout
    assert '[INFO]' not in done.stdout + done.stderr          # no node was started
    if module == 'mavlink_bridge':
        assert 'telemetry_rate_hz:' in done.stdout and 'connection:' in done.stdout


@pytest.mark.parametrize('file_name', sorted(NODE_PARAM_FILES))
def test_param_files_apply_in_a_namespace(file_name):
    # The rule rcl applies: a section named '/**/<node>' (or '/**') reaches /uav1/<node>; a bare
    # '<node>' reaches /<node> only.
    node = NODE_PARAM_FILES[file_name]
    params = load_param_file(config_dir() / file_name, f'/uav1/{node}')
    assert params == load_param_file(config_dir() / file_name, node)
    assert all(key.startswith('/**') for key in yaml.safe_load(
        (config_dir() / file_name).read_text()))


def test_defaults_pair_one_listener_with_one_sender(closing):
    """The bridge listens, the simulated vehicle sends to it: started with defaults they meet."""
    bridge = load_param_file(config_dir() / 'mavlink_bridge.yaml', 'mavlink_bridge')
    vehicle = load_param_file(config_dir() / 'vehicle_sim.yaml', 'mavlink_vehicle_sim')
    bridge_kind, _, bridge_address = bridge['connection'].partition(':')
    vehicle_kind, _, vehicle_address = vehicle['connection'].partition(':')
    assert (bridge_kind, vehicle_kind) == ('udpin', 'udpout')
    assert bridge_address == vehicle_address
    # The same pair on a port free now (the test must not take 14540): they find each other.
    link = MavlinkLink(LinkConfig.from_params(
        {**bridge, 'connection': 'udpin:127.0.0.1:0', 'heartbeat_period_s': 0.2}, 2.0, 9.81))
    link.open()
    closing(link)
    sim = VehicleSim(SimConfig.from_params(
        {**vehicle, 'connection': f'udpout:127.0.0.1:{link.conn.local_port}',
         'heartbeat_period_s': 0.2}))
    sim.open()
    sim.start()
    closing(sim)
    assert wait_for(lambda: link.flavour == 'px4', 10.0)
    # the bridge's rate request reached the vehicle, and its answers came back
    assert wait_for(lambda: abs(sim.intervals_s[LOCAL_POSITION] - 0.004) < 1e-9, 10.0)
    assert wait_for(lambda: link.telemetry.state is not None, 10.0)


def _vehicle() -> VehicleSim:
    params = load_param_file(config_dir() / 'vehicle_sim.yaml', 'mavlink_vehicle_sim')
    params.update(connection='udpin:127.0.0.1:0', scenario='hover')
    sim = VehicleSim(SimConfig.from_params(params))
    sim.port = sim.open()
    sim.start()
    return sim


def test_two_namespaced_bridges_take_the_shipped_file_and_name_their_status(
        ros_env, ros_domain_id, tmp_path, closing):
    """Each bridge in its namespace reads a copy of the shipped file, edited as a user would."""
    shipped = (config_dir() / 'mavlink_bridge.yaml').read_text()
    default_connection = "connection: 'udpin:127.0.0.1:14540'"
    assert default_connection in shipped
    namespaces = ('uav1', 'uav2')
    sims, bridges, odometry, names = {}, {}, {ns: [] for ns in namespaces}, set()
    peer = RosPeer(ros_domain_id)
    for ns in namespaces:
        peer.node.create_subscription(Odometry, f'/{ns}/odom', odometry[ns].append, ODOM_QOS)
    peer.node.create_subscription(DiagnosticArray, '/diagnostics',
                                  lambda m: names.update(s.name for s in m.status),
                                  DIAGNOSTICS_QOS)
    try:
        for ns in namespaces:
            sims[ns] = sim = _vehicle()
            closing(sim)
            edited = shipped.replace(default_connection,
                                     f"connection: 'udpout:127.0.0.1:{sim.port}'")
            edited = edited.replace('telemetry_rate_hz: 250.0', 'telemetry_rate_hz: 100.0')
            edited = edited.replace('diagnostics_period_s: 1.0', 'diagnostics_period_s: 0.3')
            params_file = tmp_path / f'{ns}_bridge.yaml'
            params_file.write_text(edited)
            bridges[ns] = start([sys.executable, '-m', 'anfitsmc_ros.nodes.mavlink_bridge',
                                 '--ros-args', '--params-file', str(params_file),
                                 '-r', f'__ns:=/{ns}'], ros_env, tmp_path / f'{ns}.log')
        expected = {f'/{ns}/mavlink_bridge: link' for ns in namespaces}
        assert peer.spin_until(lambda: all(len(odometry[ns]) > 20 for ns in namespaces)
                               and expected <= names, 60.0), (
            names, {ns: len(odometry[ns]) for ns in namespaces},
            [(tmp_path / f'{ns}.log').read_text()[-3000:] for ns in namespaces])
        for ns in namespaces:       # the file's rate, asked of each one's own vehicle
            assert abs(sims[ns].intervals_s[LOCAL_POSITION] - 0.01) < 1e-9
        assert 'mavlink_bridge: link' not in names
    finally:
        peer.close()
        codes = {ns: stop(process) for ns, process in bridges.items()}
    assert all(code == 0 for code in codes.values()), codes


def test_the_router_fly_starts_leaves_the_stream_rates_alone(ros_env, tmp_path):
    """``fly --router mavproxy``'s MAVProxy never sends REQUEST_DATA_STREAM to the vehicle.

    Its default (``--streamrate`` 4) asks for every group at 4 Hz when it finds the vehicle and
    every 15 s after: LOCAL_POSITION_NED at 4 Hz under a 250 Hz attitude stream.
    """
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(('127.0.0.1', 0))
    vehicle.settimeout(0.2)
    argv = router_argv(sys.executable, vehicle.getsockname()[1], free_udp_port())
    assert '--streamrate=-1' in argv
    proc = subprocess.Popen(argv, env=ros_env, cwd=tmp_path, stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    seen: set = set()
    router = None
    try:
        end = time.monotonic() + 90.0
        found_s = None              # when the router first answered the vehicle's heartbeat
        while time.monotonic() < end and (found_s is None or time.monotonic() < found_s + 20.0):
            if router is not None:
                vehicle.sendto(heartbeat('ardupilot', False, 0).pack(mav), router)
            try:
                data, router = vehicle.recvfrom(65536)
            except socket.timeout:
                continue
            kinds = {m.get_type() for m in parser.parse_buffer(data) or []}
            seen |= kinds
            if found_s is None and kinds - {'HEARTBEAT'}:
                found_s = time.monotonic()      # it asks things of the vehicle: it found it
        assert found_s is not None, seen
        assert 'REQUEST_DATA_STREAM' not in seen, seen
    finally:
        stop_mavproxy(proc)
        vehicle.close()
