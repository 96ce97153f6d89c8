# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Vehicle models as right-hand sides ``f(t, x, u, params) -> dx/dt`` and an RK4 step.

The paper's model (:func:`paper_model_rhs`, Euler angles) and a full rigid body
(:func:`rigid_body_rhs`, quaternion, optional motor lag and drag), each a compiled kernel on
float64 arrays with its constants in one :data:`MODEL_PARAMS` record, and :func:`rk4_rows`.
States, inputs and equations: docs/CORE.md, section 2 "Models".
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from anfitsmc_ros.core.jit import hot_kernel, kernel
from anfitsmc_ros.core.mixer import is_x_layout, mix_kernel, rotor_coefficients
from anfitsmc_ros.core.vehicle import VehicleParams

PAPER_STATE_SIZE = 12
RIGID_BODY_STATE_SIZE = 13
#: Input sizes of the two models as the kernels take them (disturbance and health included).
PAPER_INPUT_SIZE = 10
RIGID_BODY_INPUT_SIZE = 14
#: ``model`` of :data:`MODEL_PARAMS`.
MODEL_PAPER = 0
MODEL_RIGID_BODY = 1

#: A model's constants, worked out once by :func:`model_params` (one record; both models).
MODEL_PARAMS = np.dtype([
    ('model', np.int64),                    # MODEL_PAPER or MODEL_RIGID_BODY
    ('x_layout', np.bool_),                 # rotors on the diagonals (core.mixer)
    ('motor_lag', np.bool_),                # the rotor speeds are states
    ('drag', np.bool_),                     # rotor or quadratic body drag
    ('inv_mass_per_kg', np.float64),
    ('drag_x_per_kg', np.float64), ('drag_y_per_kg', np.float64),     # kx / m ... (1/s)
    ('drag_z_per_kg', np.float64),
    ('gravity_mps2', np.float64),
    # The paper's model: (Iyy - Izz) / Ixx ..., 1 / Ixx ..., k1 / Ixx ...
    ('inertia_ratio_roll', np.float64), ('inertia_ratio_pitch', np.float64),
    ('inertia_ratio_yaw', np.float64),
    ('inv_ixx', np.float64), ('inv_iyy', np.float64), ('inv_izz', np.float64),
    ('damping_roll_per_ixx', np.float64), ('damping_pitch_per_iyy', np.float64),
    ('damping_yaw_per_izz', np.float64),
    # The rigid body: inertia (kg m^2), damping (N m s/rad), speed limits (rad/s).
    ('ixx', np.float64), ('iyy', np.float64), ('izz', np.float64),
    ('damping_roll', np.float64), ('damping_pitch', np.float64), ('damping_yaw', np.float64),
    ('motor_speed_min_radps', np.float64), ('motor_speed_max_radps', np.float64),
    ('inv_motor_time_constant_per_s', np.float64),      # 0: no lag
    ('rotor_drag_per_kg', np.float64), ('body_drag_quadratic_per_kg', np.float64),
    # The rotor constants (core.mixer) and the squared speed limits, for both models.
    ('thrust_coeff_n_s2', np.float64), ('arm_length_m', np.float64),
    ('torque_coeff_nm_s2', np.float64),
    ('motor_speed_sq_min', np.float64), ('motor_speed_sq_max', np.float64),
    # 2.0, the exponent of a rotor's speed, as data: the model squares with libm's pow (the
    # results were made with it), which differs from ``w * w`` by one ulp for about 0.1 % of
    # speeds; an exponent known only at run time keeps LLVM from folding pow(w, 2) into a
    # multiplication.
    ('speed_exponent', np.float64),
])

Rhs = Callable[[float, Sequence[float], Sequence[float], VehicleParams], list]


