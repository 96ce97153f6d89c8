# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The rotor mixing of the "+" (the paper's) and X layouts and the input limits they imply.

The mixing and its inverse are compiled kernels on floats (:func:`mix_kernel`,
:func:`unmix_kernel`) that the plant calls at every RK4 stage; ``mix``/``unmix`` are their
Python entry points. Equations, layouts and limits: docs/CORE.md, section 1, and
docs/CONTROL_LAW.md#rotor-mixing-and-input-limits.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from anfitsmc_ros.core.jit import kernel
from anfitsmc_ros.core.vehicle import VehicleParams

#: Azimuth of rotor 1 from body +x (rad, counter-clockwise seen from above) per layout.
LAYOUT_AZIMUTH_RAD = {'plus': 0.0, 'x': -math.pi / 4.0}
_X_AZIMUTH_RAD = LAYOUT_AZIMUTH_RAD['x']
#: cos(pi/4): an X rotor's distance from each body axis per unit arm length.
_X_OFFSET = math.sqrt(0.5)


def _is_x(rotor_azimuth_rad: float) -> bool:
    """Whether the azimuth is the X layout's (0 is "+"; nothing else is a layout)."""
    if rotor_azimuth_rad == 0.0:
        return False
    if rotor_azimuth_rad == _X_AZIMUTH_RAD:
        return True
    raise ValueError(f'rotor azimuth {rotor_azimuth_rad!r} rad is not a layout of '
                     f'{LAYOUT_AZIMUTH_RAD}')


@kernel
def mix_kernel(w1_sq: float, w2_sq: float, w3_sq: float, w4_sq: float, thrust_coeff_n_s2: float,
               arm_length_m: float, torque_coeff_nm_s2: float,
               x_layout: bool) -> tuple[float, float, float, float]:
    """Compute inputs ``(U1, U2, U3, U4)`` (N, N*m) from squared motor speeds (X or "+")."""
    c, d = thrust_coeff_n_s2, arm_length_m
    w1, w2, w3, w4 = w1_sq, w2_sq, w3_sq, w4_sq
    yaw = torque_coeff_nm_s2 * (w1 - w2 + w3 - w4)
    if x_layout:
        sc = _X_OFFSET * d * c
        return (c * (w1 + w2 + w3 + w4), sc * (w3 + w4 - w1 - w2), sc * (w2 + w3 - w1 - w4),
                yaw)
    return (c * (w1 + w2 + w3 + w4),
            d * c * (w4 - w2),
            d * c * (w3 - w1),
            yaw)


@kernel
def unmix_kernel(u1: float, u2: float, u3: float, u4: float, thrust_coeff_n_s2: float,
                 arm_length_m: float, torque_coeff_nm_s2: float,
                 x_layout: bool) -> tuple[float, float, float, float]:
    """Squared motor speeds from ``(U1, U2, U3, U4)``: the exact inverse of :func:`mix_kernel`."""
    c, d = thrust_coeff_n_s2, arm_length_m
    thrust = u1 / (4.0 * c)
    yaw = u4 / (4.0 * torque_coeff_nm_s2)
    if x_layout:
        # Every rotor takes a quarter of each torque: R = U2 / 4sc, P = U3 / 4sc.
        arm = 4.0 * _X_OFFSET * d * c
        roll, pitch = u2 / arm, u3 / arm
        return (thrust - roll - pitch + yaw,
                thrust - roll + pitch - yaw,
                thrust + roll + pitch + yaw,
                thrust + roll - pitch - yaw)
    roll = u2 / (2.0 * d * c)
    pitch = u3 / (2.0 * d * c)
    return (thrust - pitch + yaw,
            thrust - roll - yaw,
            thrust + pitch + yaw,
            thrust + roll - yaw)


def is_x_layout(rotor_azimuth_rad: float) -> bool:
    """Tell whether a rotor azimuth is the X layout's (the kernels' ``x_layout`` flag).

    Raises
    ------
    ValueError
        If the azimuth is not one of :data:`LAYOUT_AZIMUTH_RAD`.
    """
    return bool(rotor_azimuth_rad) and _is_x(rotor_azimuth_rad)


def mix(w_sq: Sequence[float], thrust_coeff_n_s2: float, arm_length_m: float,
        torque_coeff_nm_s2: float,
        rotor_azimuth_rad: float = 0.0) -> tuple[float, float, float, float]:
    """Compute inputs ``(U1, U2, U3, U4)`` (N, N*m) from squared motor speeds, plain floats."""
    w1, w2, w3, w4 = (float(w) for w in w_sq)
    return mix_kernel(w1, w2, w3, w4, float(thrust_coeff_n_s2), float(arm_length_m),
                      float(torque_coeff_nm_s2), is_x_layout(rotor_azimuth_rad))


