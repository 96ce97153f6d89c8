# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The ROS-free closed loop: plant and controller stepped in integer-nanosecond control steps.

The lockstep order of docs/SYSTEM_RULES.md#lockstep, written once compiled (:func:`fly_kernel`)
and once on Python parts (:func:`fly_steps`), side by side here; docs/CORE.md, section 7.
"""
from __future__ import annotations

import collections
import pickle
from typing import NamedTuple, Protocol, Sequence

import numpy as np

from anfitsmc_ros.core.controllers import step as controller_kernel
from anfitsmc_ros.core.controllers.base import InputRefused
from anfitsmc_ros.core.controllers.layout import ControllerMemory
from anfitsmc_ros.core.frames import odometry_velocity, odometry_velocity_kernel
from anfitsmc_ros.core.internals import AT, INTERNALS_SIZE, pack
from anfitsmc_ros.core.jit import kernel
from anfitsmc_ros.core.metrics import FlightLog, state_diverged, state_diverged_kernel
from anfitsmc_ros.core.plant import (Plant, PlantData, advance_plant, make_plant,
                                     plant_state_kernel)
from anfitsmc_ros.core.reference import PiecewiseTrajectory, Trajectory, trajectory_knots
from anfitsmc_ros.core.scenario import Scenario, flown_vehicle
from anfitsmc_ros.core.sensing import OdometryData, OdometryModel, measure_odometry
from anfitsmc_ros.core.timebase import control_step_s, ns_to_s
from anfitsmc_ros.core.types import (REFERENCE_RECORD, STATE_RECORD, Command, Controller,
                                     ReferenceSample, VehicleState, fill_record)
from anfitsmc_ros.core.vehicle import VehicleParams, load_vehicle

#: fly_kernel's outcome: flown to the end, diverged, or paused for a step the controller's
#: command filters have no coefficients for yet (the caller prepares them and resumes).
FLOWN, DIVERGED, NEEDS_FILTER_STEP = 0, 1, 2


def _reference_records(samples: Sequence[ReferenceSample]) -> np.ndarray:
    """Return the samples as an array of ``types.REFERENCE_RECORD``."""
    table = np.zeros(len(samples), REFERENCE_RECORD)
    for record, sample in zip(table, samples):
        fill_record(record, sample)
    return table


_KNOT_TABLES: collections.OrderedDict = collections.OrderedDict()
_KNOT_TABLES_KEPT = 16


def _knot_table(trajectory: Trajectory, duration_s: float,
                period_ns: int) -> tuple[list[float], list, np.ndarray]:
    """Return the reference knots of a trajectory: (times, samples, their records), kept.

    A campaign flies one trajectory thousands of times, each sample with its own equal copy of
    it; sampling it is the loop's only Python, so the table is kept per trajectory content.
    """
    key = (pickle.dumps(trajectory), float(duration_s), int(period_ns))
    if key not in _KNOT_TABLES:
        times_s, samples = trajectory_knots(trajectory, duration_s, period_ns)
        table = _reference_records(samples)
        table.setflags(write=False)
        _KNOT_TABLES[key] = (times_s, samples, table)
        if len(_KNOT_TABLES) > _KNOT_TABLES_KEPT:
            _KNOT_TABLES.popitem(last=False)
    _KNOT_TABLES.move_to_end(key)
    return _KNOT_TABLES[key]


class FlightData(NamedTuple):
    """One flight's arrays for :func:`fly_kernel`: its stamps and references, what it writes."""

    sensing: bool               # measure the odometry (else the odometry is the true state)
    x: np.ndarray               # (1,) dynamics.MODEL_STATE (Plant.kernel_state), advanced in place
    stamps_ns: np.ndarray       # (steps,) int64: the control stamps
    period_ns: int              # the control period
    period_s: float             # the controller's own step, taken for a regular stamp
    references: np.ndarray      # (steps,) types.REFERENCE_RECORD: the reference at each stamp
    rows: np.ndarray            # (steps, INTERNALS_SIZE): each step's logged row
    quat: np.ndarray            # (4,) scratch of the controller's commanded attitude
    states: np.ndarray          # (2,) types.STATE_RECORD scratch: the true state, the odometry


