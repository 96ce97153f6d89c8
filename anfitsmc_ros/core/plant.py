# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated vehicle: a model, its disturbance and fault schedules, stepped in integer ns.

``Plant.step(inputs, duration_ns)`` holds the inputs over the interval and integrates RK4 at the
physics step; the stepping is one compiled kernel, :func:`advance_plant`, on the plant's record
(:class:`PlantData`), which a compiled closed loop calls too. Stage times, left limits and the
kernel's calling convention: docs/CORE.md, section 3 "Plant".
"""
from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.dynamics import (MODEL_INPUT, MODEL_PAPER, MODEL_RIGID_BODY,
                                        MOTOR_LAG_FIELDS, PAPER_FIELDS,
                                        RIGID_BODY_FIELDS, RK4_SCRATCH, model_params,
                                        rk4_advance, state_record, state_values)
from anfitsmc_ros.core.frames import (body_rates_from_euler_rates_kernel,
                                      euler_rates_from_body_rates, euler_to_quat_kernel,
                                      quat_normalize, quat_to_euler)
from anfitsmc_ros.core.jit import hot_kernel, kernel
from anfitsmc_ros.core.mixer import hover_motor_speed_radps, unmix_kernel
from anfitsmc_ros.core.scenario import MODELS, PlantEffects, Scenario, flown_vehicle
from anfitsmc_ros.core.schedules import (CompiledSchedule, MotorFault, Schedule,
                                         motor_effectiveness_kernel, motor_fault_array,
                                         schedule_at_kernel, stuck_speeds_kernel)
from anfitsmc_ros.core.timebase import NS_PER_S, ns_to_s
from anfitsmc_ros.core.types import AXES, INPUTS, STATE_RECORD, VehicleState, state_of_record
from anfitsmc_ros.core.vehicle import VehicleParams, scaled_vehicle

#: The record of ``PlantData.work``: the scratch of ``dynamics.rk4_advance`` (each a
#: ``dynamics.MODEL_STATE``), then the model's input at the three stage times of a step (each a
#: ``dynamics.MODEL_INPUT``).
PLANT_SCRATCH = np.dtype([*((name, RK4_SCRATCH.fields[name][0]) for name in RK4_SCRATCH.names),
                          *((name, MODEL_INPUT) for name in ('u_start', 'u_mid', 'u_end'))])


class PlantData(NamedTuple):
    """A plant as its kernels read it: the model, its schedules, its scratch.

    The arrays are the plant's own (``work`` is overwritten by every call): one flight per
    plant, one thread at a time.
    """

    params: np.ndarray                  # (1,) dynamics.MODEL_PARAMS: the model's constants
    physics_dt_ns: int                  # the RK4 step
    switch_times_s: np.ndarray          # sorted: where any schedule switches
    disturbances: CompiledSchedule      # 6 channels (types.AXES), m/s^2 and rad/s^2
    faults_on: bool                     # any additive actuator fault at all
    actuator_faults: CompiledSchedule   # 4 channels (types.INPUTS), N and N*m
    motor_faults: np.ndarray            # (n,) schedules.MOTOR_FAULT
    stuck_on: bool                      # any stuck motor among them
    work: np.ndarray                    # (1,) PLANT_SCRATCH: RK4's stages, the stage inputs


@hot_kernel
def applied_inputs_kernel(faults_on: bool, faults: CompiledSchedule, inputs: np.ndarray,
                          t_s: float, left: bool, out: np.ndarray) -> bool:
    """Write ``U_r = U_ra + f_r`` (4,) at ``t_s`` into ``out``; True if it failed."""
    if not faults_on:
        for i in range(4):
            out[i] = inputs[i]
        return False
    failed = schedule_at_kernel(faults, t_s, left, out)
    for i in range(4):
        out[i] = inputs[i] + out[i]
    return failed


@hot_kernel
def motor_speeds_kernel(p: np.void, applied: np.ndarray, out: np.ndarray) -> None:
    """Write the motor speeds the mixer implies for the applied inputs (4,) into ``out`` (4,).

    Within the motor limits; ``p`` is the model's ``MODEL_PARAMS`` record; ``out`` may be
    ``applied``.
    """
    low, high = p.motor_speed_sq_min, p.motor_speed_sq_max
    w1, w2, w3, w4 = unmix_kernel(applied[0], applied[1], applied[2], applied[3],
                                  p.thrust_coeff_n_s2, p.arm_length_m, p.torque_coeff_nm_s2,
                                  p.x_layout)
    for i, w_sq in enumerate((w1, w2, w3, w4)):
        out[i] = math.sqrt(low if w_sq < low else high if w_sq > high else w_sq)


@hot_kernel
def stage_input_kernel(plant: PlantData, inputs: np.ndarray, t_s: float, left: bool,
                       u: np.void) -> bool:
    """Write the model input at one RK4 stage time into ``u``; True if a schedule failed.

    ``u`` is a ``dynamics.MODEL_INPUT``: the applied inputs and the disturbance; for the rigid
    body also the motor speeds (stuck motors held) and the motor effectiveness. ``left``: the
    limit from the left.
    """
    p = plant.params[0]
    applied = u.applied_inputs
    failed = applied_inputs_kernel(plant.faults_on, plant.actuator_faults, inputs, t_s, left,
                                   applied)
    failed = schedule_at_kernel(plant.disturbances, t_s, left, u.disturbance) or failed
    if p.model == MODEL_PAPER:
        return failed
    speeds, effectiveness = u.rotor_speeds_radps, u.effectiveness
    motor_speeds_kernel(p, applied, speeds)
    if plant.stuck_on:
        # The stuck speeds go where the effectiveness goes next.
        stuck_speeds_kernel(plant.motor_faults, t_s, left, effectiveness)
        low, high = math.sqrt(p.motor_speed_sq_min), math.sqrt(p.motor_speed_sq_max)
        for i in range(4):
            stuck = effectiveness[i]
            if not math.isnan(stuck):
                # The stuck speed clamped into the rotor's speed range.
                held = low if low > stuck else stuck
                speeds[i] = high if high < held else held
    motor_effectiveness_kernel(plant.motor_faults, t_s, left, effectiveness)
    return failed


@kernel
def advance_plant(plant: PlantData, x: np.ndarray, t_ns: int, duration_ns: int,
                  inputs: np.ndarray) -> int:
    """Integrate the plant over one held-input interval, in place on ``x``; return the new time.

    ``x`` is the plant's state, a (1,) ``dynamics.MODEL_STATE`` array (``Plant.kernel_state``).

    ``inputs`` ``[U1..U4]`` (finite) are held for ``duration_ns`` (a positive multiple of
    ``plant.physics_dt_ns``) from ``t_ns``: RK4 steps of the physics step, the schedules at
    the stage times, the step ends at their left limits and a switching time re-evaluated from
    its right, the quaternion renormalised after each step.
    Where the model has no value (an infinite angle, a rotor speed whose square overflows) the
    whole state becomes NaN and the time still advances by ``duration_ns``.
    """
    p = plant.params[0]
    switch_times_s, h_ns = plant.switch_times_s, plant.physics_dt_ns
    work = plant.work[0]
    rigid = p.model == MODEL_RIGID_BODY
    h_s = h_ns / NS_PER_S
    state = x[0]
    # The stage inputs are fields of work, swapped rather than copied from step to step.
    u_start, u_mid, u_end = work.u_start, work.u_mid, work.u_end
    t_s = t_ns / NS_PER_S
    failed = stage_input_kernel(plant, inputs, t_s, False, u_start)
    # switch_times_s is sorted and the step times increase: the next one is an index.
    next_switch, switches = 0, switch_times_s.shape[0]
    t = t_ns
    for _ in range(duration_ns // h_ns):
        if failed:
            break
        t_s = t / NS_PER_S
        while next_switch < switches and switch_times_s[next_switch] < t_s:
            next_switch += 1
        if next_switch < switches and switch_times_s[next_switch] == t_s:
            # A schedule switches here: the step after it starts from the new value (the
            # previous step ended on the value before the switch).
            failed = stage_input_kernel(plant, inputs, t_s, False, u_start) or failed
        t_mid_s = (2 * t + h_ns) / (2 * NS_PER_S)
        t_end_s = (t + h_ns) / NS_PER_S
        failed = stage_input_kernel(plant, inputs, t_mid_s, False, u_mid) or failed
        failed = stage_input_kernel(plant, inputs, t_end_s, True, u_end) or failed
        if failed:
            break
        failed = rk4_advance(state, u_start, u_mid, u_end, h_s, p, work)
        if failed:
            break
        if rigid:
            # RK4 does not preserve the unit norm; renormalise so R(q) stays a rotation.
            q = state.quaternion_wxyz
            qw, qx, qy, qz = q[0], q[1], q[2], q[3]
            norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            if norm > 0.0 and math.isfinite(norm):
                q[0], q[1], q[2], q[3] = qw / norm, qx / norm, qy / norm, qz / norm
        u_start, u_end = u_end, u_start
        t += h_ns
    if failed:
        # A state that leaves the floats becomes NaN: the plant then reports divergence
        # through its state (metrics.state_diverged) instead of raising.
        x.view(np.float64)[:] = math.nan
        return t_ns + duration_ns
    return t


@kernel
def plant_state_kernel(model: int, x: np.ndarray, out: np.void) -> None:
    """Write the state every controller sees into ``out`` (a ``types.STATE_RECORD``).

    ``x`` is the plant's (1,) ``dynamics.MODEL_STATE``. ENU position, velocity, quaternion wxyz
    (ENU <- FLU), FLU body rates: the rigid body's own fields; the paper model's ZYX Euler
    angles and rates converted (``frames.euler_to_quat``,
    ``frames.body_rates_from_euler_rates``), NaN attitude and rates for an infinite angle.
    """
    state = x[0]
    for i in range(3):
        out.position_m[i] = state.position_m[i]
        out.velocity_mps[i] = state.velocity_mps[i]
    q, rates = out.quaternion_wxyz, out.body_rates_radps
    if model != MODEL_PAPER:
        for i in range(4):
            q[i] = state.quaternion_wxyz[i]
        for i in range(3):
            rates[i] = state.body_rates_radps[i]
        return
    euler, euler_rates = state.euler_rad, state.euler_rates_radps
    roll, pitch, yaw = euler[0], euler[1], euler[2]
    if math.isinf(roll) or math.isinf(pitch) or math.isinf(yaw):
        q[:] = math.nan      # an infinite angle is no attitude
        rates[:] = math.nan
        return
    q[0], q[1], q[2], q[3] = euler_to_quat_kernel(roll, pitch, yaw)
    rates[0], rates[1], rates[2] = body_rates_from_euler_rates_kernel(
        roll, pitch, euler_rates[0], euler_rates[1], euler_rates[2])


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
        self._params = model_params(
            MODEL_PAPER if model == 'paper' else MODEL_RIGID_BODY, vehicle,
            effects.motor_time_constant_s, effects.rotor_drag_n_s_per_m,
            effects.body_drag_quadratic_n_s2_per_m2)
        self._lag = bool(self._params[0]['motor_lag'])
        self._inputs = np.zeros(4)
        switch_times_s = sorted(set(
            self._disturbances.switch_times_s + self._faults.switch_times_s
            + tuple(t for f in self._motor_faults for t in (f.start_s, f.end_s))))
        self._kernel_data = PlantData(
            params=self._params, physics_dt_ns=self.physics_dt_ns,
            switch_times_s=np.array(switch_times_s, dtype=float),
            disturbances=self._disturbances.compiled(), faults_on=bool(self._faults),
            actuator_faults=self._faults.compiled(),
            motor_faults=motor_fault_array(self._motor_faults),
            stuck_on=any(f.stuck_speed_radps is not None for f in self._motor_faults),
            work=np.zeros(1, PLANT_SCRATCH))
        position = [float(v) for v in initial_state.position_m]
        velocity = [float(v) for v in initial_state.velocity_mps]
        if model == 'paper':
            euler = quat_to_euler(quat_normalize(initial_state.quaternion_wxyz))
            rates = euler_rates_from_body_rates(euler, initial_state.body_rates_radps)
            x = position + velocity + euler.tolist() + rates.tolist()
            self._fields = PAPER_FIELDS
        else:
            quat = quat_normalize(initial_state.quaternion_wxyz)
            x = (position + velocity + quat.tolist()
                 + [float(v) for v in initial_state.body_rates_radps])
            self._fields = RIGID_BODY_FIELDS
            if self._lag:
                x += [min(max(hover_motor_speed_radps(vehicle), vehicle.motor_speed_min_radps),
                          vehicle.motor_speed_max_radps)] * 4
                self._fields = MOTOR_LAG_FIELDS
        #: (1,) dynamics.MODEL_STATE: the fields of ``self._fields`` are the model's state.
        self._x = state_record(self._fields, x)
        if not np.all(np.isfinite(x)):
            raise ValueError(f'initial state is not finite: {initial_state}')

    def kernel_data(self) -> PlantData:
        """Return the record :func:`advance_plant` takes (the plant's own arrays)."""
        return self._kernel_data

    # ------------------------------------------------------------------------ read-out
    @property
    def t_s(self) -> float:
        """The plant time in seconds."""
        return ns_to_s(self.t_ns)

    def kernel_state(self) -> np.ndarray:
        """Return the (1,) ``dynamics.MODEL_STATE`` that :func:`advance_plant` mutates in place."""
        return self._x

    def raw_state(self) -> np.ndarray:
        """Return the model's own state vector (a copy).

        The model's fields of ``dynamics.MODEL_STATE`` in order: 12 entries for the paper model
        (``dynamics.PAPER_FIELDS``), 13 for the rigid body, 17 with the rotor speeds of a motor
        lag.
        """
        return state_values(self._fields, self._x)

    def state(self) -> VehicleState:
        """Return the state every controller sees: ENU position/velocity, quaternion, FLU rates."""
        out = np.zeros(1, STATE_RECORD)
        plant_state_kernel(int(self._params[0]['model']), self._x, out[0])
        return state_of_record(out[0])

    def disturbance(self) -> np.ndarray:
        """Return the lumped disturbance (6,) now.

        It is m/s^2 on x, y, z and rad/s^2 on roll, pitch, yaw.
        """
        return np.array(self._disturbances.at(self.t_s))

    def applied_inputs(self) -> np.ndarray:
        """``U_r = U_ra + f_r`` now, from the inputs of the last step (zeros before any)."""
        return self._applied(self.t_s)

    def motor_speeds_radps(self) -> np.ndarray:
        """Motor speeds (4,) now for the held inputs, within the motor limits.

        For the rigid-body model these are the speeds that drive it (with a motor lag, the
        rotors' own speeds; with a stuck motor, its speed); for the paper's model, which has
        no motors, the speeds the mixer implies for the applied inputs.
        """
        if self._lag:
            return self._x[0]['rotor_speeds_radps'].copy()
        if self.model == 'rigid_body':
            return self._stage_input(self.t_s)['rotor_speeds_radps'].copy()
        out = self._applied(self.t_s)
        motor_speeds_kernel(self._params[0], out, out)
        return out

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
        self._inputs = np.array(values)
        self.t_ns = advance_plant(self._kernel_data, self._x, self.t_ns, duration_ns,
                                  self._inputs)

    def _applied(self, t_s: float) -> np.ndarray:
        out = np.empty(4)
        data = self._kernel_data
        if applied_inputs_kernel(data.faults_on, data.actuator_faults, self._inputs, t_s, False,
                                 out):
            raise ValueError('math domain error: an infinite actuator-fault angle')
        return out

    def _stage_input(self, t_s: float) -> np.void:
        """Return the model input (a MODEL_INPUT) at one RK4 stage time, from the right."""
        out = np.zeros(1, MODEL_INPUT)
        if stage_input_kernel(self._kernel_data, self._inputs, t_s, False, out[0]):
            raise ValueError('math domain error: an infinite schedule angle')
        return out[0]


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
