# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Vehicle models as right-hand sides ``f(t, x, u, params) -> dx/dt`` and an RK4 step.

The paper's model (:func:`paper_model_rhs`, Euler angles) and a full rigid body
(:func:`rigid_body_rhs`, quaternion, optional motor lag and drag), each a compiled kernel on
named records (:data:`MODEL_STATE`, :data:`MODEL_INPUT`) with its constants in one
:data:`MODEL_PARAMS` record, and :func:`rk4_advance`.
States, inputs and equations: docs/CORE.md, section 2 "Models".
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from anfitsmc_ros.core.jit import hot_kernel
from anfitsmc_ros.core.mixer import is_x_layout, mix_kernel, rotor_coefficients
from anfitsmc_ros.core.vehicle import VehicleParams

PAPER_STATE_SIZE = 12
RIGID_BODY_STATE_SIZE = 13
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


#: The state of either model as the kernels read it (one record): the paper's model uses
#: position, velocity and the ZYX Euler angles and their rates; the rigid body position,
#: velocity, the quaternion wxyz (ENU <- FLU), the FLU body rates and, with a motor lag, the
#: rotor speeds. A model leaves the other's fields at 0; RK4 steps only the fields it uses.
MODEL_STATE = np.dtype([
    ('position_m', np.float64, (3,)), ('velocity_mps', np.float64, (3,)),
    ('euler_rad', np.float64, (3,)), ('euler_rates_radps', np.float64, (3,)),
    ('quaternion_wxyz', np.float64, (4,)), ('body_rates_radps', np.float64, (3,)),
    ('rotor_speeds_radps', np.float64, (4,))])
#: The fields of :data:`MODEL_STATE` each model integrates, in the order of its raw state.
PAPER_FIELDS = ('position_m', 'velocity_mps', 'euler_rad', 'euler_rates_radps')
RIGID_BODY_FIELDS = ('position_m', 'velocity_mps', 'quaternion_wxyz', 'body_rates_radps')
MOTOR_LAG_FIELDS = RIGID_BODY_FIELDS + ('rotor_speeds_radps',)
#: The input of either model at one instant (one record): the paper's model takes the applied
#: inputs U1..U4 (N, N*m, ``types.INPUTS``), the rigid body the commanded rotor speeds and each
#: motor's effectiveness; both the lumped disturbance (``types.AXES``: m/s^2 on x, y, z, rad/s^2
#: on roll, pitch, yaw).
MODEL_INPUT = np.dtype([
    ('applied_inputs', np.float64, (4,)), ('rotor_speeds_radps', np.float64, (4,)),
    ('effectiveness', np.float64, (4,)), ('disturbance', np.float64, (6,))])
#: The fields of the RK4 scratch of :func:`rk4_advance`: the four stage slopes and the point at
#: which the next stage is evaluated, each a :data:`MODEL_STATE`.
RK4_FIELDS = ('k1', 'k2', 'k3', 'k4', 'point')
RK4_SCRATCH = np.dtype([(name, MODEL_STATE) for name in RK4_FIELDS])


# The hot path passes records and their fields (views that hold no reference count): a slice or
# view made per stage costs numba two atomic reference-count updates, which dominated the step.
@hot_kernel
def paper_derivative(x: np.void, u: np.void, p: np.void, out: np.void) -> bool:
    """Write dx/dt of the paper's state ``x`` for the input ``u`` into ``out``.

    ``x``, ``out``: :data:`MODEL_STATE`; ``u``: :data:`MODEL_INPUT`. Returns True where the
    model has no value (an infinite angle): the caller makes the state NaN.
    """
    velocity, euler, rates = x.velocity_mps, x.euler_rad, x.euler_rates_radps
    vx, vy, vz = velocity[0], velocity[1], velocity[2]
    roll, pitch, yaw = euler[0], euler[1], euler[2]
    droll, dpitch, dyaw = rates[0], rates[1], rates[2]
    if math.isinf(roll) or math.isinf(pitch) or math.isinf(yaw):
        return True
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cw, sw = math.cos(yaw), math.sin(yaw)
    inputs, disturbance = u.applied_inputs, u.disturbance
    a = inputs[0] * p.inv_mass_per_kg
    out_v, out_a = out.position_m, out.velocity_mps
    out_v[0], out_v[1], out_v[2] = vx, vy, vz
    out_a[0] = a * (cr * sp * cw + sr * sw) - p.drag_x_per_kg * vx + disturbance[0]
    out_a[1] = a * (cr * sp * sw - sr * cw) - p.drag_y_per_kg * vy + disturbance[1]
    out_a[2] = a * cr * cp - p.gravity_mps2 - p.drag_z_per_kg * vz + disturbance[2]
    out_rates, out_acc = out.euler_rad, out.euler_rates_radps
    out_rates[0], out_rates[1], out_rates[2] = droll, dpitch, dyaw
    out_acc[0] = (p.inertia_ratio_roll * dpitch * dyaw + inputs[1] * p.inv_ixx
                  - p.damping_roll_per_ixx * droll + disturbance[3])
    out_acc[1] = (p.inertia_ratio_pitch * droll * dyaw + inputs[2] * p.inv_iyy
                  - p.damping_pitch_per_iyy * dpitch + disturbance[4])
    out_acc[2] = (p.inertia_ratio_yaw * droll * dpitch + inputs[3] * p.inv_izz
                  - p.damping_yaw_per_izz * dyaw + disturbance[5])
    return False