@kernel
def fly_kernel(plant: PlantData, controller: ControllerMemory, odometry: OdometryData,
               flight: FlightData, first: int, last_ns: int,
               t_ns: int) -> tuple[int, int, int, int]:
    """Fly steps ``first ..`` of the lockstep loop; return (outcome, next step, last stamp, t_ns).

    Per step k: the plant's state at ``stamps_ns[k]`` (``x``, its raw state, and ``t_ns``) is
    judged (:func:`metrics.state_diverged_kernel`), measured (``sensing``: the odometry
    model's kernel on ``odometry``), carried as odometry carries it
    (:func:`frames.odometry_velocity_kernel`), answered by the controller against
    ``references[k]`` (its row written into ``rows[k]``), and the plant integrates the command
    up to the next stamp. ``last_ns`` is the previous stamp (-1: none). A refused state or a
    non-finite command is a divergence; a step the command filters need other coefficients for
    returns NEEDS_FILTER_STEP at that step, nothing of it done.
    """
    x, stamps_ns, references, rows, quat = (flight.x, flight.stamps_ns, flight.references,
                                            flight.rows, flight.quat)
    period_ns, period_s = flight.period_ns, flight.period_s
    truth, state = flight.states[0], flight.states[1]
    last_step = stamps_ns.shape[0] - 1
    model = plant.params[0].model
    coefficients = controller.filter_coefficients
    max_step_s = controller.constants[0].max_step_s
    for k in range(first, last_step + 1):
        stamp = stamps_ns[k]
        plant_state_kernel(model, x, truth)
        reference = references[k]
        if state_diverged_kernel(truth, reference.position_m):
            return DIVERGED, k, last_ns, t_ns
        if last_ns < 0 or stamp - last_ns == period_ns:
            step_s = period_s
        else:
            step_s = (stamp - last_ns) / 1e9
            if step_s <= max_step_s and step_s != coefficients[1, 0]:
                return NEEDS_FILTER_STEP, k, last_ns, t_ns
        if flight.sensing:
            measure_odometry(odometry.ring, odometry.count, odometry.sigmas, truth,
                             odometry.normals[k], state)
        else:
            flight.states[1] = truth
        odometry_velocity_kernel(state)
        status = controller_kernel.controller_step(controller, stamp / 1e9, state, reference,
                                                   step_s, rows[k], quat)
        if status != controller_kernel.OK:
            return DIVERGED, k, last_ns, t_ns
        last_ns = stamp
        inputs = rows[k, AT.inputs:AT.inputs + 4]
        for i in range(4):
            if not np.isfinite(inputs[i]):
                return DIVERGED, k + 1, last_ns, t_ns
        if k < last_step:
            t_ns = advance_plant(plant, x, t_ns, stamps_ns[k + 1] - stamp, inputs)
    return FLOWN, last_step + 1, last_ns, t_ns


def run_closed_loop(scenario: Scenario, controller_name: str,
                    vehicle: VehicleParams | None = None,
                    gains: dict | None = None, *,
                    controller: Controller | None = None,
                    stamps_ns: Sequence[int] | None = None) -> tuple[FlightLog, bool]:
    """Fly ``scenario`` with one controller, without ROS.

    Parameters
    ----------
    scenario : Scenario
    controller_name : str
        One of ``controllers.CONTROLLER_TYPES``.
    vehicle : VehicleParams, optional
        Vehicle parameters; default ``config/vehicle.yaml``, with the scenario's ``vehicle:``
        values (``scenario.flown_vehicle``). The plant and the controller share them (the
        paper's setting: the controller knows the nominal model) unless the scenario's
        ``plant_vehicle.scale`` or ``plant:`` give the plant what the controller does not know.
    gains : dict, optional
        The controller node's nested parameters; default ``config/controller.yaml``.
    controller : Controller, optional
        An already-built controller to use instead of ``make_controller(controller_name, ...)``
        (its ``dt_s`` must be the scenario's control period).
    stamps_ns : sequence of int, optional
        The control stamps (ns, increasing, from 0, each difference a multiple of the plant's
        physics step); default one per control period up to the duration. The controller gets
        each stamp difference as its step (``timebase.control_step_s``).

    Returns
    -------
    (FlightLog, bool)
        The log (one row per control step actually taken) and whether the flight diverged
        (state non-finite, > 50 m from the reference or tilted beyond 90 degrees, or a state
        the controller refuses, ``InputRefused``; the loop stops there). Never raises for a
        loaded scenario, however large its finite numbers: a blow-up is a divergence.
    """
    vehicle = load_vehicle() if vehicle is None else vehicle
    period_ns = scenario.control_period_ns
    if controller is None:
        from anfitsmc_ros.core.controllers import make_controller
        controller = make_controller(controller_name, flown_vehicle(scenario, vehicle), gains,
                                     ns_to_s(period_ns))
    plant = make_plant(scenario, vehicle)
    odometry = OdometryModel(scenario.sensing)
    times_s, samples, knots = _knot_table(scenario.trajectory, scenario.duration_s, period_ns)
    if not hasattr(controller, 'kernel_args'):
        # Any object with update() (types.Controller): the same loop, one Python call a step.
        stamps = (range(0, len(times_s) * period_ns, period_ns) if stamps_ns is None
                  else stamps_ns)
        return fly_steps(_SimulatedPlant(plant, odometry, stamps), controller,
                         PiecewiseTrajectory(times_s, samples), len(stamps), period_ns)
    if stamps_ns is None:
        stamps = np.arange(len(times_s), dtype=np.int64) * period_ns
        references = knots
    else:
        stamps = np.array([int(t) for t in stamps_ns], dtype=np.int64)
        trajectory = PiecewiseTrajectory(times_s, samples)
        references = _reference_records([trajectory.sample(ns_to_s(int(t))) for t in stamps])
    steps = len(stamps)
    odometry_data = (OdometryData.none() if odometry.spec is None
                     else odometry.kernel_data(steps))
    rows = np.zeros((steps, INTERNALS_SIZE))
    flight = FlightData(odometry.spec is not None, plant.kernel_state(), stamps, period_ns,
                        controller.dt_s, references, rows, np.zeros(4),
                        np.zeros(2, STATE_RECORD))
    step, last_ns, t_ns = 0, -1, plant.t_ns
    while True:
        outcome, step, last_ns, t_ns = fly_kernel(
            plant.kernel_data(), controller.kernel_args(), odometry_data, flight, step, last_ns,
            t_ns)
        if outcome != NEEDS_FILTER_STEP:
            break
        controller.roll_filter.prepare(ns_to_s(int(stamps[step]) - last_ns))
    plant.t_ns = t_ns
    taken = step if outcome == DIVERGED else steps
    return FlightLog.from_internals(rows[:taken]), outcome == DIVERGED