def model_params(model: int, params: VehicleParams, motor_time_constant_s: float = 0.0,
                 rotor_drag_n_s_per_m: float = 0.0,
                 body_drag_quadratic_n_s2_per_m2: float = 0.0) -> np.ndarray:
    """Pack a model's constants for the kernels, worked out once.

    Parameters
    ----------
    model : int
        :data:`MODEL_PAPER` or :data:`MODEL_RIGID_BODY`.
    params : VehicleParams
        The vehicle flown (rotor layout included).
    motor_time_constant_s, rotor_drag_n_s_per_m, body_drag_quadratic_n_s2_per_m2 : float
        The rigid body's motor lag and drag, as :class:`RigidBodyModel`.

    Returns
    -------
    numpy.ndarray
        One :data:`MODEL_PARAMS` record, shape (1,): the kernels read ``params[0]``.
    """
    m = params.mass_kg
    kx, ky, kz = params.drag_linear_n_s_per_m
    (ixx, iyy, izz), (k1, k2, k3) = params.inertia_kgm2, params.drag_angular_nm_s_per_rad
    c, d, k, azimuth = rotor_coefficients(params)
    w_min, w_max = params.motor_speed_min_radps, params.motor_speed_max_radps
    inv_m = 1.0 / m
    record = np.zeros(1, dtype=MODEL_PARAMS)
    p = record[0]
    p['inv_mass_per_kg'] = inv_m
    p['drag_x_per_kg'], p['drag_y_per_kg'], p['drag_z_per_kg'] = kx / m, ky / m, kz / m
    p['gravity_mps2'] = params.gravity_mps2
    p['inertia_ratio_roll'] = (iyy - izz) / ixx
    p['inertia_ratio_pitch'] = (izz - ixx) / iyy
    p['inertia_ratio_yaw'] = (ixx - iyy) / izz
    p['inv_ixx'], p['inv_iyy'], p['inv_izz'] = 1.0 / ixx, 1.0 / iyy, 1.0 / izz
    p['damping_roll_per_ixx'] = k1 / ixx
    p['damping_pitch_per_iyy'] = k2 / iyy
    p['damping_yaw_per_izz'] = k3 / izz
    p['ixx'], p['iyy'], p['izz'] = ixx, iyy, izz
    p['damping_roll'], p['damping_pitch'], p['damping_yaw'] = k1, k2, k3
    p['motor_speed_min_radps'], p['motor_speed_max_radps'] = w_min, w_max
    p['inv_motor_time_constant_per_s'] = (1.0 / motor_time_constant_s
                                          if motor_time_constant_s > 0.0 else 0.0)
    p['rotor_drag_per_kg'] = rotor_drag_n_s_per_m * inv_m
    p['body_drag_quadratic_per_kg'] = body_drag_quadratic_n_s2_per_m2 * inv_m
    p['thrust_coeff_n_s2'], p['arm_length_m'], p['torque_coeff_nm_s2'] = c, d, k
    p['motor_speed_sq_min'], p['motor_speed_sq_max'] = w_min ** 2, w_max ** 2
    p['speed_exponent'] = 2.0
    p['model'] = model
    p['x_layout'] = is_x_layout(azimuth)
    p['motor_lag'] = p['inv_motor_time_constant_per_s'] != 0.0
    p['drag'] = bool(rotor_drag_n_s_per_m or body_drag_quadratic_n_s2_per_m2)
    return record


#: The fields of the RK4 scratch of :func:`rk4_rows`: the four stage slopes and the point at
#: which the next stage is evaluated.
RK4_FIELDS = ('k1', 'k2', 'k3', 'k4', 'point')
#: The widest state (the rigid body with its four rotor speeds), the width of a plant's scratch.
MAX_STATE_SIZE = RIGID_BODY_STATE_SIZE + 4


def rk4_scratch(width: int) -> np.dtype:
    """Return the record of :func:`rk4_rows`' scratch, each field (1, ``width``)."""
    return np.dtype([(name, np.float64, (1, width)) for name in RK4_FIELDS])


