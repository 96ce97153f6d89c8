# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Vehicle models as right-hand sides ``f(t, x, u, params) -> dx/dt`` and an RK4 step.

Two models, both taking the :class:`~anfitsmc_ros.core.vehicle.VehicleParams` of
:func:`~anfitsmc_ros.core.vehicle.load_vehicle` as ``params`` (python-control's
``updfcn(t, x, u, params)`` convention):

* :func:`paper_model_rhs` -- the paper's model (docs/CONTROL_LAW.md#plant-model), second order in
  position and ZYX Euler angles. State (12,) ``[x, y, z, vx, vy, vz, roll, pitch, yaw,
  droll, dpitch, dyaw]`` (world ENU, rad, rad/s). Input (10,) ``[U1, U2, U3, U4, dx, dy, dz,
  droll, dpitch, dyaw]``: the inputs as applied (after the additive actuator faults,
  ``U_r = U_ra + f_r``) and the lumped disturbance accelerations (m/s^2, rad/s^2) added to the
  right-hand side. A 4-element input means no disturbance.
* :func:`rigid_body_rhs` -- a full rigid body: quaternion attitude (w, x, y, z; ENU <- FLU), body
  rates (FLU), ``I w' = tau - w x I w - k w``, the same linear drag on world velocity, gravity;
  optionally (:class:`RigidBodyModel`) a first-order motor lag, rotor drag and quadratic body
  drag. State (13,) ``[position(3), velocity(3), quaternion(4), body_rates(3)]`` (17 with the
  rotor speeds of a motor lag). Input (14,)
  ``[w1..w4 motor speeds (rad/s), e1..e4 motor effectiveness (1 = healthy), lumped disturbance
  (6,)]`` (linear in world m/s^2, angular about body axes rad/s^2); 4 or 8 elements mean healthy
  motors and no disturbance. Speeds are clipped to the motor limits; each rotor's thrust and
  reaction torque are scaled by its effectiveness and mixed with :func:`mixer.mix` for the
  vehicle's rotor layout.

Everything works on plain floats and returns lists: these run four times per physics step, and
numpy's per-call overhead on 3-vectors would be most of the cost. :class:`PaperModel` and
:class:`RigidBodyModel` hold the constants worked out once; the two functions are the same
equations for one call.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

from anfitsmc_ros.core.mixer import mix, rotor_coefficients
from anfitsmc_ros.core.vehicle import VehicleParams

PAPER_STATE_SIZE = 12
RIGID_BODY_STATE_SIZE = 13
_NO_DISTURBANCE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
_HEALTHY = (1.0, 1.0, 1.0, 1.0)

Rhs = Callable[[float, Sequence[float], Sequence[float], VehicleParams], list]


def _translation_constants(params: VehicleParams) -> tuple[float, float, float, float, float]:
    """``(1/m, kx/m, ky/m, kz/m, g)``: what both models' translational equations use."""
    m = params.mass_kg
    kx, ky, kz = params.drag_linear_n_s_per_m
    return (1.0 / m, kx / m, ky / m, kz / m, params.gravity_mps2)


class PaperModel:
    """The paper's model with its constants worked out once (the plant's hot path)."""

    def __init__(self, params: VehicleParams):
        (ixx, iyy, izz), (k1, k2, k3) = params.inertia_kgm2, params.drag_angular_nm_s_per_rad
        self._c = _translation_constants(params) + (
            (iyy - izz) / ixx, (izz - ixx) / iyy, (ixx - iyy) / izz,
            1.0 / ixx, 1.0 / iyy, 1.0 / izz, k1 / ixx, k2 / iyy, k3 / izz)

    def rhs(self, t: float, x: Sequence[float], u: Sequence[float]) -> list:
        """dx/dt of the 12-element state for the 10- (or 4-) element input."""
        inv_m, kxm, kym, kzm, g, h_roll, h_pitch, h_yaw, inv_ixx, inv_iyy, inv_izz, \
            k1i, k2i, k3i = self._c
        _, _, _, vx, vy, vz, roll, pitch, yaw, droll, dpitch, dyaw = x
        if len(u) == 10:
            u1, u2, u3, u4, dx, dy, dz, dr, dp, dw = u
        else:
            (u1, u2, u3, u4), (dx, dy, dz, dr, dp, dw) = u, _NO_DISTURBANCE
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        cw, sw = math.cos(yaw), math.sin(yaw)
        a = u1 * inv_m
        return [
            vx, vy, vz,
            a * (cr * sp * cw + sr * sw) - kxm * vx + dx,
            a * (cr * sp * sw - sr * cw) - kym * vy + dy,
            a * cr * cp - g - kzm * vz + dz,
            droll, dpitch, dyaw,
            h_roll * dpitch * dyaw + u2 * inv_ixx - k1i * droll + dr,
            h_pitch * droll * dyaw + u3 * inv_iyy - k2i * dpitch + dp,
            h_yaw * droll * dpitch + u4 * inv_izz - k3i * dyaw + dw,
        ]


