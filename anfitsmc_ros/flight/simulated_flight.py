# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""A simulated flight: recorder, reference, controller and plant_sim as child processes.

plant_sim starts once the recorder has matched the reference's and the controller's
publishers (its ``recording`` event), so the bag holds every step.

plant_sim is the main child: when it exits 0 the flight is over, and the others are stopped
(controller, reference, then the recorder so it holds everything). In lockstep the flight
equals the batch simulator bit for bit.
"""
from __future__ import annotations

from pathlib import Path

from anfitsmc_ros.core import events
from anfitsmc_ros.core.scenario import Scenario
from anfitsmc_ros.flight.commands import (node_command, recorder_available, recorder_spec,
                                          wait_until_recording)
from anfitsmc_ros.flight.event_stream import EventStream
from anfitsmc_ros.flight.processes import ChildSpec, ProcessGroup
from anfitsmc_ros.flight.progress import Progress
from anfitsmc_ros.flight.results import DEFAULT_MAX_ERROR_M, FlightResult, write_metrics

#: Stop order: the plant first (if still running), the recorder last.
STOP_ORDER = ('plant_sim', 'controller', 'reference', 'recorder')


def controller_command(scenario: Scenario, controller: str, vehicle_file: Path | None,
                       gains_file: Path | None, record: bool) -> list[str]:
    """Build the controller's command line for a simulated flight of ``scenario``."""
    # The scenario's vehicle: values (rotor_layout: x) for the controller, as the batch
    # simulator gives them (scenario.flown_vehicle); plant_sim applies them itself (make_plant).
    vehicle_overrides = {f'vehicle.{key}': float(value) if isinstance(value, int) else value
                         for key, value in scenario.vehicle_overrides.items()}
    vehicle_params = 'vehicle.yaml' if vehicle_file is None else str(vehicle_file)
    gains_params = 'controller.yaml' if gains_file is None else str(gains_file)
    # The gains file after fly.yaml: what it sets (odom_timeout_s) is flown, not overruled.
    # Its control_rate_hz is the scenario's (fly refuses another) and passed as such.
    return node_command(
        'controller', [vehicle_params, 'fly.yaml', gains_params],
        {'controller_type': controller, 'control_rate_hz': float(scenario.control_rate_hz),
         'internals_subscribers': 1 if record else 0, **vehicle_overrides},
        extra=['-p', 'use_sim_time:=true'])


def fly_one(scenario: Scenario, scenario_file: Path, controller: str, out_dir: Path,
            env: dict[str, str], real_time: bool = False, record: bool = True,
            quiet: bool = False, timeout_s: float | None = None, rt_priority: int = 0,
            max_error_m: float = DEFAULT_MAX_ERROR_M, vehicle_file: Path | None = None,
            gains_file: Path | None = None) -> FlightResult:
    """Fly ``scenario`` once with ``controller``; its bag, metrics and logs go to ``out_dir``.

    ``vehicle_file`` (read by the controller and plant_sim) and ``gains_file`` (the
    controller's) replace config/vehicle.yaml and config/controller.yaml: a replayed campaign
    sample brings its own (``campaign.replay``).

    Raises ``ChildFailed`` if a node fails, ``TimeoutError`` after ``timeout_s`` of wall time,
    ``Interrupted`` (a KeyboardInterrupt naming each child's fate) on Ctrl-C.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    record = record and recorder_available()
    bag_dir = out_dir / 'bag' if record else None
    progress = Progress(controller, quiet)
    plant_events = EventStream(on_event=progress)
    recorder_events = EventStream()
    specs = [recorder_spec(bag_dir, scenario, controller, env, sim_time=True,
                           on_line=recorder_events)] if record else []
    if record and rt_priority:
        # SCHED_FIFO too, one below the nodes: at normal priority it only got what they left and
        # fell more than a writer's history behind (docs/NODES.md#benchmark).
        specs[0].rt_priority = max(rt_priority - 1, 1)
    specs.append(ChildSpec('reference', node_command(
        'reference', ['reference.yaml'], {'scenario': str(scenario_file)}), env))
    vehicle_params = 'vehicle.yaml' if vehicle_file is None else str(vehicle_file)
    specs.append(ChildSpec('controller', controller_command(
        scenario, controller, vehicle_file, gains_file, record), env, rt_priority=rt_priority))
    plant = ChildSpec('plant_sim', node_command(
        'plant_sim', [vehicle_params, 'plant_sim.yaml'],
        {'scenario': str(scenario_file), 'lockstep': not real_time,
         'wait_for_subscribers': 2 if record else 1}), env, main=True, on_line=plant_events,
        rt_priority=rt_priority)
    group = ProcessGroup(out_dir / 'logs', stop_order=STOP_ORDER)
    try:
        with group:     # stops every child on the way out, whatever ended the flight
            children = [group.start(spec) for spec in specs]
            if record:
                # t_0 only once the recorder takes the controller's topics (their first
                # samples would be lost to a reader not yet matched); the plant's own topics
                # are covered by its wait for odom subscribers and settle_s (NODES.md).
                wait_until_recording(group, children[0], recorder_events)
            group.start(plant)
            group.watch(timeout_s=timeout_s)
    finally:
        progress.done()
    if group.problems:
        raise group.problems[0]
    result = FlightResult(controller, out_dir, bag_dir, plant_events.first(events.SUMMARY) or {})
    write_metrics(result, scenario, max_error_m)
    return result
