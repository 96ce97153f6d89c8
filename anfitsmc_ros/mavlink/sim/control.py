# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated autopilot's own loops: position -> attitude -> body rates -> torques, thrust.

The attitude and rate loops are those of the firmware the profile stands for, with its
parameters (:class:`~anfitsmc_ros.mavlink.sim.config.SimConfig` ``px4`` / ``ardupilot``, by
their firmware names), run once per sim period (``1 / rate_hz``):

PX4 (mc_att_control, mc_rate_control)
    Quaternion P control: the desired attitude is split into a reduced attitude (the shortest
    turn of the thrust axis) and a yaw turn, the yaw turn scaled by MC_YAW_WEIGHT (the yaw gain
    divided by it, so small yaw errors keep MC_YAW_P); error ``2 Im(q^-1 q_d)`` times MC_*_P,
    clamped to MC_*RATE_MAX. Rate PID in normalised torque: P and I on the rate error, D on the
    measured angular acceleration (the backward difference of the rate through a 2-pole
    Butterworth at IMU_DGYRO_CUTOFF), FF on the rate setpoint, all but FF scaled by MC_*RATE_K;
    the integrator is clamped to MC_*_INT_LIM, its gain fades with large errors (PX4's
    ``1 - (e / 400 deg/s)^2``), and it stops growing towards a side the allocation saturated
    the period before. The yaw torque passes a first-order low pass at MC_YAW_TQ_CUTOFF.
ArduPilot (AC_AttitudeControl, AC_AttitudeControl_Multi, AC_PID)
    ``input_quaternion``: with ATC_RATE_FF_ENAB a shaped attitude target moves towards the
    setpoint at the rate of the square-root controller (1 / ATC_INPUT_TC, ATC_ACCEL_*_MAX)
    with its rate changing at most ATC_ACCEL_*_MAX; the target's rate is fed forward. The
    error to the target is split into thrust-vector and heading parts, each through the
    square-root controller with ATC_ANG_*_P and half the acceleration limit (clamped to
    40..720 deg/s^2, yaw 10..120); above 30 deg of thrust error the feed-forward fades out, above
    60 deg yaw holds its rate. Rate PID (ATC_RAT_*): target, error and D filters (FLTT, FLTE,
    FLTD, first order; a cutoff at or above the Nyquist rate of the loop is off), D on the
    error, FF on the filtered target, the integrator clamped to IMAX and frozen while the
    motors saturated that axis unless it unwinds. Rate setpoints (attitude ignored) slew at
    ATC_ACCEL_*_MAX and are integrated into the attitude target as ArduPilot does.

