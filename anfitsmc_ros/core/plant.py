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
from anfitsmc_ros.core.dynamics import (MAX_STATE_SIZE, MODEL_PAPER, MODEL_RIGID_BODY,
                                        RIGID_BODY_INPUT_SIZE, RK4_FIELDS, model_params,
                                        rk4_rows, rk4_scratch)
from anfitsmc_ros.core.frames import (body_rates_from_euler_rates_kernel,
                                      euler_rates_from_body_rates, euler_to_quat_kernel,
                                      quat_normalize, quat_to_euler)
from anfitsmc_ros.core.jit import hot_kernel, kernel
from anfitsmc_ros.core.mixer import hover_motor_speed_radps, unmix_kernel
from anfitsmc_ros.core.scenario import MODELS, PlantEffects, Scenario, flown_vehicle
from anfitsmc_ros.core.schedules import (CompiledSchedule, MotorFault, Schedule,
                                         motor_effectiveness_rows, motor_fault_array,
                                         schedule_at_rows, stuck_speeds_rows)
from anfitsmc_ros.core.timebase import NS_PER_S, ns_to_s
from anfitsmc_ros.core.types import AXES, INPUTS, STATE_RECORD, VehicleState, state_of_record
from anfitsmc_ros.core.vehicle import VehicleParams, scaled_vehicle

_RK4 = rk4_scratch(MAX_STATE_SIZE)
#: The record of ``PlantData.work``: the scratch of ``dynamics.rk4_rows`` (as wide as the
#: largest state), then the model's input at the three stage times of a step (1, 14).
PLANT_SCRATCH = np.dtype([*((name, _RK4.fields[name][0]) for name in RK4_FIELDS),
                          *((name, np.float64, (1, RIGID_BODY_INPUT_SIZE))
                            for name in ('u_start', 'u_mid', 'u_end'))])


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
def applied_inputs_rows(faults_on: bool, faults: CompiledSchedule, inputs: np.ndarray,
                        t_s: float, left: bool, outs: np.ndarray, row: int) -> bool:
    """Write ``U_r = U_ra + f_r`` (4,) at ``t_s`` into ``outs[row, :4]``; True if it failed."""
    if not faults_on:
        for i in range(4):
            outs[row, i] = inputs[i]
        return False
    failed = schedule_at_rows(faults, t_s, left, outs, row, 0)
    for i in range(4):
        outs[row, i] = inputs[i] + outs[row, i]
    return failed


@hot_kernel
def motor_speeds_rows(p: np.void, outs: np.ndarray, row: int) -> None:
    """Turn the applied inputs ``outs[row, :4]`` into the motor speeds the mixer implies.

    In place, within the motor limits; ``p`` is the model's ``MODEL_PARAMS`` record.
    """
    low, high = p.motor_speed_sq_min, p.motor_speed_sq_max
    w1, w2, w3, w4 = unmix_kernel(outs[row, 0], outs[row, 1], outs[row, 2], outs[row, 3],
                                  p.thrust_coeff_n_s2, p.arm_length_m, p.torque_coeff_nm_s2,
                                  p.x_layout)
    for i, w_sq in enumerate((w1, w2, w3, w4)):
        outs[row, i] = math.sqrt(low if w_sq < low else high if w_sq > high else w_sq)


@hot_kernel
def stage_input_rows(plant: PlantData, inputs: np.ndarray, t_s: float, left: bool,
                     outs: np.ndarray, row: int) -> bool:
    """Write the model input at one RK4 stage time into ``outs[row]``; True if a schedule failed.

    Paper model: ``U_r`` (4) and the disturbance (6). Rigid body: motor speeds (4, stuck
    motors held), motor effectiveness (4), disturbance (6). ``left``: the limit from the left.
    """
    p = plant.params[0]
    failed = applied_inputs_rows(plant.faults_on, plant.actuator_faults, inputs, t_s, left,
                                 outs, row)
    if p.model == MODEL_PAPER:
        return schedule_at_rows(plant.disturbances, t_s, left, outs, row, 4) or failed
    failed = schedule_at_rows(plant.disturbances, t_s, left, outs, row, 8) or failed
    motor_speeds_rows(p, outs, row)
    if plant.stuck_on:
        # The stuck speeds go where the effectiveness goes next (columns 4..7).
        stuck_speeds_rows(plant.motor_faults, t_s, left, outs, row, 4)
        low, high = math.sqrt(p.motor_speed_sq_min), math.sqrt(p.motor_speed_sq_max)
        for i in range(4):
            stuck = outs[row, 4 + i]
            if not math.isnan(stuck):
                # The stuck speed clamped into the rotor's speed range.
                held = low if low > stuck else stuck
                outs[row, i] = high if high < held else held
    motor_effectiveness_rows(plant.motor_faults, t_s, left, outs, row, 4)
    return failed


