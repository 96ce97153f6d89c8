# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The controller object of every law: its records, the one call of the kernel, the refusals.

The update itself is the compiled :func:`~anfitsmc_ros.core.controllers.step.controller_step`
(errors, the law per channel, allocation, command filter, torque assembly, saturation,
anti-windup, the step rules and the refusal contract), done one way for all laws. The law
(``registry.Law``) fills its gain records and names its states. The records are numpy arrays
the kernel mutates in place (:meth:`ControllerBase.kernel_args`), so a compiled closed loop that
calls the kernel leaves the object where the flight left it.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from anfitsmc_ros.core.controllers import prediction, step
from anfitsmc_ros.core.controllers.command_filter import CommandFilter
from anfitsmc_ros.core.controllers.fault import FAULT_MEMORY, configure_fault, reset_fault
from anfitsmc_ros.core.controllers.gains import ALLOCATION, validate_gains
from anfitsmc_ros.core.controllers.layout import (CHANNEL_STATES, CONSTANTS, DRAG_FIELD,
                                                  ControllerMemory)
from anfitsmc_ros.core.controllers.registry import Law
from anfitsmc_ros.core.controllers.rules import PREDICTION
from anfitsmc_ros.core.internals import INTERNALS_SIZE, INTERNALS_SLICES
from anfitsmc_ros.core.mixer import input_limits, rotor_coefficients
from anfitsmc_ros.core.types import (AXES, REFERENCE_RECORD, STATE_RECORD, Command,
                                     ReferenceSample, VehicleState, field_views)
from anfitsmc_ros.core.vehicle import VehicleParams

#: The longest step an update integrates over, in control periods. A later sample (a gap of
#: more than this since the last update: a stalled link, a pause) is answered from the states
#: as they are, which are then held, not integrated: Euler over a long gap with the errors of
#: its end would wind the integrals and estimates up by what the vehicle never flew.
MAX_STEP_PERIODS = 3.0


def _largest(values) -> float:
    return max(abs(float(v)) for v in values)


def _largest_difference(a, b) -> float:
    return max(abs(float(x) - float(y)) for x, y in zip(a, b))


#: Refusal reasons per kernel status (the rest of the message is the input's size).
_PROBLEMS = {
    step.LAW_NONFINITE: 'the law yields a non-finite value',
    step.POWER_OVERFLOW: "the law's arithmetic fails (OverflowError)",
    step.POWER_ZERO_DIVISION: "the law's arithmetic fails (ZeroDivisionError)",
    step.STATES_OVERFLOW: 'the integrated states overflow',
}
#: The internals fields a Command carries (the rest are the stamp, the reference and U).
_COMMAND_FIELDS = ('position_m', 'euler_desired_rad', 'euler_rad', 'virtual_accel_mps2',
                   'surface', 'k_hat', 'sigma_hat', 'saturated', 'rotor_effectiveness',
                   'fault_decision', 'fault_motor')


def _machine_code(dispatcher, args: tuple):
    """Return the compiled ``dispatcher`` for the types of ``args``, callable from Python.

    Calling it skips numba's per-call resolution of the argument types, which costs about a
    microsecond per structured array (the records); the controller's arrays never change type.
    Under ``NUMBA_DISABLE_JIT`` the kernel is a plain function and is returned as it is.
    """
    if not hasattr(dispatcher, 'compile'):
        return dispatcher
    return dispatcher.compile(tuple(numba.typeof(value) for value in args))