@hot_kernel
def _rotor(x: np.void, u: np.void, p: np.void, lag: bool, i: int,
           out: np.void) -> tuple[float, bool]:
    """Rotor ``i``'s effective squared speed ``e w^2`` (and its lag rate into ``out``).

    The second value tells whether the square overflowed (a finite speed whose square is
    infinite).
    """
    w_min, w_max, w = p.motor_speed_min_radps, p.motor_speed_max_radps, u.rotor_speeds_radps[i]
    commanded = w_min if w < w_min else w_max if w > w_max else w
    if lag:
        w = x.rotor_speeds_radps[i]
        out.rotor_speeds_radps[i] = (commanded - w) * p.inv_motor_time_constant_per_s
    else:
        w = commanded
    w_sq = w ** p.speed_exponent
    return u.effectiveness[i] * w_sq, math.isinf(w_sq) and math.isfinite(w)


@hot_kernel
def rigid_body_derivative(x: np.void, u: np.void, p: np.void, out: np.void) -> bool:
    """Write dx/dt of the rigid body's state ``x`` for the input ``u`` into ``out``.

    ``x``, ``out``: :data:`MODEL_STATE` (the rotor speeds only with a motor lag); ``u``:
    :data:`MODEL_INPUT`. Without a motor lag the commanded rotor speeds are the speeds, with
    one the speeds in the state follow them. Returns True where the model has no value (a
    rotor speed whose square overflows).
    """
    velocity, q, rates = x.velocity_mps, x.quaternion_wxyz, x.body_rates_radps
    vx, vy, vz = velocity[0], velocity[1], velocity[2]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    pr, qr, rr = rates[0], rates[1], rates[2]
    lag = p.motor_lag
    w1_sq, failed1 = _rotor(x, u, p, lag, 0, out)
    w2_sq, failed2 = _rotor(x, u, p, lag, 1, out)
    w3_sq, failed3 = _rotor(x, u, p, lag, 2, out)
    w4_sq, failed4 = _rotor(x, u, p, lag, 3, out)
    thrust, tau_x, tau_y, tau_z = mix_kernel(w1_sq, w2_sq, w3_sq, w4_sq, p.thrust_coeff_n_s2,
                                             p.arm_length_m, p.torque_coeff_nm_s2, p.x_layout)
    a = thrust * p.inv_mass_per_kg
    disturbance = u.disturbance
    # Body z in the world: the third column of R(q).
    b3x = 2.0 * (qx * qz + qw * qy)
    b3y = 2.0 * (qy * qz - qw * qx)
    b3z = 1.0 - 2.0 * (qx * qx + qy * qy)
    ax = a * b3x - p.drag_x_per_kg * vx + disturbance[0]
    ay = a * b3y - p.drag_y_per_kg * vy + disturbance[1]
    az = a * b3z - p.gravity_mps2 - p.drag_z_per_kg * vz + disturbance[2]
    if p.drag:
        rotor_k, quad_c = p.rotor_drag_per_kg, p.body_drag_quadratic_per_kg
        along = b3x * vx + b3y * vy + b3z * vz
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        ax -= rotor_k * (vx - along * b3x) + quad_c * speed * vx
        ay -= rotor_k * (vy - along * b3y) + quad_c * speed * vy
        az -= rotor_k * (vz - along * b3z) + quad_c * speed * vz
    ixx, iyy, izz = p.ixx, p.iyy, p.izz
    out_v, out_a = out.position_m, out.velocity_mps
    out_v[0], out_v[1], out_v[2] = vx, vy, vz
    out_a[0], out_a[1], out_a[2] = ax, ay, az
    # q' = q (x) (0, w) / 2
    out_q = out.quaternion_wxyz
    out_q[0] = -0.5 * (qx * pr + qy * qr + qz * rr)
    out_q[1] = 0.5 * (qw * pr + qy * rr - qz * qr)
    out_q[2] = 0.5 * (qw * qr - qx * rr + qz * pr)
    out_q[3] = 0.5 * (qw * rr + qx * qr - qy * pr)
    # Euler's equations: I w' = tau - w x (I w) - k w
    out_w = out.body_rates_radps
    out_w[0] = ((iyy - izz) * qr * rr + tau_x - p.damping_roll * pr) / ixx + disturbance[3]
    out_w[1] = ((izz - ixx) * pr * rr + tau_y - p.damping_pitch * qr) / iyy + disturbance[4]
    out_w[2] = ((ixx - iyy) * pr * qr + tau_z - p.damping_yaw * rr) / izz + disturbance[5]
    return failed1 or failed2 or failed3 or failed4