Normalised torque to N*m (:func:`torque_authority_nm`) is the allocation of the firmware for
this "+" quad with thrust linear in the motor command: PX4's pseudo-inverse with its roll/pitch
normalisation puts ``1/sqrt(2)`` of the motor range on each of the two rotors of an axis and
the yaw column's largest entry at 1 (``sqrt(2) d T``, ``4 k T``); ArduPilot's AP_MotorsMatrix
scales its roll, pitch and yaw factors to 0.5 (``d T``, ``2 k T``); ``T`` is one rotor's thrust
range, ``k`` its drag torque per newton of thrust. What the rotors can give is then the core's:
thrust and tilt through :func:`~anfitsmc_ros.core.controllers.allocation.allocate`, the torques
through :func:`~anfitsmc_ros.core.controllers.allocation.limit_torques` (thrust kept, the
torques clamped: a simplification of both firmwares' desaturation, which can trade thrust).
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.controllers.allocation import allocate, limit_torques
from anfitsmc_ros.core.frames import (euler_to_quat, quat_conjugate, quat_multiply,
                                      quat_normalize, quat_to_rotation_matrix)
from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.mixer import input_limits, rotor_coefficients
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import VehicleParams
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.sim.config import SimConfig

#: The vertical acceleration (with g) the position hold never goes below, in g: no inverted
#: flight, however fast it is asked to descend.
VERTICAL_FLOOR_G = 0.2
#: The smallest cos(tilt) a thrust is divided by (60 degrees), so near-horizontal attitudes do
#: not ask for unbounded thrust.
COS_TILT_FLOOR = 0.5
#: PX4 rate_control: the rate error at which the integrator's gain has faded to zero (rad/s).
PX4_I_FADE_RADPS = math.radians(400.0)
#: ArduPilot: thrust error above which the rate feed-forward fades out (twice it: gone).
AP_THRUST_ERROR_RAD = math.radians(30.0)
#: ArduPilot: the bounds of the angle controller's acceleration limit (rad/s^2), roll/pitch.
AP_ACCEL_RP_BOUNDS_RADSS = (math.radians(40.0), math.radians(720.0))
#: ... and yaw; the upper one also bounds the yaw error the angle P sees.
AP_ACCEL_Y_BOUNDS_RADSS = (math.radians(10.0), math.radians(120.0))
_AXES_PX4 = ('ROLL', 'PITCH', 'YAW')
_INT_LIM_PX4 = ('MC_RR_INT_LIM', 'MC_PR_INT_LIM', 'MC_YR_INT_LIM')
_AXES_AP = ('RLL', 'PIT', 'YAW')


def torque_authority_nm(profile: str, vehicle: VehicleParams) -> np.ndarray:
    """Torque (N*m, roll pitch yaw) of a normalised torque of 1 in the profile's allocation.

    Parameters
    ----------
    profile : str
        ``modes.PX4`` or ``modes.ARDUPILOT``.
    vehicle : VehicleParams
        The "+" quad of ``core.mixer``.

    Returns
    -------
    numpy.ndarray
        PX4: ``(sqrt(2) d T, sqrt(2) d T, 4 k T)``; ArduPilot: ``(d T, d T, 2 k T)``.
    """
    if vehicle.rotor_layout != 'plus':
        # The mappings below are the firmwares' allocation for a "+" quad; an X frame's is
        # not modelled yet, and a wrong authority would mis-scale every torque silently.
        raise ConfigError('<vehicle>', 'vehicle.rotor_layout',
                          f'the simulated autopilot models a "+" quad only, got '
                          f'{vehicle.rotor_layout!r}')
    c, d, k_nm_s2, _ = rotor_coefficients(vehicle)
    span_n = c * (vehicle.motor_speed_max_radps ** 2 - vehicle.motor_speed_min_radps ** 2)
    drag_m = k_nm_s2 / c
    if profile == modes.PX4:
        return np.array([math.sqrt(2.0) * d * span_n, math.sqrt(2.0) * d * span_n,
                         4.0 * drag_m * span_n])
    return np.array([d * span_n, d * span_n, 2.0 * drag_m * span_n])


def lowpass_alpha(dt_s: float, cutoff_hz: float) -> float:
    """First-order low-pass weight ``dt / (dt + 1 / (2 pi f))``; 1 (no filter) when off.

    A cutoff of 0, or at or above the Nyquist rate ``1 / (2 dt)``, leaves the signal as it is:
    the loop cannot represent it.
    """
    if cutoff_hz <= 0.0 or cutoff_hz >= 0.5 / dt_s:
        return 1.0
    return dt_s / (dt_s + 1.0 / (2.0 * math.pi * cutoff_hz))


class LowPass2p:
    """Second-order Butterworth low pass (bilinear transform), per element of a vector.

    Parameters
    ----------
    dt_s : float
        Sample period.
    cutoff_hz : float
        Cutoff; 0 or at/above the Nyquist rate: no filtering.
    """

    def __init__(self, dt_s: float, cutoff_hz: float):
        self.active = 0.0 < cutoff_hz < 0.5 / dt_s
        if self.active:
            omega = math.tan(math.pi * cutoff_hz * dt_s)
            root2 = math.sqrt(2.0)
            norm = 1.0 + root2 * omega + omega * omega
            self.b0 = omega * omega / norm
            self.a1 = 2.0 * (omega * omega - 1.0) / norm
            self.a2 = (1.0 - root2 * omega + omega * omega) / norm
        self.reset(None)

    def reset(self, value) -> None:
        """Start from ``value`` held forever (None: from the first sample)."""
        if value is None or not self.active:
            self._w = None
            return
        # Direct form II state for a constant input: w = x / (1 + a1 + a2).
        w = np.asarray(value, dtype=float) / (1.0 + self.a1 + self.a2)
        self._w = [w, w.copy()]

    def update(self, value) -> np.ndarray:
        """Filter one sample."""
        x = np.asarray(value, dtype=float)
        if not self.active:
            return x
        if self._w is None:
            self.reset(x)
        w1, w2 = self._w
        w0 = x - self.a1 * w1 - self.a2 * w2
        self._w = [w0, w1]
        return self.b0 * (w0 + 2.0 * w1 + w2)


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    return quat_to_rotation_matrix(q) @ np.asarray(v, dtype=float)


def _canonical(q: np.ndarray) -> np.ndarray:
    return -q if q[0] < 0.0 else q


def quat_from_rotation_vector(v: np.ndarray) -> np.ndarray:
    """Return the unit quaternion of a rotation vector (axis times angle, rad)."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate(([math.cos(angle / 2.0)],
                           np.asarray(v, dtype=float) / angle * math.sin(angle / 2.0)))


def rotation_vector(q: np.ndarray) -> np.ndarray:
    """Return the rotation vector of a unit quaternion, its angle wrapped to [-pi, pi]."""
    sin_half = float(np.linalg.norm(q[1:]))
    if sin_half < 1e-12:
        return np.zeros(3)
    angle = math.remainder(2.0 * math.atan2(sin_half, q[0]), 2.0 * math.pi)
    return np.asarray(q[1:]) / sin_half * angle


def px4_rate_setpoint(q: np.ndarray, q_desired: np.ndarray, gains_per_s: np.ndarray,
                      yaw_weight: float, rate_limit_radps: np.ndarray) -> np.ndarray:
    """PX4 AttitudeControl: body-rate setpoint (rad/s) from the attitude and its setpoint.

    Parameters
    ----------
    q, q_desired : numpy.ndarray
        Attitude and setpoint (w, x, y, z), world <- body.
    gains_per_s : numpy.ndarray
        MC_ROLL_P, MC_PITCH_P, MC_YAW_P.
    yaw_weight : float
        MC_YAW_WEIGHT in [0, 1]: the share of the yaw turn taken at once.
    rate_limit_radps : numpy.ndarray
        MC_*RATE_MAX (rad/s).

    Returns
    -------
    numpy.ndarray
        Body rates (rad/s), each within its limit.
    """
    q = quat_normalize(q)
    qd = quat_normalize(q_desired)
    e_z = _rotate(q, [0.0, 0.0, 1.0])
    e_z_d = _rotate(qd, [0.0, 0.0, 1.0])
    # The shortest world-frame turn of the thrust axis: the reduced desired attitude.
    cross = np.cross(e_z, e_z_d)
    turn = np.concatenate(([float(e_z @ e_z_d) + 1.0], cross))
    norm = float(np.linalg.norm(turn))
    turn = turn / norm if norm > 1e-6 else np.array([0.0, 1.0, 0.0, 0.0])
    if abs(turn[1]) > 1.0 - 1e-5 or abs(turn[2]) > 1.0 - 1e-5:
        qd_red = qd    # thrust axis reversed: the full attitude decides (as PX4 does)
    else:
        qd_red = quat_multiply(turn, q)
    q_mix = _canonical(quat_multiply(quat_conjugate(qd_red), qd))
    w_part = math.cos(yaw_weight * math.acos(min(max(q_mix[0], -1.0), 1.0)))
    z_part = math.sin(yaw_weight * math.asin(min(max(q_mix[3], -1.0), 1.0)))
    qd_mixed = quat_multiply(qd_red, np.array([w_part, 0.0, 0.0, z_part]))
    error = 2.0 * _canonical(quat_multiply(quat_conjugate(q), qd_mixed))[1:]
    gains = np.array(gains_per_s, dtype=float)
    if yaw_weight > 1e-4:
        gains[2] /= yaw_weight     # the weight shrinks the yaw error; keep MC_YAW_P's slope
    return np.clip(gains * error, -rate_limit_radps, rate_limit_radps)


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


class _Px4:
    """mc_att_control + mc_rate_control state and gains."""

    def __init__(self, p: dict, dt_s: float):
        self.dt_s = dt_s
        self.att_p = np.array([p['MC_ROLL_P'], p['MC_PITCH_P'], p['MC_YAW_P']])
        self.yaw_weight = p['MC_YAW_WEIGHT']
        self.rate_max = np.radians([p[f'MC_{a}RATE_MAX'] for a in _AXES_PX4])
        k = np.array([p[f'MC_{a}RATE_K'] for a in _AXES_PX4])
        self.kp = k * [p[f'MC_{a}RATE_P'] for a in _AXES_PX4]
        self.ki = k * [p[f'MC_{a}RATE_I'] for a in _AXES_PX4]
        self.kd = k * [p[f'MC_{a}RATE_D'] for a in _AXES_PX4]
        self.kff = np.array([p[f'MC_{a}RATE_FF'] for a in _AXES_PX4])
        self.int_lim = np.array([p[name] for name in _INT_LIM_PX4])
        self.yaw_alpha = lowpass_alpha(dt_s, p['MC_YAW_TQ_CUTOFF'])
        self.dgyro = LowPass2p(dt_s, p['IMU_DGYRO_CUTOFF'])
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(3)
        self.previous_rates = None
        self.yaw_torque = None
        self.dgyro.reset(None)
        self.saturated_positive = np.zeros(3, dtype=bool)
        self.saturated_negative = np.zeros(3, dtype=bool)

    def attitude(self, st: VehicleState, q_desired: np.ndarray) -> np.ndarray:
        return px4_rate_setpoint(st.quaternion_wxyz, q_desired, self.att_p, self.yaw_weight,
                                 self.rate_max)

    def rate_torque(self, st: VehicleState, rates_sp: np.ndarray) -> np.ndarray:
        rates = np.asarray(st.body_rates_radps, dtype=float)
        if self.previous_rates is None:
            accel = np.zeros(3)        # no earlier sample: no derivative yet
        else:
            accel = (rates - self.previous_rates) / self.dt_s
        self.previous_rates = rates
        accel = self.dgyro.update(accel)
        error = rates_sp - rates
        torque = self.kp * error + self.integral - self.kd * accel + self.kff * rates_sp
        # The integrator after the output, as PX4's RateControl::update does; the saturation
        # is the allocation's of the period before (control_allocator_status).
        grow = np.where(self.saturated_positive, np.minimum(error, 0.0), error)
        grow = np.where(self.saturated_negative, np.maximum(grow, 0.0), grow)
        i_factor = np.maximum(0.0, 1.0 - (grow / PX4_I_FADE_RADPS) ** 2)
        self.integral = np.clip(self.integral + i_factor * self.ki * grow * self.dt_s,
                                -self.int_lim, self.int_lim)
        if self.yaw_torque is None:
            self.yaw_torque = torque[2]
        else:
            self.yaw_torque += self.yaw_alpha * (torque[2] - self.yaw_torque)
        torque[2] = self.yaw_torque
        return torque

    def saturation(self, torque: np.ndarray, saturated: np.ndarray) -> None:
        self.saturated_positive = saturated & (torque > 0.0)
        self.saturated_negative = saturated & (torque < 0.0)


class _ArduPilot:
    """AC_AttitudeControl(_Multi) + three AC_PID state and gains."""

    def __init__(self, p: dict, dt_s: float):
        self.dt_s = dt_s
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
        self.reset()

    def reset(self) -> None:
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
        self.limit = saturated.copy()


class InnerLoops:
    """The autopilot's loops for one vehicle; every method returns the inputs ``[U1..U4]``.

    The attitude and rate loops keep state (integrators, filters, a shaped target): call
    :meth:`reset` when the vehicle is put back on the ground or re-armed. The loop period is
    the sim's (``1 / config.rate_hz``).

    Parameters
    ----------
    config : SimConfig
    vehicle : VehicleParams
        Vehicle parameters (``config/vehicle.yaml``).
    """

    def __init__(self, config: SimConfig, vehicle: VehicleParams):
        self.config = config
        self.vehicle = vehicle
        self.dt_s = 1.0 / config.rate_hz
        self.weight_n = vehicle.mass_kg * vehicle.gravity_mps2
        limits = input_limits(vehicle)
        self.thrust_min_n = limits['thrust_min_n']
        self.thrust_max_n = limits['thrust_max_n']
        self._rotor = (*rotor_coefficients(vehicle), vehicle.motor_speed_min_radps ** 2,
                       vehicle.motor_speed_max_radps ** 2)
        self.torque_authority_nm = torque_authority_nm(config.profile, vehicle)
        if config.profile == modes.PX4:
            self.law = _Px4(config.px4, self.dt_s)
        else:
            self.law = _ArduPilot(config.ardupilot, self.dt_s)

    def reset(self) -> None:
        """Forget integrators, filters and the shaped attitude target."""
        self.law.reset()

    def thrust_from_norm(self, norm: float) -> float:
        """Thrust (N) of a normalised thrust: ``hover_thrust`` carries the weight."""
        return float(norm) / self.config.hover_thrust * self.weight_n

    def attitude_target_thrust(self, st: VehicleState, thrust_field: float) -> float:
        """Thrust (N) of SET_ATTITUDE_TARGET.thrust, as the autopilot's profile reads it."""
        cfg = self.config
        thrust_field = min(max(float(thrust_field), 0.0), 1.0)
        if cfg.profile == modes.ARDUPILOT and not cfg.guid_options & modes.GUID_OPTIONS_THRUST:
            # Climb-rate semantics: 0.5 holds altitude, 1 climbs at the maximum rate.
            if thrust_field >= 0.5:
                climb = (thrust_field - 0.5) * 2.0 * cfg.climb_rate_up_mps
            else:
                climb = (thrust_field - 0.5) * 2.0 * cfg.climb_rate_down_mps
            return self.climb_rate_thrust(st, climb)
        thrust_n = self.thrust_from_norm(thrust_field)
        if cfg.profile == modes.ARDUPILOT and cfg.angle_boost:
            thrust_n /= max(cos_tilt(st), COS_TILT_FLOOR)
        return thrust_n

    def climb_rate_thrust(self, st: VehicleState, climb_rate_mps: float) -> float:
        """Thrust (N) that holds a climb rate (m/s, ENU up) at the present tilt."""
        accel = self.config.velocity_gain_per_s[2] * (climb_rate_mps - st.velocity_mps[2])
        return (self.vehicle.mass_kg * (self.vehicle.gravity_mps2 + accel)
                / max(cos_tilt(st), COS_TILT_FLOOR))

    def position(self, st: VehicleState, target_m: np.ndarray, velocity_sp: np.ndarray,
                 yaw_rad: float, landing: bool) -> list[float]:
        """Hold ``target_m`` (landing: descend at ``velocity_sp[2]``, no height hold)."""
        cfg = self.config
        accel = (np.asarray(cfg.position_gain_per_s2) * (target_m - st.position_m)
                 + np.asarray(cfg.velocity_gain_per_s) * (velocity_sp - st.velocity_mps))
        if landing:
            accel[2] = cfg.velocity_gain_per_s[2] * (velocity_sp[2] - st.velocity_mps[2])
        g = self.vehicle.gravity_mps2
        m = self.vehicle.mass_kg
        thrust_n, roll, pitch, _, _ = allocate(
            float(accel[0]), float(accel[1]), float(accel[2]), yaw_rad, m, g,
            self.thrust_min_n, self.thrust_max_n, cfg.max_tilt_rad, VERTICAL_FLOOR_G * g)
        return self.attitude(st, euler_to_quat(roll, pitch, yaw_rad), thrust_n)

    def attitude(self, st: VehicleState, q_desired: np.ndarray, thrust_n: float) -> list[float]:
        """Track an attitude (ENU<-FLU) with the profile's attitude loop, then its rate loop."""
        return self._rate_loop(st, self.law.attitude(st, q_desired), thrust_n)

    def rates(self, st: VehicleState, rates_flu: np.ndarray, thrust_n: float) -> list[float]:
        """Track body rates (FLU, rad/s): PX4's rate loop; ArduPilot's rate input."""
        rates_flu = np.asarray(rates_flu, dtype=float)
        if isinstance(self.law, _ArduPilot):
            rates_flu = self.law.body_rates(st, rates_flu)
        return self._rate_loop(st, rates_flu, thrust_n)

    def _rate_loop(self, st: VehicleState, rates_sp: np.ndarray, thrust_n: float) -> list[float]:
        torque_norm = self.law.rate_torque(st, rates_sp)
        inputs, saturated = self._limited(thrust_n, torque_norm * self.torque_authority_nm)
        self.law.saturation(torque_norm, saturated)
        return inputs

    def output(self, thrust_n: float, torque_nm) -> list[float]:
        """``[U1..U4]`` within what the rotors can do: thrust limits, then the torques left."""
        return self._limited(thrust_n, torque_nm)[0]

    def _limited(self, thrust_n: float, torque_nm) -> tuple[list[float], np.ndarray]:
        thrust_n = min(max(float(thrust_n), self.thrust_min_n), self.thrust_max_n)
        roll, pitch, yaw, *saturated = limit_torques(thrust_n, float(torque_nm[0]),
                                                     float(torque_nm[1]), float(torque_nm[2]),
                                                     *self._rotor)
        return [thrust_n, roll, pitch, yaw], np.array(saturated, dtype=bool)


def cos_tilt(st: VehicleState) -> float:
    """Return the cosine of the angle between the body z axis and the vertical."""
    return float(quat_to_rotation_matrix(st.quaternion_wxyz)[2, 2])