# The hot path works on rows of 2-D arrays, passed whole with row indices, and on the fields of
# a scratch record (views that hold no reference count): a slice or view made per stage costs
# numba two atomic reference-count updates, which dominated the step. The 1-D entry points
# (paper_rhs_kernel, rigid_body_rhs_kernel) wrap the same code.
@hot_kernel
def paper_rhs_rows(xs: np.ndarray, x_row: int, us: np.ndarray, u_row: int, p: np.void,
                   outs: np.ndarray, out_row: int) -> bool:
    """Write dx/dt of the paper's state ``xs[x_row]`` for the input ``us[u_row]`` (10).

    The result goes to ``outs[out_row, :12]``. Returns True where the model has no value (an
    infinite angle): the caller makes the state NaN.
    """
    vx, vy, vz = xs[x_row, 3], xs[x_row, 4], xs[x_row, 5]
    roll, pitch, yaw = xs[x_row, 6], xs[x_row, 7], xs[x_row, 8]
    droll, dpitch, dyaw = xs[x_row, 9], xs[x_row, 10], xs[x_row, 11]
    if math.isinf(roll) or math.isinf(pitch) or math.isinf(yaw):
        return True
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cw, sw = math.cos(yaw), math.sin(yaw)
    a = us[u_row, 0] * p.inv_mass_per_kg
    outs[out_row, 0], outs[out_row, 1], outs[out_row, 2] = vx, vy, vz
    outs[out_row, 3] = a * (cr * sp * cw + sr * sw) - p.drag_x_per_kg * vx + us[u_row, 4]
    outs[out_row, 4] = a * (cr * sp * sw - sr * cw) - p.drag_y_per_kg * vy + us[u_row, 5]
    outs[out_row, 5] = a * cr * cp - p.gravity_mps2 - p.drag_z_per_kg * vz + us[u_row, 6]
    outs[out_row, 6], outs[out_row, 7], outs[out_row, 8] = droll, dpitch, dyaw
    outs[out_row, 9] = (p.inertia_ratio_roll * dpitch * dyaw + us[u_row, 1] * p.inv_ixx
                        - p.damping_roll_per_ixx * droll + us[u_row, 7])
    outs[out_row, 10] = (p.inertia_ratio_pitch * droll * dyaw + us[u_row, 2] * p.inv_iyy
                         - p.damping_pitch_per_iyy * dpitch + us[u_row, 8])
    outs[out_row, 11] = (p.inertia_ratio_yaw * droll * dpitch + us[u_row, 3] * p.inv_izz
                         - p.damping_yaw_per_izz * dyaw + us[u_row, 9])
    return False


@kernel
def paper_rhs_kernel(x: np.ndarray, u: np.ndarray, params: np.ndarray,
                     out: np.ndarray) -> bool:
    """Write dx/dt of the paper's 12-element state for the 10-element input into ``out``.

    :func:`paper_rhs_rows` on 1-D arrays. Returns True where the model has no value (an
    infinite angle).
    """
    return paper_rhs_rows(x.reshape((1, x.shape[0])), 0, u.reshape((1, u.shape[0])), 0,
                          params[0],
                          out.reshape((1, out.shape[0])), 0)


@hot_kernel
def _rotor(xs: np.ndarray, x_row: int, us: np.ndarray, u_row: int, p: np.void, lag: bool,
           i: int, outs: np.ndarray, out_row: int) -> tuple[float, bool]:
    """Rotor ``i``'s effective squared speed ``e w^2`` (and its lag rate into ``outs``).

    The second value tells whether the square overflowed (a finite speed whose square is
    infinite).
    """
    w_min, w_max, w = p.motor_speed_min_radps, p.motor_speed_max_radps, us[u_row, i]
    commanded = w_min if w < w_min else w_max if w > w_max else w
    if lag:
        w = xs[x_row, 13 + i]
        outs[out_row, 13 + i] = (commanded - w) * p.inv_motor_time_constant_per_s
    else:
        w = commanded
    w_sq = w ** p.speed_exponent
    return us[u_row, 4 + i] * w_sq, math.isinf(w_sq) and math.isfinite(w)


