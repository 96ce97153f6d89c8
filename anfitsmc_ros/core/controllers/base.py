# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""What every law shares: errors, allocation, command filter, torque assembly, saturation.

A law only supplies the commanded second derivative of each channel (:meth:`_axis_law`) and what
it integrates after the update (:meth:`_advance`); the rest is here, done one way for all of
them. Per-axis arithmetic uses plain floats and ``math`` (numpy on 3-vectors costs more than the
arithmetic itself).
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.controllers.allocation import allocate, limit_torques
from anfitsmc_ros.core.controllers.command_filter import CommandFilter
from anfitsmc_ros.core.controllers.gains import ALLOCATION, validate_gains
from anfitsmc_ros.core.frames import (euler_rates_from_body_rates, euler_to_quat, quat_to_euler,
                                      wrap_angle)
from anfitsmc_ros.core.mixer import input_limits, rotor_coefficients
from anfitsmc_ros.core.types import Command, ReferenceSample, VehicleState
from anfitsmc_ros.core.vehicle import VehicleParams

#: The longest step an update integrates over, in control periods. A later sample (a gap of
#: more than this since the last update: a stalled link, a pause) is answered from the states
#: as they are, which are then held, not integrated: Euler over a long gap with the errors of
#: its end would wind the integrals and estimates up by what the vehicle never flew.
MAX_STEP_PERIODS = 3.0

def _floats(values) -> list[float]:
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]


def _largest(values) -> float:
    return max(abs(float(v)) for v in values)


def _largest_difference(a, b) -> float:
    return max(abs(float(x) - float(y)) for x, y in zip(a, b))


class _NotFinite(ArithmeticError):
    """An output of the law is NaN or Inf (raised inside an update, turned into a refusal)."""


class InputRefused(ValueError):
    """A controller refused one state/reference pair; ``str(err)`` is the reason.

    Raised by :meth:`ControllerBase.update` for non-finite input and for finite input too
    large for the law's arithmetic; the controller's states are untouched.
    """


