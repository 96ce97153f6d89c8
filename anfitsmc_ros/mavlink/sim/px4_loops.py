# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""PX4's attitude and rate loops (mc_att_control, mc_rate_control) for the simulated vehicle.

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
from anfitsmc_ros.mavlink.sim.loop_math import LowPass2p, _canonical, _rotate, lowpass_alpha

#: PX4 rate_control: the rate error at which the integrator's gain has faded to zero (rad/s).
PX4_I_FADE_RADPS = math.radians(400.0)


_AXES_PX4 = ('ROLL', 'PITCH', 'YAW')


_INT_LIM_PX4 = ('MC_RR_INT_LIM', 'MC_PR_INT_LIM', 'MC_YR_INT_LIM')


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


class Px4Loops:
    """mc_att_control + mc_rate_control state and gains."""

    def __init__(self, p: dict, dt_s: float):
        self.dt_s = dt_s
        self.dgyro: LowPass2p | None = None
        self.set_gains(p)
        self.reset()

    def set_gains(self, p: dict) -> None:
        """Take the parameters ``p`` (PX4 names) and keep the loops' state.

        As PX4 applies a parameter change in flight: the integrators, the yaw torque filter
        and the saturation flags carry on. A new IMU_DGYRO_CUTOFF restarts the derivative
        filter from its next sample (its state belongs to the old coefficients).
        """
        dt_s = self.dt_s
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
        if self.dgyro is None or self.dgyro.cutoff_hz != p['IMU_DGYRO_CUTOFF']:
            self.dgyro = LowPass2p(dt_s, p['IMU_DGYRO_CUTOFF'])

    def reset(self) -> None:
        """Clear the integrators, the derivative filter and the yaw torque filter."""
        self.integral = np.zeros(3)
        self.previous_rates = None
        self.yaw_torque = None
        self.dgyro.reset(None)
        self.saturated_positive = np.zeros(3, dtype=bool)
        self.saturated_negative = np.zeros(3, dtype=bool)

    def attitude(self, st: VehicleState, q_desired: np.ndarray) -> np.ndarray:
        """Return the rate setpoint (rad/s, FLU) of mc_att_control for ``q_desired``."""
        return px4_rate_setpoint(st.quaternion_wxyz, q_desired, self.att_p, self.yaw_weight,
                                 self.rate_max)

    def rate_torque(self, st: VehicleState, rates_sp: np.ndarray) -> np.ndarray:
        """Return mc_rate_control's normalised torque for ``rates_sp`` (rad/s, FLU)."""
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
        """Record which axes the allocation saturated, and on which side (anti-windup)."""
        self.saturated_positive = saturated & (torque > 0.0)
        self.saturated_negative = saturated & (torque < 0.0)