class StateVector:
    """A law's per-axis state as a sequence of floats, over the array the kernel mutates.

    It reads and compares as a list (``ctrl.integral == [0.0] * 6``, ``ctrl.k_hat[:2]`` a
    list copy), writes through to the array (``ctrl.sigma_hat[:] = values``) and converts with
    ``np.asarray``.
    """

    __slots__ = ('_values',)
    __hash__ = None

    def __init__(self, values: np.ndarray):
        self._values = values

    def __len__(self) -> int:
        return len(self._values)

    def __iter__(self):
        return iter(self._values.tolist())

    def __getitem__(self, index):
        if isinstance(index, slice):
            return self._values[index].tolist()
        return float(self._values[index])

    def __setitem__(self, index, value) -> None:
        self._values[index] = value

    def __eq__(self, other) -> bool:
        try:
            return self._values.tolist() == list(other)
        except TypeError:
            return NotImplemented

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        return np.array(self._values, dtype=dtype)

    def __repr__(self) -> str:
        return f'StateVector({self._values.tolist()})'

    def tolist(self) -> list[float]:
        """Return the values as a list of floats."""
        return self._values.tolist()


class InputRefused(ValueError):
    """A controller refused one state/reference pair; ``str(err)`` is the reason.

    Raised by :meth:`ControllerBase.update` for non-finite input and for finite input too
    large for the law's arithmetic; the controller's states are untouched.
    """