def unmix(inputs: Sequence[float], thrust_coeff_n_s2: float, arm_length_m: float,
          torque_coeff_nm_s2: float,
          rotor_azimuth_rad: float = 0.0) -> tuple[float, float, float, float]:
    """Squared motor speeds from ``(U1, U2, U3, U4)``: the exact inverse of :func:`mix`.

    The result may be negative (an input the rotors cannot produce); limits are applied by
    the caller, so that this stays a linear map.
    """
    u1, u2, u3, u4 = (float(u) for u in inputs)
    return unmix_kernel(u1, u2, u3, u4, float(thrust_coeff_n_s2), float(arm_length_m),
                        float(torque_coeff_nm_s2), is_x_layout(rotor_azimuth_rad))


def rotor_coefficients(vehicle: VehicleParams) -> tuple[float, float, float, float]:
    """``(thrust_coeff_n_s2, arm_length_m, torque_coeff_nm_s2, rotor_azimuth_rad)``.

    The arguments of :func:`mix`, :func:`unmix` and
    :func:`~anfitsmc_ros.core.controllers.allocation.limit_torques`; the last is the layout's
    :data:`LAYOUT_AZIMUTH_RAD`.
    """
    return (vehicle.thrust_coeff_n_s2, vehicle.arm_length_m, vehicle.torque_coeff_nm_s2,
            LAYOUT_AZIMUTH_RAD[vehicle.rotor_layout])


def mixing_matrix(vehicle: VehicleParams) -> np.ndarray:
    """Return the 4x4 matrix ``A`` with ``U = A w^2`` for the vehicle's layout."""
    c, d, k, azimuth = rotor_coefficients(vehicle)
    if _is_x(azimuth):
        sc = _X_OFFSET * d * c
        return np.array([[c, c, c, c],
                         [-sc, -sc, sc, sc],
                         [-sc, sc, sc, -sc],
                         [k, -k, k, -k]])
    return np.array([[c, c, c, c],
                     [0.0, -d * c, 0.0, d * c],
                     [-d * c, 0.0, d * c, 0.0],
                     [k, -k, k, -k]])


def inputs_to_motor_speeds_sq(inputs: Sequence[float], vehicle: VehicleParams) -> np.ndarray:
    """Squared motor speeds (rad^2/s^2, motors 1..4) that produce ``[U1, U2, U3, U4]``.

    Not clipped: a negative entry means the input is outside what the rotors can do; see
    :func:`clip_motor_speeds_sq`.
    """
    return np.array(unmix(inputs, *rotor_coefficients(vehicle)))


def motor_speeds_sq_to_inputs(motor_speeds_sq: Sequence[float],
                              vehicle: VehicleParams) -> np.ndarray:
    """``[U1, U2, U3, U4]`` (N, N*m) produced by squared motor speeds."""
    return np.array(mix(motor_speeds_sq, *rotor_coefficients(vehicle)))


def clip_motor_speeds_sq(motor_speeds_sq: Sequence[float], vehicle: VehicleParams) -> np.ndarray:
    """Squared speeds limited to ``[w_min^2, w_max^2]``, motor by motor."""
    low = vehicle.motor_speed_min_radps ** 2
    high = vehicle.motor_speed_max_radps ** 2
    return np.clip(np.asarray(motor_speeds_sq, dtype=float), low, high)


def hover_motor_speed_radps(vehicle: VehicleParams) -> float:
    """Return the speed at which four equal rotors carry the weight."""
    return math.sqrt(vehicle.mass_kg * vehicle.gravity_mps2 / (4.0 * vehicle.thrust_coeff_n_s2))


def input_limits(vehicle: VehicleParams) -> dict:
    """Return the range of each input the motor speed limits allow, one input at a time.

    Returns
    -------
    dict
        ``thrust_min_n``, ``thrust_max_n`` (all rotors at the lower / upper limit) and
        ``torque_max_nm`` (3,): roll and pitch with one rotor of the pair at the upper limit and
        the other at the lower one ("+"), or with the two rotors on one side at the upper
        limit and the other two at the lower one (X, ``sqrt(2)`` times the "+" figure), yaw
        with one diagonal pair at each limit. Torques are
        symmetric: ``-torque_max_nm <= U2..U4 <= torque_max_nm``. Achieving several at once
        shares the same rotors, so these are bounds, not a guarantee.
    """
    c, d, k, azimuth = rotor_coefficients(vehicle)
    low = vehicle.motor_speed_min_radps ** 2
    high = vehicle.motor_speed_max_radps ** 2
    span = high - low
    tilt = 2.0 * _X_OFFSET * d * c * span if _is_x(azimuth) else d * c * span
    return {
        'thrust_min_n': 4.0 * c * low,
        'thrust_max_n': 4.0 * c * high,
        'torque_max_nm': [tilt, tilt, 2.0 * k * span],
    }
