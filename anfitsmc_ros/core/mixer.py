"""The paper's "+" rotor mixing and the input limits it implies.

See docs/CONTROL_LAW.md#rotor-mixing-and-input-limits.

Motors: 1 front (+x), 2 right (-y), 3 back (-x), 4 left (+y), FLU body frame; ``c`` the thrust
coefficient (N*s^2), ``d`` the arm length (m), ``k`` the rotor drag-torque coefficient
(N*m*s^2, the paper's kp; :class:`~anfitsmc_ros.core.vehicle.VehicleParams`)::

    U1 = c  (w1^2 + w2^2 + w3^2 + w4^2)
    U2 = d c (w4^2 - w2^2)
    U3 = d c (w3^2 - w1^2)
    U4 = k  (w1^2 - w2^2 + w3^2 - w4^2)

The scalar helpers (``mix``/``unmix``) work on plain floats: the plant calls them at every RK4
stage, where numpy's per-call overhead on 4-vectors would dominate.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from anfitsmc_ros.core.vehicle import VehicleParams


def mix(w_sq: Sequence[float], thrust_coeff_n_s2: float, arm_length_m: float,
        torque_coeff_nm_s2: float) -> tuple[float, float, float, float]:
    """Inputs ``(U1, U2, U3, U4)`` (N, N*m) from squared motor speeds, plain floats."""
    c, d = thrust_coeff_n_s2, arm_length_m
    w1, w2, w3, w4 = w_sq
    return (c * (w1 + w2 + w3 + w4),
            d * c * (w4 - w2),
            d * c * (w3 - w1),
            torque_coeff_nm_s2 * (w1 - w2 + w3 - w4))


def unmix(inputs: Sequence[float], thrust_coeff_n_s2: float, arm_length_m: float,
          torque_coeff_nm_s2: float) -> tuple[float, float, float, float]:
    """Squared motor speeds from ``(U1, U2, U3, U4)``: the exact inverse of :func:`mix`.

    The result may be negative (an input the rotors cannot produce); limits are applied by
    the caller, so that this stays a linear map.
    """
    c, d = thrust_coeff_n_s2, arm_length_m
    u1, u2, u3, u4 = inputs
    thrust = u1 / (4.0 * c)
    roll = u2 / (2.0 * d * c)
    pitch = u3 / (2.0 * d * c)
    yaw = u4 / (4.0 * torque_coeff_nm_s2)
    return (thrust - pitch + yaw,
            thrust - roll - yaw,
            thrust + pitch + yaw,
            thrust + roll - yaw)


def rotor_coefficients(vehicle: VehicleParams) -> tuple[float, float, float]:
    """``(thrust_coeff_n_s2, arm_length_m, torque_coeff_nm_s2)``: the arguments of :func:`mix`."""
    return vehicle.thrust_coeff_n_s2, vehicle.arm_length_m, vehicle.torque_coeff_nm_s2


def mixing_matrix(vehicle: VehicleParams) -> np.ndarray:
    """The 4x4 matrix ``A`` with ``U = A w^2``."""
    c, d, k = rotor_coefficients(vehicle)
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
    """The speed at which four equal rotors carry the weight."""
    return math.sqrt(vehicle.mass_kg * vehicle.gravity_mps2 / (4.0 * vehicle.thrust_coeff_n_s2))


def input_limits(vehicle: VehicleParams) -> dict:
    """The range of each input the motor speed limits allow, one input at a time.

    Returns
    -------
    dict
        ``thrust_min_n``, ``thrust_max_n`` (all rotors at the lower / upper limit) and
        ``torque_max_nm`` (3,): roll and pitch with one rotor of the pair at the upper limit and
        the other at the lower one, yaw with one diagonal pair at each limit. Torques are
        symmetric: ``-torque_max_nm <= U2..U4 <= torque_max_nm``. Achieving several at once
        shares the same rotors, so these are bounds, not a guarantee.
    """
    c, d, k = rotor_coefficients(vehicle)
    low = vehicle.motor_speed_min_radps ** 2
    high = vehicle.motor_speed_max_radps ** 2
    span = high - low
    return {
        'thrust_min_n': 4.0 * c * low,
        'thrust_max_n': 4.0 * c * high,
        'torque_max_nm': [d * c * span, d * c * span, 2.0 * k * span],
    }