@hot_kernel
def rigid_body_rhs_rows(xs: np.ndarray, x_row: int, us: np.ndarray, u_row: int, p: np.void,
                        outs: np.ndarray, out_row: int) -> bool:
    """Write dx/dt of the rigid body's state ``xs[x_row]`` for the input ``us[u_row]`` (14).

    The result goes to ``outs[out_row, :13]`` (``:17`` with a motor lag). The first four
    inputs are the commanded rotor speeds; without a motor lag they are the speeds, with one
    the speeds in the state follow them. Returns True where the model has no value (a
    rotor speed whose square overflows).
    """
    vx, vy, vz = xs[x_row, 3], xs[x_row, 4], xs[x_row, 5]
    qw, qx, qy, qz = xs[x_row, 6], xs[x_row, 7], xs[x_row, 8], xs[x_row, 9]
    pr, qr, rr = xs[x_row, 10], xs[x_row, 11], xs[x_row, 12]
    lag = p.motor_lag
    w1_sq, failed1 = _rotor(xs, x_row, us, u_row, p, lag, 0, outs, out_row)
    w2_sq, failed2 = _rotor(xs, x_row, us, u_row, p, lag, 1, outs, out_row)
    w3_sq, failed3 = _rotor(xs, x_row, us, u_row, p, lag, 2, outs, out_row)
    w4_sq, failed4 = _rotor(xs, x_row, us, u_row, p, lag, 3, outs, out_row)
    thrust, tau_x, tau_y, tau_z = mix_kernel(w1_sq, w2_sq, w3_sq, w4_sq, p.thrust_coeff_n_s2,
                                             p.arm_length_m, p.torque_coeff_nm_s2, p.x_layout)
    a = thrust * p.inv_mass_per_kg
    # Body z in the world: the third column of R(q).
    b3x = 2.0 * (qx * qz + qw * qy)
    b3y = 2.0 * (qy * qz - qw * qx)
    b3z = 1.0 - 2.0 * (qx * qx + qy * qy)
    ax = a * b3x - p.drag_x_per_kg * vx + us[u_row, 8]
    ay = a * b3y - p.drag_y_per_kg * vy + us[u_row, 9]
    az = a * b3z - p.gravity_mps2 - p.drag_z_per_kg * vz + us[u_row, 10]
    if p.drag:
        rotor_k, quad_c = p.rotor_drag_per_kg, p.body_drag_quadratic_per_kg
        along = b3x * vx + b3y * vy + b3z * vz
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        ax -= rotor_k * (vx - along * b3x) + quad_c * speed * vx
        ay -= rotor_k * (vy - along * b3y) + quad_c * speed * vy
        az -= rotor_k * (vz - along * b3z) + quad_c * speed * vz
    ixx, iyy, izz = p.ixx, p.iyy, p.izz
    outs[out_row, 0], outs[out_row, 1], outs[out_row, 2] = vx, vy, vz
    outs[out_row, 3], outs[out_row, 4], outs[out_row, 5] = ax, ay, az
    # q' = q (x) (0, w) / 2
    outs[out_row, 6] = -0.5 * (qx * pr + qy * qr + qz * rr)
    outs[out_row, 7] = 0.5 * (qw * pr + qy * rr - qz * qr)
    outs[out_row, 8] = 0.5 * (qw * qr - qx * rr + qz * pr)
    outs[out_row, 9] = 0.5 * (qw * rr + qx * qr - qy * pr)
    # Euler's equations: I w' = tau - w x (I w) - k w
    outs[out_row, 10] = ((iyy - izz) * qr * rr + tau_x - p.damping_roll * pr) / ixx + us[u_row, 11]
    outs[out_row, 11] = (((izz - ixx) * pr * rr + tau_y - p.damping_pitch * qr) / iyy
                         + us[u_row, 12])
    outs[out_row, 12] = ((ixx - iyy) * pr * qr + tau_z - p.damping_yaw * rr) / izz + us[u_row, 13]
    return failed1 or failed2 or failed3 or failed4


@kernel
def rigid_body_rhs_kernel(x: np.ndarray, u: np.ndarray, params: np.ndarray,
                          out: np.ndarray) -> bool:
    """Write dx/dt of the rigid body's 13- (17-) element state for the 14-element input.

    :func:`rigid_body_rhs_rows` on 1-D arrays; True where the model has no value.
    """
    return rigid_body_rhs_rows(x.reshape((1, x.shape[0])), 0, u.reshape((1, u.shape[0])), 0,
                               params[0], out.reshape((1, out.shape[0])), 0)


@hot_kernel
def model_rhs_rows(xs: np.ndarray, x_row: int, us: np.ndarray, u_row: int, p: np.void,
                   outs: np.ndarray, out_row: int) -> bool:
    """Write dx/dt of the model ``p.model`` into ``outs[out_row]``; True if it failed."""
    if p.model == MODEL_PAPER:
        return paper_rhs_rows(xs, x_row, us, u_row, p, outs, out_row)
    return rigid_body_rhs_rows(xs, x_row, us, u_row, p, outs, out_row)


@hot_kernel
def rk4_point(x: np.ndarray, k: np.ndarray, h_s: float, out: np.ndarray) -> None:
    """``out = x + h k`` (each (1, n) or wider): where RK4 evaluates its next stage."""
    for i in range(x.shape[1]):
        out[0, i] = x[0, i] + h_s * k[0, i]


@hot_kernel
def rk4_combine(x: np.ndarray, work: np.void, h_s: float, out: np.ndarray) -> None:
    """Write the end of one RK4 step, ``x + h/6 (k1 + 2 (k2 + k3) + k4)``, into ``out``.

    ``work`` is the :func:`rk4_scratch` record; ``x`` and ``out`` (1, n), ``out`` may be ``x``.
    """
    sixth = h_s / 6.0
    k1, k2, k3, k4 = work.k1, work.k2, work.k3, work.k4
    for i in range(x.shape[1]):
        out[0, i] = x[0, i] + sixth * (k1[0, i] + 2.0 * (k2[0, i] + k3[0, i]) + k4[0, i])


