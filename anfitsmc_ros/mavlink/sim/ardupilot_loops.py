# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""ArduPilot's attitude and rate loops (AC_AttitudeControl_Multi, AC_PID), as simulated.

The structure and parameters are described in :mod:`anfitsmc_ros.mavlink.sim.control`.
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.frames import (
    quat_conjugate,
    quat_multiply,
    quat_normalize,
)
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.mavlink.sim.loop_math import (
    _rotate,
    lowpass_alpha,
    quat_from_rotation_vector,
    rotation_vector,
)

#: ArduPilot: thrust error above which the rate feed-forward fades out (twice it: gone).
AP_THRUST_ERROR_RAD = math.radians(30.0)


#: ArduPilot: the bounds of the angle controller's acceleration limit (rad/s^2), roll/pitch.
AP_ACCEL_RP_BOUNDS_RADSS = (math.radians(40.0), math.radians(720.0))


#: ... and yaw; the upper one also bounds the yaw error the angle P sees.
AP_ACCEL_Y_BOUNDS_RADSS = (math.radians(10.0), math.radians(120.0))


_AXES_AP = ('RLL', 'PIT', 'YAW')


def sqrt_controller(error: float, p: float, second_ord_lim: float, dt_s: float) -> float:
    """ArduPilot's square-root controller: P near zero, constant deceleration further out.

    Parameters
    ----------
    error : float
        The error (rad).
    p : float
        Gain of the linear part (1/s).
    second_ord_lim : float
        Deceleration limit (rad/s^2); 0 or less: plain P.
    dt_s : float
        Loop period; the output never overshoots the error within one period (0: no bound).

    Returns
    -------
    float
        The correction rate (rad/s).
    """
    if second_ord_lim <= 0.0:
        rate = error * p
    elif p == 0.0:
        rate = math.copysign(math.sqrt(2.0 * second_ord_lim * abs(error)), error)
    else:
        linear_dist = second_ord_lim / (p * p)
        if abs(error) > linear_dist:
            rate = math.copysign(math.sqrt(2.0 * second_ord_lim
                                           * (abs(error) - linear_dist / 2.0)), error)
        else:
            rate = error * p
    if dt_s > 0.0:
        bound = abs(error) / dt_s
        rate = min(max(rate, -bound), bound)
    return rate


def _slew(target: float, desired: float, accel_max: float, dt_s: float) -> float:
    # ArduPilot's input_shaping_ang_vel without a time constant: the rate changes at most
    # accel_max per second.
    if accel_max <= 0.0:
        return desired
    step = accel_max * dt_s
    return min(max(desired, target - step), target + step)


def input_shaping_angle(error: float, input_tc_s: float, accel_max: float, target_rate: float,
                        desired_rate: float, rate_max: float, dt_s: float) -> float:
    """ArduPilot's shaped target rate (rad/s) towards an angle ``error`` (rad) away.

    The square-root controller with gain ``1 / input_tc_s`` and limit ``accel_max`` gives the
    rate that stops at the angle, ``desired_rate`` is added, ``rate_max`` (if > 0) bounds it
    and the result moves from ``target_rate`` by at most ``accel_max * dt_s``.
    """
    desired = desired_rate + sqrt_controller(error, 1.0 / max(input_tc_s, 0.01), accel_max,
                                             dt_s)
    if rate_max > 0.0:
        desired = min(max(desired, -rate_max), rate_max)
    return _slew(target_rate, desired, accel_max, dt_s)


