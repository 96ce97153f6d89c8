# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The batch twin of the lockstep MAVLink flight: the same closed loop in one process.

``core.batch.fly_steps`` flies the simulated vehicle behind the wire (:class:`_MavlinkPlant`):
every message packed to bytes and parsed back, in the order of the lockstep flight
(docs/HARDWARE.md#lockstep-mavlink), so ``fly --mavlink`` equals it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.batch import fly_steps
from anfitsmc_ros.core.frames import odometry_velocity
from anfitsmc_ros.core.metrics import FlightLog
from anfitsmc_ros.core.reference import PiecewiseTrajectory, trajectory_knots
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.core.timebase import ns_to_s
from anfitsmc_ros.core.types import Command, VehicleState
from anfitsmc_ros.core.vehicle import VehicleParams, load_vehicle
from anfitsmc_ros.mavlink.companion import CommandPairer, LockstepStamps
from anfitsmc_ros.mavlink.config import LinkConfig
from anfitsmc_ros.mavlink.setpoints import build_setpoint
from anfitsmc_ros.mavlink.sim import SimConfig, VehicleSim
from anfitsmc_ros.mavlink.telemetry import SOURCE_MESSAGES, TelemetryAssembler


class _Wire:
    """One direction of the link: messages -> bytes -> parsed messages."""

    def __init__(self, system_id: int, component_id: int):
        self._out = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._in = mavlink.MAVLink(None)
        self._in.robust_parsing = True

    def carry(self, msg):
        parsed = self._in.parse_buffer(msg.pack(self._out))
        self._out.seq = (self._out.seq + 1) % 256
        if not parsed or len(parsed) != 1:
            raise RuntimeError(f'{msg.get_type()} did not survive packing: {parsed!r}')
        return parsed[0]


class _MavlinkPlant:
    """The simulated vehicle seen through the bridge's decoding and encoding (a SteppedPlant)."""

    def __init__(self, sim: VehicleSim, link: LinkConfig, rate_hz: float):
        self._sim, self._link = sim, link
        self._down = _Wire(sim.config.system_id, sim.config.component_id)  # vehicle -> companion
        self._up = _Wire(sim.config.system_id, link.component_id)          # companion -> vehicle
        self._telemetry = TelemetryAssembler(link.telemetry_source)
        self._pairer = CommandPairer(link.setpoint.mode != 'actuator')
        self._stamps = LockstepStamps(rate_hz)

    def observe(self, k: int) -> tuple[int, VehicleState]:
        state = None
        for msg in self._sim.lockstep_messages():
            state = self._telemetry.update(self._down.carry(msg)) or state
        if state is None:
            raise RuntimeError(f'step {k}: the telemetry made no state '
                               f'({self._telemetry.last_error})')
        _, t_ns = self._stamps.update(self._telemetry.stamp_us, flying=True)
        # The odometry frame round trip of the velocity comes before the divergence test here:
        # the bridge's state is the odometry itself.
        state.velocity_mps = odometry_velocity(state.quaternion_wxyz, state.velocity_mps)
        return t_ns, state

    def odometry(self, observed: VehicleState) -> VehicleState:
        return observed

    def flyable(self, command: Command) -> bool:
        return bool(np.all(np.isfinite(command.inputs()))
                    and np.all(np.isfinite(command.attitude_wxyz)))

    def fly(self, k: int, t_ns: int, command: Command) -> None:
        # As the controller publishes them: cmd_wrench, then cmd_attitude (actuator mode
        # pairs on the wrench alone).
        paired = self._pairer.add(t_ns, 0, list(command.inputs()))
        paired = self._pairer.add(t_ns, 1, list(command.attitude_wxyz)) or paired
        thrust_n, torques, attitude = paired[0][0], paired[0][1:4], paired[1]
        setpoint = build_setpoint(self._link.setpoint, thrust_n, torques, attitude,
                                  self._stamps.stamp_us(t_ns), self._sim.config.system_id,
                                  self._link.autopilot_component_id,
                                  self._telemetry.state.quaternion_wxyz)
        self._sim.receive(self._up.carry(setpoint))
        if not self._sim.answered():
            raise RuntimeError(f'step {k}: the vehicle did not take the setpoint as its answer')
        self._sim.end_step()


def run_mavlink_twin(scenario_file: str | Path, controller_name: str, autopilot: str = 'px4',
                     bridge_mode: str = 'attitude', vehicle: VehicleParams | None = None,
                     gains: dict | None = None, sim_params: dict | None = None,
                     bridge_params: dict | None = None) -> tuple[FlightLog, bool]:
    """Fly ``scenario_file`` through the MAVLink closed loop without processes or sockets.

    Parameters
    ----------
    scenario_file : str or Path
        The scenario (the vehicle sim loads it by path, as ``fly --mavlink`` passes it).
    controller_name : str
        One of ``controllers.CONTROLLER_TYPES``.
    autopilot : str
        ``px4`` or ``ardupilot``: the simulated vehicle's profile.
    bridge_mode : str
        ``attitude``, ``rates`` or ``actuator``: the bridge's ``setpoint.mode``.
    vehicle : VehicleParams, optional
        Default ``config/vehicle.yaml`` (the controller's, the bridge's and the vehicle's).
    gains : dict, optional
        The controller node's nested parameters; default ``config/controller.yaml``.
    sim_params, bridge_params : dict, optional
        ``mavlink_vehicle_sim`` / ``mavlink_bridge`` parameters; default their config files.

    Returns
    -------
    (FlightLog, bool)
        As :func:`anfitsmc_ros.core.batch.run_closed_loop`: one row per step, and whether the
        flight diverged.
    """
    from anfitsmc_ros.core.config import config_dir, load_param_file
    from anfitsmc_ros.core.controllers import make_controller

    vehicle = load_vehicle() if vehicle is None else vehicle
    scenario = load_scenario(scenario_file)
    period_ns = scenario.control_period_ns
    sim_values = dict(load_param_file(config_dir() / 'vehicle_sim.yaml', 'mavlink_vehicle_sim')
                      if sim_params is None else sim_params)
    sim_values.update(scenario=str(scenario_file), profile=autopilot,
                      rate_hz=float(scenario.control_rate_hz))
    sim = VehicleSim(SimConfig.from_params(sim_values), vehicle, lockstep=True)
    link_values = dict(load_param_file(config_dir() / 'mavlink_bridge.yaml', 'mavlink_bridge')
                       if bridge_params is None else bridge_params)
    link_values.setdefault('setpoint', {})['mode'] = bridge_mode
    link_values['telemetry_rate_hz'] = float(scenario.control_rate_hz)
    link = LinkConfig.from_params(link_values, vehicle.mass_kg, vehicle.gravity_mps2)
    controller = make_controller(controller_name, vehicle, gains, ns_to_s(period_ns))
    times_s, samples = trajectory_knots(scenario.trajectory, scenario.duration_s, period_ns)
    reference = PiecewiseTrajectory(times_s, samples)

    plant = _MavlinkPlant(sim, link, scenario.control_rate_hz)
    # The bridge's SET_MESSAGE_INTERVAL of its telemetry source, as the vehicle takes it (the
    # twin has no socket for the ACK): ArduPilot streams nothing until asked.
    for msg_id in SOURCE_MESSAGES[link.telemetry_source]:
        sim.streams.set_interval(msg_id, 1e6 / link.telemetry_rate_hz)
    sim.take_control(link.stream_before_mode_s)
    return fly_steps(plant, controller, reference, len(times_s), period_ns)