@hot_kernel
def rk4_rows(x: np.ndarray, u_start: np.ndarray, u_mid: np.ndarray, u_end: np.ndarray,
             h_s: float, p: np.void, work: np.void) -> bool:
    """One RK4 step of :func:`model_rhs_rows` in place on ``x`` (1, n), inputs held per stage.

    ``u_start``, ``u_mid``, ``u_end`` (1, m) are the inputs at the stage times; ``work`` is a
    record with the fields of :func:`rk4_scratch` (at least n wide), taken from an array the
    caller keeps. Returns True if a stage failed (``x`` is then partly updated; the caller
    makes it NaN).
    """
    half = 0.5 * h_s
    k1, k2, k3, k4, point = work.k1, work.k2, work.k3, work.k4, work.point
    failed = model_rhs_rows(x, 0, u_start, 0, p, k1, 0)
    rk4_point(x, k1, half, point)
    failed = model_rhs_rows(point, 0, u_mid, 0, p, k2, 0) or failed
    rk4_point(x, k2, half, point)
    failed = model_rhs_rows(point, 0, u_mid, 0, p, k3, 0) or failed
    rk4_point(x, k3, h_s, point)
    failed = model_rhs_rows(point, 0, u_end, 0, p, k4, 0) or failed
    rk4_combine(x, work, h_s, x)
    return failed


def _padded(u: Sequence[float], size: int) -> np.ndarray:
    """Return the input as the kernels take it: missing health entries 1, disturbances 0."""
    out = np.zeros(size)
    n = len(u)
    out[:n] = [float(v) for v in u]
    if size == RIGID_BODY_INPUT_SIZE and n < 8:
        out[4:8] = 1.0
    return out


class PaperModel:
    """The paper's model with its constants worked out once."""

    def __init__(self, params: VehicleParams):
        self.params = model_params(MODEL_PAPER, params)

    def rhs(self, t: float, x: Sequence[float], u: Sequence[float]) -> list:
        """dx/dt of the 12-element state for the 10- (or 4-) element input."""
        out = np.empty(PAPER_STATE_SIZE)
        if paper_rhs_kernel(np.asarray(x, dtype=float), _padded(u, PAPER_INPUT_SIZE),
                            self.params, out):
            raise ValueError('math domain error: an infinite angle')
        return out.tolist()


class RigidBodyModel:
    """The rigid-body model with its constants worked out once.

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
        self.params = model_params(MODEL_RIGID_BODY, params, motor_time_constant_s,
                                   rotor_drag_n_s_per_m, body_drag_quadratic_n_s2_per_m2)

    @property
    def state_size(self) -> int:
        """13, or 17 with the rotor speeds of a motor lag."""
        return RIGID_BODY_STATE_SIZE + (4 if self.params[0]['motor_lag'] else 0)

    def rhs(self, t: float, x: Sequence[float], u: Sequence[float]) -> list:
        """dx/dt of the 13- (17-) element state for the 14- (or 8- or 4-) element input.

        The first four inputs are the commanded rotor speeds; without a motor lag they are the
        speeds, with one the speeds in the state follow them.
        """
        out = np.empty(self.state_size)
        if rigid_body_rhs_kernel(np.asarray(x, dtype=float)[:self.state_size],
                                 _padded(u, RIGID_BODY_INPUT_SIZE), self.params, out):
            raise OverflowError('a rotor speed squared overflows')
        return out.tolist()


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
    x = np.array(x, dtype=float).reshape(1, -1)
    scratch = np.zeros(1, rk4_scratch(x.shape[1]))
    k1, k2, k3, k4, point = (scratch[name][0] for name in RK4_FIELDS)
    k1[0] = f(t_s, x[0].tolist(), u1)
    rk4_point(x, k1, half, point)
    k2[0] = f(tm, point[0].tolist(), u2)
    rk4_point(x, k2, half, point)
    k3[0] = f(tm, point[0].tolist(), u2)
    rk4_point(x, k3, h_s, point)
    k4[0] = f(te, point[0].tolist(), u4)
    rk4_combine(x, scratch[0], h_s, x)
    return x[0].tolist()