class ControllerBase:
    """A controller flying one registered law (``make_controller`` builds it).

    Parameters
    ----------
    law
        The law (``registry.get(name)``).
    vehicle
        The vehicle parameters (``core.vehicle.load_vehicle()``).
    gains
        The controller node's nested parameters (``{law: {...}, 'allocation': {...}}``);
        validated here, GainError names the first bad parameter.
    dt_s
        The control period (s): integral and adaptive states advance by ``dt_s`` per update
        unless :meth:`update` is told the step (the time since the last sample).
    """

    def __init__(self, law: Law, vehicle: VehicleParams, gains: dict, dt_s: float):
        #: The law flown and its name (a controller type).
        self.law = law
        self.name = law.name
        dt_s = float(dt_s)
        if not math.isfinite(dt_s) or dt_s <= 0.0:
            raise ValueError(f'dt_s = {dt_s}: the control period must be a finite number > 0')
        self.dt_s = dt_s
        #: The longest step integrated over (s); see MAX_STEP_PERIODS.
        self.max_step_s = MAX_STEP_PERIODS * dt_s
        # What _update integrates over and steps the filters by (None: their own period);
        # update() passes its step to the kernel, which applies the step rules itself.
        self._step_s = dt_s
        self._filter_step_s: float | None = None
        checked = validate_gains(self.name, gains)
        self.gains = checked[self.name]
        alloc = checked[ALLOCATION]
        self.mass_kg = float(vehicle.mass_kg)
        self.gravity_mps2 = float(vehicle.gravity_mps2)
        ixx, iyy, izz = (float(v) for v in vehicle.inertia_kgm2)
        # Scale J of each channel: mass for position, principal inertia for attitude.
        self._scale = [self.mass_kg] * 3 + [ixx, iyy, izz]
        drag = [float(v) for v in vehicle.drag_linear_n_s_per_m] + \
               [float(v) for v in vehicle.drag_angular_nm_s_per_rad]
        #: Nominal k/J of each channel: the model's drag acceleration per unit rate.
        self._nominal_drag = [k / j for k, j in zip(drag, self._scale)]
        # Gyroscopic coefficients H of the paper's attitude model.
        gyro = ((iyy - izz) / ixx, (izz - ixx) / iyy, (ixx - iyy) / izz)
        limits = input_limits(vehicle)
        self.thrust_min_n = limits['thrust_min_n']
        self.thrust_max_n = limits['thrust_max_n']
        self.torque_max_nm = list(limits['torque_max_nm'])
        # (c, d, torque coefficient, azimuth, w_min^2, w_max^2): the torques are limited to
        # what the rotors can add to the commanded thrust (allocation.limit_torques), never
        # beyond torque_max_nm.
        rotor = (*(float(v) for v in rotor_coefficients(vehicle)),
                 float(vehicle.motor_speed_min_radps) ** 2,
                 float(vehicle.motor_speed_max_radps) ** 2)
        self.tilt_max_rad = math.radians(alloc['tilt_max_deg'])
        self.vertical_floor_mps2 = alloc['vertical_accel_floor_mps2']
        #: The odometry's latency the update predicts over (s; allocation.odometry_delay_s).
        self.odometry_delay_s = float(alloc['odometry_delay_s'])
        # The kernel's records (kernel_args): the states it mutates and what it reads. The
        # history holds the inputs sent over the last delay and one period more
        # (prediction.predict_state, prediction.observe_bias), one row per update.
        delay_inputs, _ = prediction.delay_periods(self.odometry_delay_s, dt_s)
        memory = ControllerMemory.zeros(law.dtype, history_rows=delay_inputs + 1)
        self._states, self._filters, self._counters = memory.states, memory.filters, \
            memory.counters
        self._history, self._observer = memory.history, memory.observer
        self._gains, self._constants = memory.gains, memory.constants
        # The rotor fault observer's settings (allocation.fault_tolerance); reset() its memory.
        configure_fault(memory.fault, vehicle, alloc, dt_s)
        self._fault = memory.fault
        self._gains[DRAG_FIELD] = self._nominal_drag
        constants = {
            'mass_kg': self.mass_kg, 'gravity_mps2': self.gravity_mps2,
            'thrust_min_n': self.thrust_min_n, 'thrust_max_n': self.thrust_max_n,
            'tilt_max_rad': self.tilt_max_rad, 'vertical_floor_mps2': self.vertical_floor_mps2,
            'anti_windup_per_channel': alloc['anti_windup_per_channel'],
            'gyro_roll': gyro[0], 'gyro_pitch': gyro[1], 'gyro_yaw': gyro[2],
            **{f'scale_{axis}': j for axis, j in zip(AXES, self._scale)},
            'thrust_coeff_n_s2': rotor[0], 'arm_length_m': rotor[1],
            'torque_coeff_nm_s2': rotor[2], 'rotor_azimuth_rad': rotor[3], 'w2_min': rotor[4],
            'w2_max': rotor[5], 'period_s': dt_s, 'max_step_s': self.max_step_s,
            'odometry_delay_s': alloc['odometry_delay_s'],
            'motor_time_constant_s': alloc['motor_time_constant_s'],
            'heading_lead_s': alloc['heading_lead_s']}
        for key in CONSTANTS.names:
            self._constants[key] = float(constants[key])
        wn, zeta = alloc['filter_natural_frequency_radps'], alloc['filter_damping']
        #: Command filters of the desired roll and pitch (value, rate, acceleration after a
        #: step): views of rows 0 and 1 of the kernel's filter states.
        self.roll_filter = CommandFilter(wn, zeta, dt_s, self._filters, 0)
        self.pitch_filter = CommandFilter(wn, zeta, dt_s, self._filters, 1)
        #: Error integrals per axis (explicit Euler, anti-windup); a law that has none keeps 0.
        self.integral = StateVector(self._states['integral'])
        for state in law.states:
            if state != 'integral':     # the law's own states (ANFITSMC: k_hat, sigma_hat)
                setattr(self, state, StateVector(self._states[state]))
        law.configure(self._gains, self.gains, self._scale, dt_s)
        # Both filters have the same coefficients: the kernel reads the roll filter's rows.
        self._memory = memory._replace(filter_coefficients=self.roll_filter.coefficients)
        self._row = np.zeros(INTERNALS_SIZE)
        self._quat = np.zeros(4)
        # The kernel's input records and the views of their fields that _load fills.
        states, references = np.zeros(1, STATE_RECORD), np.zeros(1, REFERENCE_RECORD)
        self._state_in, self._reference_in = states[0], references[0]
        self._state_fields, self._reference_fields = field_views(states), field_views(references)
        self._controller_step = None        # the machine code of the update, at first use
        self.reset()

    # ----------------------------------------------------------------------------- interface
    @property
    def steps_held(self) -> int:
        """Updates whose step exceeded max_step_s: answered, states held (never reset)."""
        return int(self._counters[0]['held'])

    @property
    def fault_decision(self) -> tuple[int, int, np.ndarray]:
        """The rotor fault observer's ``(decision, motor 1..4 or 0, effectiveness (4,))``."""
        f = self._fault[0]
        return int(f['decision']), int(f['motor']) + 1, f['effectiveness'].copy()

    @property
    def prediction_bias(self) -> np.ndarray:
        """The prediction's observed bias: body angular (rad/s^2), then world linear (m/s^2).

        What the model misses, as the last odometry samples showed it (a lost motor's torque,
        a wrong mass, a push); zeros without a prediction (``odometry_delay_s`` 0).
        """
        return self._observer[0].copy()

    def kernel_args(self) -> ControllerMemory:
        """Return the first argument of ``step.controller_step`` for this controller.

        The arrays are this object's own, mutated in place by the kernel; the same memory
        serves the whole life of the controller (reset() and the filter coefficients for
        another step length write into the same arrays).
        """
        return self._memory

    def reset(self) -> None:
        """Zero the integrals, restart the filters and estimates, forget the inputs sent.

        The prediction (allocation.odometry_delay_s) then starts from the odometry alone.
        """
        self._states[:] = 0
        for state, values in self.law.initial_states(self.gains).items():
            self._states[state] = values
        self._history[:] = 0.0
        self._observer[:] = 0.0
        reset_fault(self._fault)
        for count in ('stored', 'next', 'observed'):
            self._counters[count] = 0
        self.roll_filter.reset()
        self.pitch_filter.reset()

    def carry_over(self, previous: ControllerBase,
                   restart: dict[str, tuple[int, ...]]) -> None:
        """Go on with ``previous``'s flight under this controller's gains (a bumpless change).

        The integrals, estimates, command filters and prediction of ``previous`` (the same law,
        other gains) are taken over, except what ``restart`` names (``gains.restarted_states``:
        state -> channels), which starts again from its initial value; ``rules.PREDICTION``
        forgets the inputs sent and the observed bias. An estimate outside this controller's
        projection bounds is clipped at its next update, as the law projects every step.
        """
        if previous.law is not self.law:
            raise ValueError(f'carry_over: {previous.name} cannot hand its states to {self.name}'
                             ': another law starts afresh')
        self._states[:] = previous._states
        initial = self.law.initial_states(self.gains)
        for state, channels in restart.items():
            if state in CHANNEL_STATES.names:
                for i in channels:
                    self._states[i][state] = initial[state][i] if state in initial else 0.0
        self._filters[:] = previous._filters
        self._counters['held'] = previous._counters['held']
        if PREDICTION not in restart and self._history.shape == previous._history.shape:
            self._history[:] = previous._history
            self._observer[:] = previous._observer
            for count in ('stored', 'next', 'observed'):
                self._counters[count] = previous._counters[count]
        if self._fault['enabled'][0] == previous._fault['enabled'][0]:
            # What the fault observer saw and decided survives a change of gains.
            for name in FAULT_MEMORY:
                self._fault[name] = previous._fault[name]

    def update(self, t_s: float, state: VehicleState, reference: ReferenceSample,
               dt_s: float | None = None) -> Command:
        """One control step: the command answering ``state`` for ``reference``.

        ``dt_s`` is the time since the last update (s), the step the integrals, estimates and
        command filters advance by; None is the nominal period :attr:`dt_s` (bit for bit the
        fixed-step flight). A step longer than :attr:`max_step_s` (``MAX_STEP_PERIODS``
        periods) is answered from the states as they are and leaves them unchanged
        (:attr:`steps_held` counts it). A first update has no step to integrate: pass None.

        The contract, for any values of ``state`` and ``reference``: either a Command whose
        inputs, attitude and internals are all finite, or :class:`InputRefused` with the
        reason, and then nothing changed (integrals, estimates and command filters are as
        before the call, so the next valid input continues the flight as if this one never
        came). Nothing else is raised. A caller that must keep commanding holds its last
        command on a refusal (the controller node does, for at most ``odom_timeout_s``).

        Raises
        ------
        InputRefused
            When the state or the reference holds NaN or Inf, or is so large (finite, e.g.
            1e300 m) that the law's arithmetic overflows or yields a non-finite value; or
            ``dt_s`` is not a finite number > 0.
        """
        if dt_s is None:
            step_s = self.dt_s
        else:
            step_s = float(dt_s)
            if not (math.isfinite(step_s) and step_s > 0.0):
                raise InputRefused(f'{self.name}: step dt_s = {step_s} s is not a finite '
                                   'number > 0: refusing the input, states untouched')
            if step_s <= self.max_step_s:
                self.roll_filter.prepare(step_s)
        state_in, reference_in = self._load(state, reference)
        args = (self._memory, float(t_s), state_in, reference_in, step_s, self._row,
                self._quat)
        if self._controller_step is None:
            self._controller_step = _machine_code(step.controller_step, args)
        status = self._controller_step(*args)
        if status != step.OK:
            self._refuse(status, state, reference)
        return self._command()

    def _update(self, t_s: float, state: VehicleState, reference: ReferenceSample) -> Command:
        """Run the update proper over ``_step_s``, filters by ``_filter_step_s``, no step rules."""
        filter_step_s = self._filter_step_s
        row = -1 if filter_step_s == 0.0 else self.roll_filter.prepare(filter_step_s)
        state_in, reference_in = self._load(state, reference)
        status = step.law_step(self._memory, float(t_s), state_in, reference_in,
                               float(self._step_s), row, True, self._row, self._quat)
        if status != step.OK:
            self._refuse(status, state, reference)
        return self._command()

    def _load(self, state: VehicleState, reference: ReferenceSample) -> tuple[np.void, np.void]:
        """Copy the state and the reference into the kernel's input records; return them."""
        x, r = self._state_fields, self._reference_fields
        x['position_m'][:] = state.position_m
        x['velocity_mps'][:] = state.velocity_mps
        x['quaternion_wxyz'][:] = state.quaternion_wxyz
        x['body_rates_radps'][:] = state.body_rates_radps
        r['position_m'][:] = reference.position_m
        r['velocity_mps'][:] = reference.velocity_mps
        r['acceleration_mps2'][:] = reference.acceleration_mps2
        r['yaw_rad'][0] = reference.yaw_rad
        r['yaw_rate_radps'][0] = reference.yaw_rate_radps
        r['yaw_acceleration_radps2'][0] = reference.yaw_acceleration_radps2
        return self._state_in, self._reference_in

    def _command(self) -> Command:
        """Build the Command of the kernel's last answer (its internals row and attitude)."""
        row = self._row
        values = row.tolist()
        internals = {name: tuple(values[INTERNALS_SLICES[name]]) for name in _COMMAND_FIELDS}
        thrust = INTERNALS_SLICES['inputs'].start
        return Command(thrust_n=values[thrust], torque_nm=row[thrust + 1:thrust + 4].copy(),
                       attitude_wxyz=self._quat.copy(), internals=internals)

    def _refuse(self, status: int, state: VehicleState, reference: ReferenceSample) -> None:
        """Raise the InputRefused of a kernel status (the states are untouched)."""
        if status == step.STATE_NONFINITE:
            raise InputRefused('vehicle state holds NaN or Inf: refusing to compute a command')
        if status == step.REFERENCE_NONFINITE:
            raise InputRefused('reference holds NaN or Inf: refusing to compute a command')
        if status not in _PROBLEMS:
            raise RuntimeError(f'{self.name}: controller kernel status {status}')
        raise InputRefused(f'{self.name}: {_PROBLEMS[status]} for position error '
                           f'{_largest_difference(reference.position_m, state.position_m):.3g} m'
                           f', velocity error '
                           f'{_largest_difference(reference.velocity_mps, state.velocity_mps):.3g}'
                           f' m/s, body rates up to {_largest(state.body_rates_radps):.3g} '
                           'rad/s: refusing the input, states untouched')

    def _estimates(self) -> tuple:
        """Return the law's own per-axis states that persist between updates."""
        return tuple(getattr(self, state) for state in self.law.states if state != 'integral')
