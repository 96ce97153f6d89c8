# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated vehicle: a model, its disturbance and fault schedules, stepped in integer ns.

``Plant.step(inputs, duration_ns)`` holds the commanded inputs ``U_ra`` constant over the
interval (zero-order hold) and integrates with RK4 at the physics step. The disturbance, the
additive actuator faults ``f_r`` (``U_r = U_ra + f_r``) and the motor effectiveness are evaluated
at every RK4 stage time; at the end of a step they are taken as the limit from the left, so a
term switching exactly on a physics-step boundary (the usual case: 5 s, 10 s) acts from that
boundary on, without leaking into the step before it. A switch inside a step is smeared over
that one step, as any fixed-step integrator does.

Time is an integer number of nanoseconds (``core.timebase``), so a flight driven over ROS (stamps
in ns) and the batch simulator step through exactly the same instants.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.dynamics import PaperModel, RigidBodyModel, rk4_step_stages
from anfitsmc_ros.core.frames import (body_rates_from_euler_rates, euler_rates_from_body_rates,
                                      euler_to_quat, quat_normalize, quat_to_euler)
from anfitsmc_ros.core.mixer import hover_motor_speed_radps, rotor_coefficients, unmix
from anfitsmc_ros.core.scenario import (MODELS, MotorFault, PlantEffects, Scenario, Schedule,
                                        flown_vehicle, motor_effectiveness_at, stuck_speeds_at)
from anfitsmc_ros.core.timebase import NS_PER_S, ns_to_s
from anfitsmc_ros.core.types import AXES, INPUTS, VehicleState
from anfitsmc_ros.core.vehicle import VehicleParams, scaled_vehicle