@hot_kernel
def model_derivative(x: np.void, u: np.void, p: np.void, out: np.void) -> bool:
    """Write dx/dt of the model ``p.model`` into ``out``; True if it failed."""
    if p.model == MODEL_PAPER:
        return paper_derivative(x, u, p, out)
    return rigid_body_derivative(x, u, p, out)


@hot_kernel
def _point(x: np.ndarray, k: np.ndarray, h_s: float, out: np.ndarray) -> None:
    """``out = x + h k`` on one field."""
    for i in range(x.shape[0]):
        out[i] = x[i] + h_s * k[i]


@hot_kernel
def _combine(x: np.ndarray, k1: np.ndarray, k2: np.ndarray, k3: np.ndarray, k4: np.ndarray,
             h_s: float, out: np.ndarray) -> None:
    """``out = x + h/6 (k1 + 2 (k2 + k3) + k4)`` on one field; ``out`` may be ``x``."""
    sixth = h_s / 6.0
    for i in range(x.shape[0]):
        out[i] = x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@hot_kernel
def rk4_point(x: np.void, k: np.void, h_s: float, p: np.void, out: np.void) -> None:
    """``out = x + h k`` on the fields model ``p`` integrates: RK4's next evaluation point."""
    _point(x.position_m, k.position_m, h_s, out.position_m)
    _point(x.velocity_mps, k.velocity_mps, h_s, out.velocity_mps)
    if p.model == MODEL_PAPER:
        _point(x.euler_rad, k.euler_rad, h_s, out.euler_rad)
        _point(x.euler_rates_radps, k.euler_rates_radps, h_s, out.euler_rates_radps)
        return
    _point(x.quaternion_wxyz, k.quaternion_wxyz, h_s, out.quaternion_wxyz)
    _point(x.body_rates_radps, k.body_rates_radps, h_s, out.body_rates_radps)
    if p.motor_lag:
        _point(x.rotor_speeds_radps, k.rotor_speeds_radps, h_s, out.rotor_speeds_radps)


@hot_kernel
def rk4_combine(x: np.void, work: np.void, h_s: float, p: np.void) -> None:
    """Move ``x`` to the end of one RK4 step, ``x + h/6 (k1 + 2 (k2 + k3) + k4)``.

    ``work`` is the :data:`RK4_SCRATCH` record; only the fields model ``p`` integrates change.
    """
    k1, k2, k3, k4 = work.k1, work.k2, work.k3, work.k4
    _combine(x.position_m, k1.position_m, k2.position_m, k3.position_m, k4.position_m, h_s,
             x.position_m)
    _combine(x.velocity_mps, k1.velocity_mps, k2.velocity_mps, k3.velocity_mps,
             k4.velocity_mps, h_s, x.velocity_mps)
    if p.model == MODEL_PAPER:
        _combine(x.euler_rad, k1.euler_rad, k2.euler_rad, k3.euler_rad, k4.euler_rad, h_s,
                 x.euler_rad)
        _combine(x.euler_rates_radps, k1.euler_rates_radps, k2.euler_rates_radps,
                 k3.euler_rates_radps, k4.euler_rates_radps, h_s, x.euler_rates_radps)
        return
    _combine(x.quaternion_wxyz, k1.quaternion_wxyz, k2.quaternion_wxyz, k3.quaternion_wxyz,
             k4.quaternion_wxyz, h_s, x.quaternion_wxyz)
    _combine(x.body_rates_radps, k1.body_rates_radps, k2.body_rates_radps,
             k3.body_rates_radps, k4.body_rates_radps, h_s, x.body_rates_radps)
    if p.motor_lag:
        _combine(x.rotor_speeds_radps, k1.rotor_speeds_radps, k2.rotor_speeds_radps,
                 k3.rotor_speeds_radps, k4.rotor_speeds_radps, h_s, x.rotor_speeds_radps)