@kernel
def advance_plant(plant: PlantData, x: np.ndarray, t_ns: int, duration_ns: int,
                  inputs: np.ndarray) -> int:
    """Integrate the plant over one held-input interval, in place on ``x``; return the new time.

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
    state = x.reshape((1, x.shape[0]))
    # The stage inputs are fields of work, swapped rather than copied from step to step.
    u_start, u_mid, u_end = work.u_start, work.u_mid, work.u_end
    t_s = t_ns / NS_PER_S
    failed = stage_input_rows(plant, inputs, t_s, False, u_start, 0)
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
            failed = stage_input_rows(plant, inputs, t_s, False, u_start, 0) or failed
        t_mid_s = (2 * t + h_ns) / (2 * NS_PER_S)
        t_end_s = (t + h_ns) / NS_PER_S
        failed = stage_input_rows(plant, inputs, t_mid_s, False, u_mid, 0) or failed
        failed = stage_input_rows(plant, inputs, t_end_s, True, u_end, 0) or failed
        if failed:
            break
        failed = rk4_rows(state, u_start, u_mid, u_end, h_s, p, work)
        if failed:
            break
        if rigid:
            # RK4 does not preserve the unit norm; renormalise so R(q) stays a rotation.
            qw, qx, qy, qz = x[6], x[7], x[8], x[9]
            norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            if norm > 0.0 and math.isfinite(norm):
                x[6], x[7], x[8], x[9] = qw / norm, qx / norm, qy / norm, qz / norm
        u_start, u_end = u_end, u_start
        t += h_ns
    if failed:
        # A state that leaves the floats becomes NaN: the plant then reports divergence
        # through its state (metrics.state_diverged) instead of raising.
        x[:] = math.nan
        return t_ns + duration_ns
    return t


@kernel
def plant_state_kernel(model: int, x: np.ndarray, out: np.void) -> None:
    """Write the state every controller sees into ``out`` (a ``types.STATE_RECORD``).

    ENU position, velocity, quaternion wxyz (ENU <- FLU), FLU body rates; the rigid body's
    state starts with them, the paper model's ZYX Euler angles and rates are converted
    (``frames.euler_to_quat``, ``frames.body_rates_from_euler_rates``), NaN attitude and rates
    for an infinite angle.
    """
    for i in range(3):
        out.position_m[i] = x[i]
        out.velocity_mps[i] = x[3 + i]
    q, rates = out.quaternion_wxyz, out.body_rates_radps
    if model != MODEL_PAPER:
        for i in range(4):
            q[i] = x[6 + i]
        for i in range(3):
            rates[i] = x[10 + i]
        return
    roll, pitch, yaw = x[6], x[7], x[8]
    if math.isinf(roll) or math.isinf(pitch) or math.isinf(yaw):
        q[:] = math.nan      # an infinite angle is no attitude
        rates[:] = math.nan
        return
    q[0], q[1], q[2], q[3] = euler_to_quat_kernel(roll, pitch, yaw)
    rates[0], rates[1], rates[2] = body_rates_from_euler_rates_kernel(roll, pitch, x[9], x[10],
                                                                      x[11])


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
        else:
            quat = quat_normalize(initial_state.quaternion_wxyz)
            x = (position + velocity + quat.tolist()
                 + [float(v) for v in initial_state.body_rates_radps])
            if self._lag:
                x += [min(max(hover_motor_speed_radps(vehicle), vehicle.motor_speed_min_radps),
                          vehicle.motor_speed_max_radps)] * 4
        self._x = np.array(x, dtype=float)
        if not np.all(np.isfinite(self._x)):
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
        """Return the raw state array itself, which :func:`advance_plant` mutates in place."""
        return self._x

    def raw_state(self) -> np.ndarray:
        """Return the model's own state vector (a copy).

        12 entries for the paper model, 13 for the rigid body, 17 with the rotor speeds of a
        motor lag.
        """
        return self._x.copy()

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
            return self._x[13:17].copy()
        if self.model == 'rigid_body':
            return self._stage_input(self.t_s)[0:4]
        out = self._applied(self.t_s).reshape(1, 4)
        motor_speeds_rows(self._params[0], out, 0)
        return out[0]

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
        out = np.empty((1, 4))
        data = self._kernel_data
        if applied_inputs_rows(data.faults_on, data.actuator_faults, self._inputs, t_s, False,
                               out, 0):
            raise ValueError('math domain error: an infinite actuator-fault angle')
        return out[0]

    def _stage_input(self, t_s: float) -> np.ndarray:
        """Return the model input at one RK4 stage time (the limit from the right)."""
        out = np.zeros((1, RIGID_BODY_INPUT_SIZE))
        if stage_input_rows(self._kernel_data, self._inputs, t_s, False, out, 0):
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