class ArduPilotLoops:
    """AC_AttitudeControl(_Multi) + three AC_PID state and gains."""

    def __init__(self, p: dict, dt_s: float):
        self.dt_s = dt_s
        self.set_gains(p)
        self.reset()

    def set_gains(self, p: dict) -> None:
        """Take the parameters ``p`` (ArduPilot names) and keep the loops' state.

        As ArduPilot applies a parameter change in flight: the shaped target, the PID filters
        and the integrators carry on (a lower IMAX clamps the integrator at its next update).
        """
        dt_s = self.dt_s
        self.ang_p = np.array([p[f'ATC_ANG_{a}_P'] for a in _AXES_AP])
        self.accel_max = np.radians([p['ATC_ACCEL_R_MAX'], p['ATC_ACCEL_P_MAX'],
                                     p['ATC_ACCEL_Y_MAX']]) / 100.0
        self.rate_max = np.radians([p['ATC_RATE_R_MAX'], p['ATC_RATE_P_MAX'],
                                    p['ATC_RATE_Y_MAX']])
        self.input_tc_s = p['ATC_INPUT_TC']
        self.rate_ff = p['ATC_RATE_FF_ENAB'] >= 0.5
        gain = {name: np.array([p[f'ATC_RAT_{a}_{name}'] for a in _AXES_AP])
                for name in ('P', 'I', 'D', 'FF', 'IMAX', 'FLTT', 'FLTE', 'FLTD')}
        self.kp, self.ki, self.kd, self.kff = gain['P'], gain['I'], gain['D'], gain['FF']
        self.imax = gain['IMAX']
        self.alpha_t, self.alpha_e, self.alpha_d = (
            np.array([lowpass_alpha(dt_s, f) for f in gain[name]])
            for name in ('FLTT', 'FLTE', 'FLTD'))

    def reset(self) -> None:
        """Clear the shaped target, the rate PID filters and the integrators."""
        self.attitude_target = None
        self.ang_vel_target = np.zeros(3)
        self.pid_target = np.zeros(3)
        self.pid_error = np.zeros(3)
        self.pid_derivative = np.zeros(3)
        self.integrator = np.zeros(3)
        self.pid_fresh = True
        self.limit = np.zeros(3, dtype=bool)

    def _start(self, st: VehicleState) -> None:
        # relax_attitude_controllers: the target starts where the vehicle is.
        if self.attitude_target is None:
            self.attitude_target = quat_normalize(st.quaternion_wxyz)
            self.ang_vel_target = np.array(st.body_rates_radps, dtype=float)

    def attitude(self, st: VehicleState, q_desired: np.ndarray) -> np.ndarray:
        """input_quaternion with no rate of the setpoint, then the attitude controller."""
        self._start(st)
        q_desired = quat_normalize(q_desired)
        if self.rate_ff:
            error = rotation_vector(quat_multiply(quat_conjugate(self.attitude_target),
                                                  q_desired))
            self.ang_vel_target = np.array([
                input_shaping_angle(math.remainder(error[i], 2.0 * math.pi), self.input_tc_s,
                                    self.accel_max[i], self.ang_vel_target[i], 0.0,
                                    self.rate_max[i], self.dt_s) for i in range(3)])
        else:
            self.attitude_target = q_desired
            self.ang_vel_target = np.zeros(3)
        return self._run_quat(st)

    def body_rates(self, st: VehicleState, rates_sp: np.ndarray) -> np.ndarray:
        """input_rate_bf_roll_pitch_yaw: a slewed rate target, integrated into the attitude."""
        self._start(st)
        if self.rate_ff:
            self.ang_vel_target = np.array([
                _slew(self.ang_vel_target[i], float(rates_sp[i]), self.accel_max[i],
                      self.dt_s) for i in range(3)])
        else:
            self.ang_vel_target = np.asarray(rates_sp, dtype=float)
        return self._run_quat(st, integrate=True)

    def _run_quat(self, st: VehicleState, integrate: bool = False) -> np.ndarray:
        """attitude_controller_run_quat: body-rate target (rad/s) from the shaped target."""
        body = quat_normalize(st.quaternion_wxyz)
        error, thrust_error = self._thrust_heading_error(body)
        bounds = (AP_ACCEL_RP_BOUNDS_RADSS,) * 2 + (AP_ACCEL_Y_BOUNDS_RADSS,)
        rates = np.zeros(3)
        for i in range(3):
            if self.accel_max[i] > 0.0:
                lim = min(max(self.accel_max[i] / 2.0, bounds[i][0]), bounds[i][1])
                rates[i] = sqrt_controller(error[i], self.ang_p[i], lim, self.dt_s)
            else:
                rates[i] = self.ang_p[i] * error[i]
        rates = self._limit_rates(rates)
        to_body = quat_multiply(quat_conjugate(body), self.attitude_target)
        feed_forward = _rotate(to_body, self.ang_vel_target)
        gyro_z = float(st.body_rates_radps[2])
        if thrust_error > 2.0 * AP_THRUST_ERROR_RAD:
            rates[2] = gyro_z              # far off: right the thrust first, yaw waits
        elif thrust_error > AP_THRUST_ERROR_RAD:
            scale = 1.0 - (thrust_error - AP_THRUST_ERROR_RAD) / AP_THRUST_ERROR_RAD
            rates += feed_forward
            rates[2] = gyro_z * (1.0 - scale) + rates[2] * scale
        else:
            rates += feed_forward
        if self.rate_ff or integrate:
            self.attitude_target = quat_multiply(
                self.attitude_target, quat_from_rotation_vector(self.ang_vel_target
                                                                * self.dt_s))
        self.attitude_target = quat_normalize(self.attitude_target)
        return rates

    def _limit_rates(self, rates: np.ndarray) -> np.ndarray:
        limit = self.rate_max
        return np.where(limit > 0.0, np.clip(rates, -limit, limit), rates)

    def _thrust_heading_error(self, body: np.ndarray) -> tuple[np.ndarray, float]:
        """thrust_heading_rotation_angles: (x, y) turn the thrust axis, z the heading."""
        up = np.array([0.0, 0.0, 1.0])
        target_thrust = _rotate(self.attitude_target, up)
        body_thrust = _rotate(body, up)
        thrust_error = math.acos(min(max(float(body_thrust @ target_thrust), -1.0), 1.0))
        axis = np.cross(body_thrust, target_thrust)
        length = float(np.linalg.norm(axis))
        axis = up if length < 1e-12 or thrust_error == 0.0 else axis / length
        axis = _rotate(quat_conjugate(body), axis)
        correction = quat_from_rotation_vector(axis * thrust_error)
        error = rotation_vector(correction)
        heading = quat_multiply(quat_multiply(quat_conjugate(correction), quat_conjugate(body)),
                                self.attitude_target)
        error[2] = rotation_vector(heading)[2]
        if self.ang_p[2] > 0.0:
            yaw_max = AP_ACCEL_Y_BOUNDS_RADSS[1] / self.ang_p[2]
            if abs(error[2]) > yaw_max:
                # The target's heading is pulled to within reach, as ArduPilot does.
                error[2] = min(max(math.remainder(error[2], 2.0 * math.pi), -yaw_max), yaw_max)
                self.attitude_target = quat_multiply(
                    quat_multiply(body, correction),
                    quat_from_rotation_vector(np.array([0.0, 0.0, error[2]])))
        return error, thrust_error

    def rate_torque(self, st: VehicleState, rates_sp: np.ndarray) -> np.ndarray:
        """AC_PID::update_all per axis, plus FF on the filtered target."""
        rates = np.asarray(st.body_rates_radps, dtype=float)
        if self.pid_fresh:
            self.pid_fresh = False
            self.pid_target = np.array(rates_sp, dtype=float)
            self.pid_error = self.pid_target - rates
            self.pid_derivative = np.zeros(3)
        else:
            error_last = self.pid_error
            self.pid_target = self.pid_target + self.alpha_t * (rates_sp - self.pid_target)
            self.pid_error = error_last + self.alpha_e * ((self.pid_target - rates) - error_last)
            derivative = (self.pid_error - error_last) / self.dt_s
            self.pid_derivative = (self.pid_derivative
                                   + self.alpha_d * (derivative - self.pid_derivative))
        # update_i: frozen while the motors limit the axis, unless it unwinds.
        unwinds = self.integrator * self.pid_error < 0.0
        grow = (~self.limit) | unwinds
        integrated = np.clip(self.integrator + self.pid_error * self.ki * self.dt_s,
                             -self.imax, self.imax)
        self.integrator = np.where(self.ki == 0.0, 0.0,
                                   np.where(grow, integrated, self.integrator))
        return (self.kp * self.pid_error + self.integrator + self.kd * self.pid_derivative
                + self.kff * self.pid_target)

    def saturation(self, torque: np.ndarray, saturated: np.ndarray) -> None:
        """Record which axes the motors limited (their integrators freeze unless unwinding)."""
        self.limit = saturated.copy()