@hot_kernel
def rk4_advance(x: np.void, u_start: np.void, u_mid: np.void, u_end: np.void, h_s: float,
                p: np.void, work: np.void) -> bool:
    """One RK4 step of :func:`model_derivative` in place on ``x``, inputs held per stage.

    ``x``: :data:`MODEL_STATE`; ``u_start``, ``u_mid``, ``u_end``: the :data:`MODEL_INPUT` at
    the stage times; ``work``: a record with the fields of :data:`RK4_SCRATCH`, taken from an
    array the caller keeps. Returns True if a stage failed (``x`` is then partly updated; the
    caller makes it NaN).
    """
    half = 0.5 * h_s
    k1, k2, k3, k4, point = work.k1, work.k2, work.k3, work.k4, work.point
    failed = model_derivative(x, u_start, p, k1)
    rk4_point(x, k1, half, p, point)
    failed = model_derivative(point, u_mid, p, k2) or failed
    rk4_point(x, k2, half, p, point)
    failed = model_derivative(point, u_mid, p, k3) or failed
    rk4_point(x, k3, h_s, p, point)
    failed = model_derivative(point, u_end, p, k4) or failed
    rk4_combine(x, work, h_s, p)
    return failed


def state_record(fields: Sequence[str], x: Sequence[float]) -> np.ndarray:
    """Return the raw state ``x`` (the values of ``fields`` in order) as a (1,) MODEL_STATE."""
    record = np.zeros(1, MODEL_STATE)
    values = np.asarray(x, dtype=float)
    start = 0
    for name in fields:
        size = MODEL_STATE.fields[name][0].shape[0]
        record[0][name] = values[start:start + size]
        start += size
    if start != values.shape[0]:
        raise ValueError(f'a state of {", ".join(fields)} has {start} values, got '
                         f'{values.shape[0]}')
    return record


def state_values(fields: Sequence[str], record: np.ndarray) -> np.ndarray:
    """Return the raw state of ``fields`` in a (1,) MODEL_STATE ``record`` (a new array)."""
    return np.concatenate([record[0][name] for name in fields])


def input_record(field: str, u: Sequence[float]) -> np.ndarray:
    """Return a model input as a (1,) MODEL_INPUT record: missing health 1, disturbances 0.

    ``u``: the model's own inputs (``field``: ``applied_inputs`` or ``rotor_speeds_radps``),
    then for the rigid body the four effectiveness values, then the disturbance (6).
    """
    record = np.zeros(1, MODEL_INPUT)
    values = [float(v) for v in u]
    record[0][field] = values[:4]
    rest = values[4:]
    if field == 'rotor_speeds_radps':
        record[0]['effectiveness'] = rest[:4] if rest else [1.0] * 4
        rest = rest[4:]
    if rest:
        record[0]['disturbance'] = rest
    return record


def paper_rhs_kernel(x: np.ndarray, u: np.ndarray, params: np.ndarray,
                     out: np.ndarray) -> bool:
    """Write dx/dt of the paper's 12-element state for the 10-element input into ``out``.

    :func:`paper_derivative` on flat arrays. Returns True where the model has no value (an
    infinite angle).
    """
    result = np.zeros(1, MODEL_STATE)
    failed = paper_derivative(state_record(PAPER_FIELDS, x)[0],
                              input_record('applied_inputs', u)[0], params[0], result[0])
    out[:] = state_values(PAPER_FIELDS, result)
    return failed


def rigid_body_rhs_kernel(x: np.ndarray, u: np.ndarray, params: np.ndarray,
                          out: np.ndarray) -> bool:
    """Write dx/dt of the rigid body's 13- (17-) element state for the 14-element input.

    :func:`rigid_body_derivative` on flat arrays; True where the model has no value.
    """
    fields = MOTOR_LAG_FIELDS if params[0]['motor_lag'] else RIGID_BODY_FIELDS
    result = np.zeros(1, MODEL_STATE)
    failed = rigid_body_derivative(state_record(fields, x)[0],
                                   input_record('rotor_speeds_radps', u)[0], params[0],
                                   result[0])
    out[:] = state_values(fields, result)
    return failed


class PaperModel:
    """The paper's model with its constants worked out once."""

    def __init__(self, params: VehicleParams):
        self.params = model_params(MODEL_PAPER, params)

    def rhs(self, t: float, x: Sequence[float], u: Sequence[float]) -> list:
        """dx/dt of the 12-element state for the 10- (or 4-) element input."""
        out = np.empty(PAPER_STATE_SIZE)
        if paper_rhs_kernel(np.asarray(x, dtype=float), u, self.params, out):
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
                                 u, self.params, out):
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
    # Element by element, the arithmetic of rk4_point and rk4_combine.
    x = np.array(x, dtype=float)
    k1 = np.array(f(t_s, x.tolist(), u1), dtype=float)
    k2 = np.array(f(tm, (x + half * k1).tolist(), u2), dtype=float)
    k3 = np.array(f(tm, (x + half * k2).tolist(), u2), dtype=float)
    k4 = np.array(f(te, (x + h_s * k3).tolist(), u4), dtype=float)
    return (x + (h_s / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)).tolist()
