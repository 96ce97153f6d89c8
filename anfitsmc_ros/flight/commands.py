# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The command lines of a flight's children: the nodes, the recorder, the simulated vehicle.

Each node runs as ``python -m anfitsmc_ros.nodes.<name> --ros-args`` with the param files of
``config/``, so a flight works from a source tree or venv as well as after ``colcon build``.
"""
from __future__ import annotations

import importlib.util

import shutil
import socket
import sys
from pathlib import Path
from typing import Callable, Sequence

from anfitsmc_ros.core import events
from anfitsmc_ros.core.config import config_dir, parameter_text
from anfitsmc_ros.core.scenario import Scenario
from anfitsmc_ros.flight.event_stream import EventStream
from anfitsmc_ros.flight.processes import Child, ChildFailed, ChildSpec, ProcessGroup


def node_command(name: str, param_files: Sequence[str], params: dict[str, object],
                 node_name: str | None = None, extra: Sequence[str] = ()) -> list[str]:
    """``python -m anfitsmc_ros.nodes.<name> --ros-args --params-file ... -p node:key:=value``.

    ``param_files`` are names in config/ or absolute paths.
    Overrides are node-qualified (``controller:controller_type:=pid``): rcl lets a node's own
    param-file section win over a plain ``-p`` when a ``/**`` file came first.
    """
    config = config_dir()
    node_name = node_name or name
    argv = [sys.executable, '-m', f'anfitsmc_ros.nodes.{name}', '--ros-args']
    for param_file in param_files:
        argv += ['--params-file', str(config / param_file)]
    for key, value in params.items():
        # Quoted: an output folder named '*a' or 'true' is a path, not YAML to interpret.
        argv += ['-p', f'{node_name}:{key}:={parameter_text(value)}']
    return argv + list(extra)


def recorder_available() -> bool:
    """Whether this installation can record (rosbags, which the recorder and the reader need)."""
    return importlib.util.find_spec('rosbags') is not None


#: The topics whose publishers (reference and controller) run before the flight starts: the
#: recorder reports ``recording`` once it has matched each, and only then does fly start the
#: plant or the bridge, so the bag holds the controller's answer to the first step.
RECORDER_READY_TOPICS = ('reference', 'cmd_wrench', 'cmd_attitude', 'controller/internals')
#: Seconds to wait for the recorder's ``recording`` event (discovery, not the flight).
RECORDER_READY_TIMEOUT_S = 60.0


def recorder_spec(bag_dir: Path, scenario: Scenario, controller: str, env: dict[str, str],
                  sim_time: bool, on_line: Callable[[str], None] | None = None) -> ChildSpec:
    """Build the recorder child of a flight into a new ``bag_dir``.

    An old bag there is removed (a bag is never appended to); ``sim_time``: stamp on
    ``/clock`` (a simulated flight); ``on_line`` takes its stdout (its ``recording`` event
    once it has matched the publishers of :data:`RECORDER_READY_TOPICS`).
    """
    from anfitsmc_ros.bag import flight_info, recorder_parameters
    if bag_dir.exists():
        shutil.rmtree(bag_dir)
    extra = ['-p', 'use_sim_time:=true'] if sim_time else []
    return ChildSpec('recorder', node_command(
        'recorder', ['recorder.yaml'],
        {'output_dir': str(bag_dir), 'ready_topics': list(RECORDER_READY_TOPICS)},
        extra=[*extra, *recorder_parameters(flight_info(scenario, controller))]), env,
        on_line=on_line)


def wait_until_recording(group: ProcessGroup, recorder: Child,
                         recorder_events: EventStream) -> None:
    """Return once the recorder has matched the publishers of the flight's first step.

    Raises
    ------
    ChildFailed
        If a child of ``group`` exits meanwhile (it is named), or the recorder has not
        matched them within :data:`RECORDER_READY_TIMEOUT_S`.
    """
    def alive() -> bool:
        return all(child.process.poll() is None for child in group.children)

    if recorder_events.wait(events.RECORDING, RECORDER_READY_TIMEOUT_S, alive) is not None:
        return
    for child in group.children:
        if child.process.poll() is not None:
            raise ChildFailed(child, child.process.returncode, 'exited before the flight')
    raise ChildFailed(recorder, None, f'did not match the publishers of '
                      f'{list(RECORDER_READY_TOPICS)} within {RECORDER_READY_TIMEOUT_S:g} s')


def vehicle_sim_argv(python: str, scenario_file: Path, profile: str = 'px4',
                     lockstep_duration_s: float | None = None,
                     params_file: Path | None = None) -> list[str]:
    """Build the command line of the simulated vehicle on a free loopback UDP port.

    ``lockstep_duration_s``: in lockstep, ending once that much flight time is answered.
    ``params_file``: its param file instead of config/vehicle_sim.yaml.
    """
    argv = [python, '-m', 'anfitsmc_ros.mavlink.vehicle_sim', '--connection',
            'udpin:127.0.0.1:0', '--scenario', str(scenario_file), '--profile', profile]
    if params_file is not None:
        argv += ['--params-file', str(params_file)]
    if lockstep_duration_s is not None:
        argv += ['--lockstep', '--duration', repr(float(lockstep_duration_s))]
    return argv


#: The MAVLink routers ``fly --mavlink --router`` can put between the bridge and the vehicle.
ROUTERS = ('mavproxy',)
#: MAVProxy leaves with status 1 after every shutdown, its clean one on SIGINT/SIGTERM too.
ROUTER_STOP_CODES = (1,)


def free_udp_port(host: str = '127.0.0.1') -> int:
    """Return a UDP port on ``host`` that was free a moment ago (for a child that binds it).

    MAVProxy does not say which port it bound, so fly chooses one; another process taking it
    in between makes the router fail to start, which fly reports as a dead child.
    """
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def router_argv(python: str, vehicle_port: int, companion_port: int,
                router: str = 'mavproxy') -> list[str]:
    """Build the command line of a MAVLink router between the vehicle and the companion.

    MAVProxy as on a companion computer: its master sends to the vehicle's UDP port, its one
    output listens on ``companion_port`` for the bridge, no shell (``--daemon``: nothing is
    read from stdin), ``--streamrate=-1``: it never sends REQUEST_DATA_STREAM, so the stream
    rates stay the ones the bridge asked for. It writes mav.tlog and mav.parm where it runs
    (the flight's output).
    """
    if router not in ROUTERS:
        raise ValueError(f'unknown MAVLink router {router!r} (one of {", ".join(ROUTERS)})')
    return [python, '-m', 'MAVProxy.mavproxy', f'--master=udpout:127.0.0.1:{vehicle_port}',
            f'--out=udpin:127.0.0.1:{companion_port}', '--daemon', '--nowait', '--streamrate=-1']


def bridge_params(port: int, mode: str = 'attitude', lockstep: bool = False) -> dict:
    """Return the bridge's overrides for a flight against the simulated vehicle."""
    return {'connection': f'udpout:127.0.0.1:{port}', 'offboard_on_start': True,
            'arm_on_start': True, 'setpoint.mode': mode, 'stamp_source': 'offboard',
            'lockstep': lockstep}