class RigidBodyModel:
    """The rigid-body model with its constants worked out once (the plant's hot path).

    Parameters
    ----------
    params : VehicleParams
        The vehicle flown (rotor layout included).
    motor_time_constant_s : float
        First-order lag of each rotor's speed on its command (s); 0: the rotors follow at
        once. Above 0 the state grows by the four rotor speeds (rad/s, after the 13).
    rotor_drag_n_s_per_m : float
        Lumped rotor (induced and blade-flapping) drag: ``-k (v - (b3 . v) b3)``, linear in
        the air velocity in the rotor plane (no wind: the velocity), N*s/m.
    body_drag_quadratic_n_s2_per_m2 : float
        Body drag ``-c |v| v`` (N*s^2/m^2), on top of the vehicle's linear drag.
    """

    def __init__(self, params: VehicleParams, motor_time_constant_s: float = 0.0,
                 rotor_drag_n_s_per_m: float = 0.0,
                 body_drag_quadratic_n_s2_per_m2: float = 0.0):
        (ixx, iyy, izz), (k1, k2, k3) = params.inertia_kgm2, params.drag_angular_nm_s_per_rad
        self._c = _translation_constants(params) + (ixx, iyy, izz, k1, k2, k3)
        self._limits = (params.motor_speed_min_radps, params.motor_speed_max_radps)
        self._mixing = rotor_coefficients(params)
        self._inv_tau = 1.0 / motor_time_constant_s if motor_time_constant_s > 0.0 else 0.0
        inv_m = 1.0 / params.mass_kg
        self._drag = ((rotor_drag_n_s_per_m * inv_m, body_drag_quadratic_n_s2_per_m2 * inv_m)
                      if rotor_drag_n_s_per_m or body_drag_quadratic_n_s2_per_m2 else None)

    @property
    def state_size(self) -> int:
        """13, or 17 with the rotor speeds of a motor lag."""
        return RIGID_BODY_STATE_SIZE + (4 if self._inv_tau else 0)

    def rhs(self, t: float, x: Sequence[float], u: Sequence[float]) -> list:
        """dx/dt of the 13- (17-) element state for the 14- (or 8- or 4-) element input.

        The first four inputs are the commanded rotor speeds; without a motor lag they are the
        speeds, with one the speeds in the state follow them.
        """
        inv_m, kxm, kym, kzm, g, ixx, iyy, izz, k1, k2, k3 = self._c
        w_min, w_max = self._limits
        _, _, _, vx, vy, vz, qw, qx, qy, qz, p, q, r, *rotor = x
        n = len(u)
        effectiveness = u[4:8] if n >= 8 else _HEALTHY
        dx, dy, dz, dr, dp, dw = u[8:14] if n >= 14 else _NO_DISTURBANCE
        commanded = [w_min if w < w_min else w_max if w > w_max else w for w in u[0:4]]
        inv_tau = self._inv_tau
        if inv_tau:
            w_sq = [e * w ** 2 for w, e in zip(rotor, effectiveness)]
            rotor_rates = [(c - w) * inv_tau for c, w in zip(commanded, rotor)]
        else:
            w_sq = [e * w ** 2 for w, e in zip(commanded, effectiveness)]
        thrust, tau_x, tau_y, tau_z = mix(w_sq, *self._mixing)
        a = thrust * inv_m
        # Body z in the world: the third column of R(q).
        b3x = 2.0 * (qx * qz + qw * qy)
        b3y = 2.0 * (qy * qz - qw * qx)
        b3z = 1.0 - 2.0 * (qx * qx + qy * qy)
        ax = a * b3x - kxm * vx + dx
        ay = a * b3y - kym * vy + dy
        az = a * b3z - g - kzm * vz + dz
        if self._drag is not None:
            rotor_k, quad_c = self._drag
            along = b3x * vx + b3y * vy + b3z * vz
            speed = math.sqrt(vx * vx + vy * vy + vz * vz)
            ax -= rotor_k * (vx - along * b3x) + quad_c * speed * vx
            ay -= rotor_k * (vy - along * b3y) + quad_c * speed * vy
            az -= rotor_k * (vz - along * b3z) + quad_c * speed * vz
        out = [
            vx, vy, vz, ax, ay, az,
            # q' = q (x) (0, w) / 2
            -0.5 * (qx * p + qy * q + qz * r),
            0.5 * (qw * p + qy * r - qz * q),
            0.5 * (qw * q - qx * r + qz * p),
            0.5 * (qw * r + qx * q - qy * p),
            # Euler's equations: I w' = tau - w x (I w) - k w
            ((iyy - izz) * q * r + tau_x - k1 * p) / ixx + dr,
            ((izz - ixx) * p * r + tau_y - k2 * q) / iyy + dp,
            ((ixx - iyy) * p * q + tau_z - k3 * r) / izz + dw,
        ]
        if inv_tau:
            out += rotor_rates
        return out


