# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The ROS-free closed loop: plant and controller stepped in integer-nanosecond control steps.

It follows the lockstep of docs/SYSTEM_RULES.md#lockstep exactly, so a flight through ROS
reproduces it: at step k, ``t_k = ns_to_s(k * period_ns)``; the plant's state at t_k is the
odometry; the reference is the scenario trajectory sampled at the knots the reference node sends
(:func:`reference.trajectory_knots`, interpolated by :class:`reference.PiecewiseTrajectory`);
the controller answers with a command stamped t_k; the plant integrates one control period with
it held. The last step (t = duration) is answered and logged but not integrated further.
Fed other control stamps (``stamps_ns``: a jittered or late sampling), the plant flies the
stamp differences and the controller integrates over them, as the controller node does.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from anfitsmc_ros.core.controllers.base import InputRefused
from anfitsmc_ros.core.frames import odometry_velocity
from anfitsmc_ros.core.internals import INTERNALS_SIZE, pack
from anfitsmc_ros.core.metrics import FlightLog, state_diverged
from anfitsmc_ros.core.plant import make_plant
from anfitsmc_ros.core.reference import PiecewiseTrajectory, trajectory_knots
from anfitsmc_ros.core.scenario import Scenario, flown_vehicle
from anfitsmc_ros.core.sensing import OdometryModel
from anfitsmc_ros.core.timebase import control_step_s, ns_to_s
from anfitsmc_ros.core.types import Controller
from anfitsmc_ros.core.vehicle import VehicleParams, load_vehicle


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
    times_s, samples = trajectory_knots(scenario.trajectory, scenario.duration_s, period_ns)
    reference = PiecewiseTrajectory(times_s, samples)
    if stamps_ns is None:
        stamps_ns = [k * period_ns for k in range(len(times_s))]
    last_step = len(stamps_ns) - 1
    rows = []
    diverged = False
    last_ns = None
    for k in range(last_step + 1):
        t_ns = int(stamps_ns[k])
        t_s = ns_to_s(t_ns)
        truth = plant.state()
        target = reference.sample(t_s)
        # Divergence is the plant's, as plant_sim judges it, not the odometry's.
        if state_diverged(truth, target):
            diverged = True
            break
        state = odometry.measure(truth)
        # The controller sees the state as odometry carries it (twist in the body frame), so
        # a flight through ROS computes bit for bit the same (frames.odometry_velocity).
        state.velocity_mps = odometry_velocity(state.quaternion_wxyz, state.velocity_mps)
        try:
            command = controller.update(t_s, state, target,
                                        control_step_s(t_ns, last_ns, period_ns))
        except InputRefused:    # a state too large for the law's arithmetic: it has diverged
            diverged = True
            break
        last_ns = t_ns
        rows.append(pack(t_s, target, command))
        inputs = command.inputs()
        if not np.all(np.isfinite(inputs)):
            diverged = True
            break
        if k < last_step:
            plant.step(inputs, int(stamps_ns[k + 1]) - t_ns)
    stack = np.array(rows) if rows else np.zeros((0, INTERNALS_SIZE))
    return FlightLog.from_internals(stack), diverged