class Plant:
    """A vehicle model with its schedules, integrated by RK4 at ``physics_dt_ns``.

    Parameters
    ----------
    model : {'paper', 'rigid_body'}
        Which right-hand side of ``core.dynamics`` to integrate.
    vehicle : VehicleParams
        The vehicle parameters (``core.vehicle.load_vehicle``).
    initial_state : VehicleState
        The state at ``t_ns``; for the paper model converted to ZYX Euler angles and rates.
    physics_dt_ns : int
        The RK4 step.
    disturbances, actuator_faults : Schedule, optional
        Lumped disturbance (6 channels, ``types.AXES``) and additive input faults (4 channels,
        ``types.INPUTS``).
    motor_faults : sequence of MotorFault, optional
        Loss of effectiveness or a stuck motor, per motor (rigid-body model only).
    t_ns : int
        The initial time.
    effects : PlantEffects, optional
        Motor lag, rotor and body drag (rigid-body model only). With a motor lag the rotors
        start at the hover speed of ``vehicle`` (the vehicle at rest, carrying its weight).
    """

    def __init__(self, model: str, vehicle: VehicleParams, initial_state: VehicleState,
                 physics_dt_ns: int, disturbances: Schedule | None = None,
                 actuator_faults: Schedule | None = None,
                 motor_faults: Sequence[MotorFault] = (), t_ns: int = 0,
                 effects: PlantEffects | None = None):
        if model not in MODELS:
            raise ValueError(f'model must be one of {", ".join(MODELS)}, got {model!r}')
        if int(physics_dt_ns) <= 0:
            raise ValueError(f'physics_dt_ns must be > 0, got {physics_dt_ns}')
        if motor_faults and model != 'rigid_body':
            raise ValueError("motor faults need the rigid_body model (the paper's has no motors)")
        effects = effects or PlantEffects()
        if effects and model != 'rigid_body':
            raise ValueError("plant effects need the rigid_body model (the paper's has no "
                             'motors)')
        self.model = model
        self.vehicle = vehicle
        self.physics_dt_ns = int(physics_dt_ns)
        self.t_ns = int(t_ns)
        self._disturbances = disturbances or Schedule((), len(AXES))
        self._faults = actuator_faults or Schedule((), len(INPUTS))
        self._motor_faults = tuple(motor_faults)
        self._stuck = any(f.stuck_speed_radps is not None for f in self._motor_faults)
        self._lag = effects.motor_time_constant_s > 0.0
        self._coeffs = rotor_coefficients(vehicle)
        self._speed_sq_limits = (vehicle.motor_speed_min_radps ** 2,
                                 vehicle.motor_speed_max_radps ** 2)
        self._inputs = [0.0, 0.0, 0.0, 0.0]
        self._switch_times_s = frozenset(
            self._disturbances.switch_times_s + self._faults.switch_times_s
            + tuple(t for f in self._motor_faults for t in (f.start_s, f.end_s)))
        position = [float(v) for v in initial_state.position_m]
        velocity = [float(v) for v in initial_state.velocity_mps]
        if model == 'paper':
            euler = quat_to_euler(quat_normalize(initial_state.quaternion_wxyz))
            rates = euler_rates_from_body_rates(euler, initial_state.body_rates_radps)
            self._x = position + velocity + euler.tolist() + rates.tolist()
            self._rhs = PaperModel(vehicle).rhs
        else:
            quat = quat_normalize(initial_state.quaternion_wxyz)
            self._x = (position + velocity + quat.tolist()
                       + [float(v) for v in initial_state.body_rates_radps])
            if self._lag:
                self._x += [min(max(hover_motor_speed_radps(vehicle),
                                    vehicle.motor_speed_min_radps),
                                vehicle.motor_speed_max_radps)] * 4
            self._rhs = RigidBodyModel(vehicle, effects.motor_time_constant_s,
                                       effects.rotor_drag_n_s_per_m,
                                       effects.body_drag_quadratic_n_s2_per_m2).rhs
        if not all(math.isfinite(v) for v in self._x):
            raise ValueError(f'initial state is not finite: {initial_state}')

    # ------------------------------------------------------------------------ read-out
    @property
    def t_s(self) -> float:
        """The plant time in seconds."""
        return ns_to_s(self.t_ns)

    def raw_state(self) -> np.ndarray:
        """Return the model's own state vector.

        12 entries for the paper model, 13 for the rigid body, 17 with the rotor speeds of a
        motor lag.
        """
        return np.array(self._x)

    def state(self) -> VehicleState:
        """Return the state every controller sees: ENU position/velocity, quaternion, FLU rates."""
        x = self._x
        if self.model == 'paper':
            euler = x[6:9]
            try:
                quat = euler_to_quat(*euler)
                body_rates = body_rates_from_euler_rates(euler, x[9:12])
            except (ArithmeticError, ValueError):   # an infinite angle: math.cos(inf) raises
                quat, body_rates = np.full(4, math.nan), np.full(3, math.nan)
            return VehicleState(np.array(x[0:3]), np.array(x[3:6]), quat, body_rates)
        return VehicleState(np.array(x[0:3]), np.array(x[3:6]), np.array(x[6:10]),
                            np.array(x[10:13]))

    def disturbance(self) -> np.ndarray:
        """Return the lumped disturbance (6,) now.

        It is m/s^2 on x, y, z and rad/s^2 on roll, pitch, yaw.
        """
        return np.array(self._disturbances.at(self.t_s))

    def applied_inputs(self) -> np.ndarray:
        """``U_r = U_ra + f_r`` now, from the inputs of the last step (zeros before any)."""
        return np.array(self._applied(self.t_s))

    def motor_speeds_radps(self) -> np.ndarray:
        """Motor speeds (4,) now for the held inputs, within the motor limits.

        For the rigid-body model these are the speeds that drive it (with a motor lag, the
        rotors' own speeds; with a stuck motor, its speed); for the paper's model, which has
        no motors, the speeds the mixer implies for the applied inputs.
        """
        if self._lag:
            return np.array(self._x[13:17])
        if self.model == 'rigid_body':
            return np.array(self._stage_input(self.t_s)[0:4])
        return np.array(self._speeds(self._applied(self.t_s)))

    # ------------------------------------------------------------------------ stepping
    def step(self, inputs: Sequence[float], duration_ns: int) -> None:
        """Hold ``inputs`` ``[U1..U4]`` (N, N*m) for ``duration_ns`` and integrate.

        A state that overflows on the way is set to NaN (the plant reports divergence through
        :meth:`state`; it does not raise for any finite inputs).

        Raises
        ------
        ValueError
            If the inputs are not four finite numbers or ``duration_ns`` is not a positive
            multiple of the physics step.
        """
        values = [float(v) for v in inputs]
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise ValueError(f'plant inputs must be 4 finite numbers [U1..U4], got {inputs!r}')
        duration_ns = int(duration_ns)
        h_ns = self.physics_dt_ns
        if duration_ns <= 0 or duration_ns % h_ns:
            raise ValueError(f'step duration {duration_ns} ns must be a positive multiple of '
                             f'the physics step {h_ns} ns')
        self._inputs = values
        h_s = h_ns / NS_PER_S
        rhs, x = self._rhs, self._x
        stage_input = self._stage_input
        if self.model == 'paper' and not self._faults:
            # The common case, without the general path's per-stage copies: the held inputs
            # followed by the disturbance at the stage time.
            if self._disturbances:
                disturbance_at = self._disturbances.at

                def stage_input(t: float, left: bool = False) -> list[float]:
                    return values + disturbance_at(t, left)
            else:
                constant = values + [0.0] * 6

                def stage_input(t: float, left: bool = False) -> list[float]:
                    return constant
        t_ns = self.t_ns
        rigid = self.model == 'rigid_body'
        switches = self._switch_times_s
        # A state that leaves the floats (a huge or non-finite state or input makes math.cos
        # or ** fail) becomes NaN: the plant then reports divergence through its state
        # (metrics.state_diverged) instead of raising. try costs nothing while nothing fails.
        try:
            u_start = stage_input(ns_to_s(t_ns))
            for _ in range(duration_ns // h_ns):
                t_s = ns_to_s(t_ns)
                if t_s in switches:
                    # A schedule switches here: the step after it starts from the new value (the
                    # previous step ended on the value before the switch).
                    u_start = stage_input(t_s)
                t_mid_s = (2 * t_ns + h_ns) / (2 * NS_PER_S)
                t_end_s = ns_to_s(t_ns + h_ns)
                u_mid = stage_input(t_mid_s)
                u_end = stage_input(t_end_s, True)
                x = rk4_step_stages(rhs, t_s, x, (u_start, u_mid, u_end), h_s, t_mid_s, t_end_s)
                if rigid:
                    # RK4 does not preserve the unit norm; renormalise so R(q) stays a rotation.
                    qw, qx, qy, qz = x[6:10]
                    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
                    if norm > 0.0 and math.isfinite(norm):
                        x[6:10] = [qw / norm, qx / norm, qy / norm, qz / norm]
                u_start = u_end
                t_ns += h_ns
        except (ArithmeticError, ValueError):
            x = [math.nan] * len(self._x)
            t_ns = self.t_ns + duration_ns
        self._x = x
        self.t_ns = t_ns

    def _applied(self, t_s: float, left: bool = False) -> list[float]:
        if not self._faults:
            return list(self._inputs)
        return [u + f for u, f in zip(self._inputs, self._faults.at(t_s, left))]

    def _speeds(self, applied: Sequence[float]) -> list[float]:
        low, high = self._speed_sq_limits
        return [math.sqrt(low if w_sq < low else high if w_sq > high else w_sq)
                for w_sq in unmix(applied, *self._coeffs)]

    def _stage_input(self, t_s: float, left: bool = False) -> list[float]:
        """Return the model input at one RK4 stage time (``left``: the limit from the left)."""
        applied = self._applied(t_s, left)
        disturbance = self._disturbances.at(t_s, left) if self._disturbances else [0.0] * 6
        if self.model == 'paper':
            return applied + disturbance
        speeds = self._speeds(applied)
        if self._stuck:
            low, high = self._speed_sq_limits
            for i, stuck in enumerate(stuck_speeds_at(self._motor_faults, t_s, left)):
                if stuck is not None:
                    speeds[i] = min(max(stuck, math.sqrt(low)), math.sqrt(high))
        return speeds + motor_effectiveness_at(self._motor_faults, t_s, left) + disturbance


def make_plant(scenario: Scenario, vehicle: VehicleParams) -> Plant:
    """Build the plant a scenario describes, at its initial state and t = 0.

    ``vehicle`` is the nominal vehicle; the scenario's ``vehicle:`` values
    (:func:`~anfitsmc_ros.core.scenario.flown_vehicle`, the controller's vehicle too) and then
    its ``plant_vehicle_scale``, if any, are applied to a copy for the plant.

    Raises
    ------
    ConfigError
        If the control period is not a whole multiple of the physics step, or the scaled
        vehicle is invalid.
    """
    period_ns = scenario.control_period_ns
    physics_ns = scenario.physics_dt_ns
    if physics_ns <= 0 or period_ns % physics_ns:
        raise ConfigError(scenario.source, 'control_rate_hz',
                          f'the control period ({period_ns} ns) must be a whole multiple of '
                          f'physics_dt_s ({physics_ns} ns)')
    vehicle = flown_vehicle(scenario, vehicle)
    if scenario.plant_vehicle_scale:
        # The plant flies its own vehicle; the caller's (the controller's) stays nominal.
        vehicle = scaled_vehicle(vehicle, scenario.plant_vehicle_scale,
                                 f'{scenario.source} (plant_vehicle.scale)')
    return Plant(scenario.model, vehicle, scenario.initial_state, physics_ns,
                 scenario.disturbances, scenario.actuator_faults, scenario.motor_faults,
                 effects=scenario.plant_effects)