def paper_model_rhs(t: float, x: Sequence[float], u: Sequence[float],
                    params: VehicleParams) -> list:
    """Return the time derivative of the 12-element state under the paper's model.

    The model is docs/CONTROL_LAW.md#plant-model.
    """
    return PaperModel(params).rhs(t, x, u)


def rigid_body_rhs(t: float, x: Sequence[float], u: Sequence[float],
                   params: VehicleParams) -> list:
    """Return the time derivative of the 13-element state under the rigid-body model.

    The model is driven by motor speeds.
    """
    return RigidBodyModel(params).rhs(t, x, u)


def rk4_step(rhs: Rhs, t_s: float, x: Sequence[float], u, h_s: float,
             params: VehicleParams) -> list:
    """One classical Runge-Kutta step of length ``h_s`` from ``(t_s, x)``.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, x, u, params) -> dx/dt``.
    u : sequence or callable
        The input, constant over the step, or ``u(t)`` evaluated at each stage time (how the
        plant applies time-varying disturbances and faults under a zero-order-held command).
    """
    if callable(u):
        u1, u2, u4 = u(t_s), u(t_s + 0.5 * h_s), u(t_s + h_s)
    else:
        u1 = u2 = u4 = u
    return rk4_step_stages(lambda t, state, inp: rhs(t, state, inp, params), t_s, x,
                           (u1, u2, u4), h_s)


def rk4_step_stages(f: Callable[[float, Sequence[float], Sequence[float]], list], t_s: float,
                    x: Sequence[float], stage_inputs, h_s: float, t_mid_s: float | None = None,
                    t_end_s: float | None = None) -> list:
    """RK4 of ``f(t, x, u)`` with the inputs already evaluated at the start, middle and end.

    ``t_mid_s`` and ``t_end_s`` default to ``t_s + h/2`` and ``t_s + h``; the plant passes
    them computed from integer nanoseconds so that stage times are exact.
    """
    u1, u2, u4 = stage_inputs
    half = 0.5 * h_s
    tm = t_s + half if t_mid_s is None else t_mid_s
    te = t_s + h_s if t_end_s is None else t_end_s
    k1 = f(t_s, x, u1)
    k2 = f(tm, [a + half * b for a, b in zip(x, k1)], u2)
    k3 = f(tm, [a + half * b for a, b in zip(x, k2)], u2)
    k4 = f(te, [a + h_s * b for a, b in zip(x, k3)], u4)
    sixth = h_s / 6.0
    return [a + sixth * (b1 + 2.0 * (b2 + b3) + b4)
            for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