class SteppedPlant(Protocol):
    """What :func:`fly_steps` flies: a plant observed and commanded once per control step."""

    def observe(self, k: int) -> tuple[int, VehicleState]:
        """Return step ``k``'s stamp (ns) and the state divergence is judged on."""

    def odometry(self, observed: VehicleState) -> VehicleState:
        """Return the state the controller gets for the observed one, as odometry carries it."""

    def flyable(self, command: Command) -> bool:
        """Whether every value of ``command`` the plant reads is finite."""

    def fly(self, k: int, t_ns: int, command: Command) -> None:
        """Hold ``command``, answered at ``t_ns``, up to step ``k + 1``."""


def fly_steps(plant: SteppedPlant, controller: Controller, reference: PiecewiseTrajectory,
              steps: int, period_ns: int) -> tuple[FlightLog, bool]:
    """:func:`fly_kernel`'s loop on Python parts, one ``update()`` a step.

    Per step k: the plant's stamp and state; the reference at that stamp; divergence judged;
    the controller answers the odometry of the state over the stamp difference
    (``timebase.control_step_s``); the row logged; the plant flies the command up to the next
    stamp (the last answer is logged, not flown). Returns the log and whether it diverged.
    """
    rows = []
    diverged = False
    last_ns = None
    for k in range(steps):
        t_ns, observed = plant.observe(k)
        t_s = ns_to_s(t_ns)
        target = reference.sample(t_s)
        if state_diverged(observed, target):
            diverged = True
            break
        state = plant.odometry(observed)
        try:
            command = controller.update(t_s, state, target,
                                        control_step_s(t_ns, last_ns, period_ns))
        except InputRefused:    # a state too large for the law's arithmetic: it has diverged
            diverged = True
            break
        last_ns = t_ns
        rows.append(pack(t_s, target, command))
        if not plant.flyable(command):
            diverged = True
            break
        if k < steps - 1:
            plant.fly(k, t_ns, command)
    stack = np.array(rows) if rows else np.zeros((0, INTERNALS_SIZE))
    return FlightLog.from_internals(stack), diverged


class _SimulatedPlant:
    """A :class:`Plant` with its odometry model at given stamps, as a :class:`SteppedPlant`."""

    def __init__(self, plant: Plant, odometry: OdometryModel, stamps_ns: Sequence[int]):
        self._plant, self._odometry, self._stamps_ns = plant, odometry, stamps_ns

    def observe(self, k: int) -> tuple[int, VehicleState]:
        # Divergence is the plant's, as plant_sim judges it, not the odometry's.
        return int(self._stamps_ns[k]), self._plant.state()

    def odometry(self, observed: VehicleState) -> VehicleState:
        state = self._odometry.measure(observed)
        # The controller sees the state as odometry carries it (twist in the body frame), so
        # a flight through ROS computes bit for bit the same (frames.odometry_velocity).
        state.velocity_mps = odometry_velocity(state.quaternion_wxyz, state.velocity_mps)
        return state

    def flyable(self, command: Command) -> bool:
        return bool(np.all(np.isfinite(command.inputs())))

    def fly(self, k: int, t_ns: int, command: Command) -> None:
        self._plant.step(command.inputs(), int(self._stamps_ns[k + 1]) - t_ns)