class ControllerBase:
    """Shared part of the four laws; subclasses set :attr:`name` and the two hooks.

    Parameters
    ----------
    vehicle
        The vehicle parameters (``core.vehicle.load_vehicle()``).
    gains
        The controller node's nested parameters (``{law: {...}, 'allocation': {...}}``);
        validated here, GainError names the first bad parameter.
    dt_s
        The control period (s): integral and adaptive states advance by ``dt_s`` per update
        unless :meth:`update` is told the step (the time since the last sample).
    """

    name = ''

    def __init__(self, vehicle: VehicleParams, gains: dict, dt_s: float):
        dt_s = float(dt_s)
        if not math.isfinite(dt_s) or dt_s <= 0.0:
            raise ValueError(f'dt_s = {dt_s}: the control period must be a finite number > 0')
        self.dt_s = dt_s
        #: The longest step integrated over (s); see MAX_STEP_PERIODS.
        self.max_step_s = MAX_STEP_PERIODS * dt_s
        #: Updates whose step exceeded max_step_s: answered, states held (never reset).
        self.steps_held = 0
        # The step of the update in progress (s): dt_s, the caller's, or 0 while holding.
        self._step_s = dt_s
        # What the command filters are stepped by: None (their own period), a length or 0.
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
        self._gyro = ((iyy - izz) / ixx, (izz - ixx) / iyy, (ixx - iyy) / izz)
        limits = input_limits(vehicle)
        self.thrust_min_n = limits['thrust_min_n']
        self.thrust_max_n = limits['thrust_max_n']
        self.torque_max_nm = list(limits['torque_max_nm'])
        # (c, d, torque coefficient, w_min^2, w_max^2): the torques are limited to what the
        # rotors can add to the commanded thrust (allocation.limit_torques), never beyond
        # torque_max_nm.
        self._rotor = (*(float(v) for v in rotor_coefficients(vehicle)),
                       float(vehicle.motor_speed_min_radps) ** 2,
                       float(vehicle.motor_speed_max_radps) ** 2)
        self.tilt_max_rad = math.radians(alloc['tilt_max_deg'])
        self.vertical_floor_mps2 = alloc['vertical_accel_floor_mps2']
        self._per_channel_anti_windup = alloc['anti_windup_per_channel'] == 1.0
        wn, zeta = alloc['filter_natural_frequency_radps'], alloc['filter_damping']
        #: Command filters of the desired roll and pitch (value, rate, acceleration after a step).
        self.roll_filter = CommandFilter(wn, zeta, dt_s)
        self.pitch_filter = CommandFilter(wn, zeta, dt_s)
        #: Error integrals per axis (explicit Euler, anti-windup); used by ANFITSMC and PID.
        self.integral = [0.0] * 6
        self._configure(self.gains)
        self.reset()

    # ----------------------------------------------------------------------------- hooks
    def _configure(self, gains: dict) -> None:
        """Copy the validated gains into plain float attributes."""

    def _reset_estimates(self) -> None:
        """Return adaptive estimates to their initial values."""

    def _axis_law(self, i: int, e: float, de: float, dd_ref: float, rate: float
                  ) -> tuple[float, float]:
        """Commanded second derivative and surface of channel ``i``.

        ``e`` = reference - state, ``de`` its rate, ``dd_ref`` the reference's second
        derivative, ``rate`` the channel's own rate (for the drag term).
        """
        raise NotImplementedError

    def _advance(self, errors: list, rates: list, surfaces: list, frozen: list) -> None:
        """Integrate this law's states over ``self._step_s`` (explicit Euler); default: none."""

    # ----------------------------------------------------------------------------- helpers
    def _integrate_errors(self, errors: list, frozen: list) -> None:
        """Explicit Euler on the error integrals; anti-windup holds a saturated channel's."""
        dt = self._step_s
        integral = self.integral
        for i in range(6):
            if not frozen[i]:
                integral[i] += dt * errors[i]

    def _internals_estimates(self) -> tuple[tuple, tuple]:
        """(k_hat, sigma_hat) for the internals; zeros for a law that does not adapt."""
        return (0.0,) * 6, (0.0,) * 6

    # ----------------------------------------------------------------------------- interface
    def reset(self) -> None:
        """Zero the integrals, restart the command filters, reset the estimates."""
        self.integral = [0.0] * 6
        self.roll_filter.reset()
        self.pitch_filter.reset()
        self._reset_estimates()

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
        held = False
        if dt_s is None:
            self._step_s, self._filter_step_s = self.dt_s, None
        else:
            dt_s = float(dt_s)
            if not (math.isfinite(dt_s) and dt_s > 0.0):
                raise InputRefused(f'{self.name}: step dt_s = {dt_s} s is not a finite number '
                                   '> 0: refusing the input, states untouched')
            held = dt_s > self.max_step_s
            self._step_s = 0.0 if held else dt_s
            self._filter_step_s = self._step_s
        # Everything an update changes, to restore on a refusal: plain copies, since the
        # happy path pays for them at every call.
        estimates = self._estimates()
        roll, pitch = self.roll_filter, self.pitch_filter
        saved = (self.integral[:], [values[:] for values in estimates],
                 (roll.value, roll.rate, roll.acceleration, roll.started),
                 (pitch.value, pitch.rate, pitch.acceleration, pitch.started))
        try:
            command = self._update(t_s, state, reference)
            # The outputs were checked before the integration (_NotFinite); the integrated
            # states are checked here. A sum of finite floats is finite (or overflows, which
            # refuses input that is absurd anyway); one NaN/Inf makes it NaN/Inf.
            total = sum(self.integral)
            for values in estimates:
                total += sum(values)
            if math.isfinite(total):
                if held:
                    self._restore_states(saved)
                    self.steps_held += 1
                return command
            problem = 'the integrated states overflow'
        except InputRefused:
            self._restore_states(saved)
            raise
        except _NotFinite:
            problem = 'the law yields a non-finite value'
        except (ArithmeticError, ValueError) as err:    # OverflowError of ** on huge floats
            problem = f"the law's arithmetic fails ({type(err).__name__})"
        self._restore_states(saved)
        raise InputRefused(f'{self.name}: {problem} for position error '
                           f'{_largest_difference(reference.position_m, state.position_m):.3g} m'
                           f', velocity error '
                           f'{_largest_difference(reference.velocity_mps, state.velocity_mps):.3g}'
                           f' m/s, body rates up to {_largest(state.body_rates_radps):.3g} '
                           'rad/s: refusing the input, states untouched')

    def _restore_states(self, saved: tuple) -> None:
        integral, estimates, roll, pitch = saved
        self.integral[:] = integral
        for current, before in zip(self._estimates(), estimates):
            current[:] = before
        for channel, (value, rate, acceleration, started) in ((self.roll_filter, roll),
                                                              (self.pitch_filter, pitch)):
            channel.value, channel.rate, channel.acceleration = value, rate, acceleration
            channel._started = started

    def _estimates(self) -> tuple:
        """Return the law's own per-axis lists that persist between updates; default: none."""
        return ()

    def _update(self, t_s: float, state: VehicleState, reference: ReferenceSample) -> Command:
        """Run the control step proper (:meth:`update` guards it)."""
        px, py, pz = _floats(state.position_m)
        vx, vy, vz = _floats(state.velocity_mps)
        quat = _floats(state.quaternion_wxyz)
        body = _floats(state.body_rates_radps)
        rx, ry, rz = _floats(reference.position_m)
        rvx, rvy, rvz = _floats(reference.velocity_mps)
        rax, ray, raz = _floats(reference.acceleration_mps2)
        yaw_d = float(reference.yaw_rad)
        dyaw_d = float(reference.yaw_rate_radps)
        ddyaw_d = float(reference.yaw_acceleration_radps2)
        # A sum of finite floats is finite; one NaN/Inf anywhere makes it NaN/Inf.
        if not math.isfinite(px + py + pz + vx + vy + vz + sum(quat) + sum(body)):
            raise InputRefused('vehicle state holds NaN or Inf: refusing to compute a command')
        if not math.isfinite(rx + ry + rz + rvx + rvy + rvz + rax + ray + raz
                             + yaw_d + dyaw_d + ddyaw_d):
            raise InputRefused('reference holds NaN or Inf: refusing to compute a command')
        roll, pitch, yaw = quat_to_euler(quat).tolist()
        droll, dpitch, dyaw = euler_rates_from_body_rates((roll, pitch, yaw), body).tolist()

        law = self._axis_law
        e0, e1, e2 = rx - px, ry - py, rz - pz
        de0, de1, de2 = rvx - vx, rvy - vy, rvz - vz
        ux, s0 = law(0, e0, de0, rax, vx)
        uy, s1 = law(1, e1, de1, ray, vy)
        uz, s2 = law(2, e2, de2, raz, vz)

        thrust_n, roll_cmd, pitch_cmd, sat_thrust, sat_tilt = allocate(
            ux, uy, uz, yaw, self.mass_kg, self.gravity_mps2, self.thrust_min_n,
            self.thrust_max_n, self.tilt_max_rad, self.vertical_floor_mps2)
        if not self.roll_filter.started:
            # Bumpless engagement: the desired attitude starts where the vehicle is and moves
            # to the allocation's command through the filter, so the first update does not put
            # a step of up to tilt_max into the attitude errors.
            self.roll_filter.start(roll, droll)
            self.pitch_filter.start(pitch, dpitch)
        roll_d, droll_d, ddroll_d = self.roll_filter.step(roll_cmd, self._filter_step_s)
        pitch_d, dpitch_d, ddpitch_d = self.pitch_filter.step(pitch_cmd, self._filter_step_s)

        e3, e4 = roll_d - roll, pitch_d - pitch
        e5 = wrap_angle(yaw_d - yaw)
        de3, de4, de5 = droll_d - droll, dpitch_d - dpitch, dyaw_d - dyaw
        a3, s3 = law(3, e3, de3, ddroll_d, droll)
        a4, s4 = law(4, e4, de4, ddpitch_d, dpitch)
        a5, s5 = law(5, e5, de5, ddyaw_d, dyaw)

        # U = J (a - H qa qb): the model adds H qa qb, the law cancels it.
        h_roll, h_pitch, h_yaw = self._gyro
        scale = self._scale
        roll_t, pitch_t, yaw_t, sat_roll, sat_pitch, sat_yaw = limit_torques(
            thrust_n,
            scale[3] * (a3 - h_roll * dpitch * dyaw),
            scale[4] * (a4 - h_pitch * droll * dyaw),
            scale[5] * (a5 - h_yaw * droll * dpitch),
            *self._rotor)
        torque_sat = (sat_roll, sat_pitch, sat_yaw)

        # Every output and surface finite, else nothing is integrated (update() refuses).
        if not math.isfinite(thrust_n + roll_t + pitch_t + yaw_t + ux + uy + uz + s0 + s1 + s2
                             + s3 + s4 + s5 + roll_d + pitch_d + droll_d + dpitch_d):
            raise _NotFinite
        horizontal_frozen = sat_thrust or sat_tilt
        # Per channel, z holds on the thrust only: with the tilt clamped the allocation still
        # meets the vertical demand (vertical priority), so z's integral is not winding up.
        vertical_frozen = sat_thrust if self._per_channel_anti_windup else horizontal_frozen
        frozen = [horizontal_frozen, horizontal_frozen, vertical_frozen, *torque_sat]
        surfaces = [s0, s1, s2, s3, s4, s5]
        self._advance([e0, e1, e2, e3, e4, e5], [vx, vy, vz, droll, dpitch, dyaw],
                      surfaces, frozen)

        k_hat, sigma_hat = self._internals_estimates()
        internals = {
            'position_m': (px, py, pz),
            'euler_desired_rad': (roll_d, pitch_d, yaw_d),
            'euler_rad': (roll, pitch, yaw),
            'virtual_accel_mps2': (ux, uy, uz),
            'surface': tuple(surfaces),
            'k_hat': k_hat,
            'sigma_hat': sigma_hat,
            'saturated': (float(sat_thrust), float(sat_tilt), float(torque_sat[0]),
                          float(torque_sat[1]), float(torque_sat[2])),
        }
        return Command(thrust_n=thrust_n, torque_nm=np.array((roll_t, pitch_t, yaw_t)),
                       attitude_wxyz=euler_to_quat(roll_d, pitch_d, yaw_d), internals=internals)
