# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``fly --mavlink``: controller -> bridge -> MAVLink (UDP loopback) -> simulated vehicle -> back.

The child processes in start order, lockstep and real time, and what ends the flight:
docs/HARDWARE.md#lockstep-mavlink and docs/NODES.md.
"""
from __future__ import annotations

import sys
from pathlib import Path

from anfitsmc_ros.core import events
from anfitsmc_ros.core.scenario import Scenario
from anfitsmc_ros.flight.commands import (ROUTER_STOP_CODES, bridge_params, free_udp_port,
                                          node_command, recorder_available, recorder_spec,
                                          router_argv, vehicle_sim_argv,
                                          wait_until_recording)
from anfitsmc_ros.flight.event_stream import EventStream
from anfitsmc_ros.flight.processes import ChildFailed, ChildSpec, ProcessGroup
from anfitsmc_ros.flight.results import DEFAULT_MAX_ERROR_M, FlightResult, write_metrics

#: Seconds to wait for the vehicle sim's port and then for the offboard switch.
START_TIMEOUT_S = (30.0, 60.0)
#: Stop order: the command stream first (the bridge's stale-setpoint failsafe then lands the
#: vehicle), the recorder last so it holds every message.
STOP_ORDER = ('controller', 'reference', 'mavlink_bridge', 'mavlink_router',
              'mavlink_vehicle_sim', 'recorder')


class BridgeGaveUp(RuntimeError):
    """The bridge gave up the flight (its ``gave_up`` event); ``str(err)`` has its reason.

    ``state`` is the bridge's word for it (``offboard_refused``, ``signing_mismatch``,
    ``link_lost``, ``failsafe``), ``reason`` its text, ``flying`` whether flight time had
    started.
    """

    def __init__(self, event: dict, flying: bool):
        self.state = str(event.get('state', ''))
        self.reason = str(event.get('reason', ''))
        self.flying = flying
        when = 'during the flight' if flying else 'before the flight'
        super().__init__(f'the MAVLink bridge gave up {when} ({self.state}): {self.reason}')


def fly_mavlink(scenario: Scenario, scenario_file: Path, controller: str, out_dir: Path,
                env: dict[str, str], record: bool = True, quiet: bool = False,
                timeout_s: float | None = None, mode: str = 'attitude', profile: str = 'px4',
                max_error_m: float = DEFAULT_MAX_ERROR_M,
                lockstep: bool = True, vehicle_params: Path | None = None,
                router: str | None = None) -> FlightResult:
    """Fly ``scenario`` through MAVLink, in lockstep (default) or in real time.

    In lockstep the vehicle sim is the main child: it exits once the last step's setpoint is
    in, and the flight equals ``sim --autopilot PROFILE --bridge-mode MODE``.
    ``vehicle_params``: the simulated vehicle's param file (default config/vehicle_sim.yaml).
    ``router``: a MAVLink router between bridge and vehicle (``'mavproxy'``), one more child
    whose death fails the flight; the flight is the same as without it.

    Raises ``ChildFailed`` naming a child that died, :class:`BridgeGaveUp` as soon as the
    bridge gives up, ``TimeoutError`` when the vehicle never reached the offboard mode,
    ``Interrupted`` on Ctrl-C.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    record = record and recorder_available()
    bag_dir = out_dir / 'bag' if record else None
    sim_events, bridge_events = EventStream(), EventStream()
    control_rate_hz = float(scenario.control_rate_hz)
    group = ProcessGroup(out_dir / 'logs', stop_order=STOP_ORDER)
    with group:     # stops every child on the way out, whatever ended the flight
        recorder_events = EventStream()
        if record:
            recorder = group.start(recorder_spec(bag_dir, scenario, controller, env,
                                                 sim_time=lockstep, on_line=recorder_events))
        group.start(ChildSpec('reference', node_command(
            'reference', ['reference.yaml'], {'scenario': str(scenario_file)}), env))
        # The controller takes odometry once the recorder takes its internals, as in a
        # simulated flight.
        group.start(ChildSpec('controller', node_command(
            'controller', ['vehicle.yaml', 'controller.yaml', 'fly.yaml'],
            {'controller_type': controller, 'control_rate_hz': control_rate_hz,
             'internals_subscribers': 1 if record else 0},
            extra=['-p', 'use_sim_time:=true'] if lockstep else ()), env))
        if record:
            # The vehicle and the bridge (whose odometry starts the controller's answers)
            # only once the recorder has matched the controller's publishers.
            wait_until_recording(group, recorder, recorder_events)
        sim = group.start(ChildSpec('mavlink_vehicle_sim', vehicle_sim_argv(
            sys.executable, scenario_file, profile,
            scenario.duration_s if lockstep else None, vehicle_params), env, main=lockstep,
            on_line=sim_events))
        listening = sim_events.wait(events.LISTENING, START_TIMEOUT_S[0],
                                    lambda: sim.process.poll() is None)
        if listening is None:
            raise ChildFailed(sim, sim.process.poll(), 'did not open its port')
        port = int(listening['port'])
        if router is not None:
            companion_port = free_udp_port()
            group.start(ChildSpec('mavlink_router', router_argv(
                sys.executable, port, companion_port, router), env, cwd=out_dir,
                stop_codes=ROUTER_STOP_CODES))
            port = companion_port
        params = bridge_params(port, mode, lockstep)
        params['telemetry_rate_hz'] = control_rate_hz
        params['wait_for_subscribers'] = 2 if record else 1     # controller (+ recorder)
        bridge = group.start(ChildSpec('mavlink_bridge', node_command(
            'mavlink_bridge', ['mavlink_bridge.yaml'], params), env, on_line=bridge_events))
        started = bridge_events.wait((events.OFFBOARD, events.GAVE_UP), START_TIMEOUT_S[1],
                                     lambda: bridge.process.poll() is None)
        if started is not None and started['event'] == events.GAVE_UP:
            raise BridgeGaveUp(started, flying=False)
        if started is None:
            if bridge.process.poll() is not None:
                raise ChildFailed(bridge, bridge.process.returncode, 'exited before OFFBOARD')
            raise TimeoutError(f'no OFFBOARD within {START_TIMEOUT_S[1]:g} s: see '
                               f'{bridge.log_path}')
        if not quiet:
            mode_name = 'OFFBOARD' if profile == 'px4' else 'GUIDED'
            print(f'[{controller}] {mode_name} through MAVLink: flying {scenario.duration_s:g} s '
                  f'{"in lockstep" if lockstep else "in real time"}', flush=True)

        def gave_up() -> BridgeGaveUp | None:
            event = bridge_events.first(events.GAVE_UP)
            return None if event is None else BridgeGaveUp(event, flying=True)
        if lockstep:
            # The vehicle sim ends the flight.
            group.watch(timeout_s=timeout_s, abort=gave_up)
        else:
            flight_s = scenario.duration_s + 0.3
            if timeout_s is not None:
                flight_s = min(flight_s, timeout_s)
            try:
                # No main child: the timeout ends the flight.
                group.watch(timeout_s=flight_s, abort=gave_up)
            except TimeoutError:
                pass
    if group.problems:
        raise group.problems[0]
    result = FlightResult(controller, out_dir, bag_dir, {})
    write_metrics(result, scenario, max_error_m)
    summary = bridge_events.first(events.SUMMARY)
    if not quiet and summary:
        print(f'[{controller}] bridge: {summary.get("setpoints_sent", 0)} setpoints sent, '
              f'{summary.get("packets_received", 0)} packets received, '
              f'{summary.get("setpoints_rejected", 0)} setpoints rejected, '
              f'{summary.get("bad_crc", 0)} bad CRC', flush=True)
    return result
