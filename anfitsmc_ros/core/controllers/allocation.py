# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""From virtual accelerations to collective thrust and desired roll/pitch (docs/CONTROL_LAW.md).

Compiled kernels of plain floats (core.jit): the controller's kernel calls them, and so does
Python (the simulated autopilot's loops) with the same numbers. The thrust and torque limits come
from :func:`anfitsmc_ros.core.mixer.input_limits` (the motor speed limits).
"""
from __future__ import annotations

import math

from anfitsmc_ros.core.jit import kernel


@kernel
def allocate(u_mps2: tuple[float, float, float], yaw_rad: float, mass_kg: float,
             gravity_mps2: float, thrust_range_n: tuple[float, float], tilt_max_rad: float,
             vertical_floor_mps2: float) -> tuple[float, float, float, bool, bool]:
    """Compute collective thrust and desired roll/pitch realising ``u = (ux, uy, uz)`` (without g).

    ``U1 = m sqrt(ux^2 + uy^2 + (uz + g)^2)`` clamped to the thrust limits,
    ``roll = asin(m (ux s_psi - uy c_psi) / |m u|)``, ``pitch = atan2(ux c_psi + uy s_psi,
    uz + g)``, each clamped to ``±tilt_max``; ``uz + g`` is floored so the vehicle never
    commands inverted flight. The angles come from the unclamped force direction, so a thrust
    clamp shortens the force without turning it. While the tilt is clamped, U1 is instead the
    thrust whose vertical component meets ``m (uz + g)`` (vertical priority): the full ``m |u|``
    would turn the horizontal demand the tilt cannot meet into climb.

    Returns
    -------
    tuple
        ``(thrust_n, roll_rad, pitch_rad, thrust_saturated, tilt_saturated)``; the floor on
        ``uz + g`` counts as a thrust saturation.
    """
    ux, uy, uz = u_mps2
    thrust_min_n, thrust_max_n = thrust_range_n
    vertical = uz + gravity_mps2
    thrust_saturated = False
    if vertical < vertical_floor_mps2:
        vertical = vertical_floor_mps2
        thrust_saturated = True
    norm = math.sqrt(ux * ux + uy * uy + vertical * vertical)
    s_psi = math.sin(yaw_rad)
    c_psi = math.cos(yaw_rad)
    ratio = (ux * s_psi - uy * c_psi) / norm      # |ratio| <= 1 up to rounding
    roll_rad = math.asin(1.0 if ratio > 1.0 else (-1.0 if ratio < -1.0 else ratio))
    pitch_rad = math.atan2(ux * c_psi + uy * s_psi, vertical)
    roll_rad, roll_clamped = _clamp(roll_rad, -tilt_max_rad, tilt_max_rad)
    pitch_rad, pitch_clamped = _clamp(pitch_rad, -tilt_max_rad, tilt_max_rad)
    tilt_saturated = roll_clamped or pitch_clamped
    if tilt_saturated:
        # Vertical priority: with the tilt clamped, the full |m u| would turn the horizontal
        # demand it cannot meet into climb; thrust for the vertical demand instead.
        thrust_n = mass_kg * vertical / (math.cos(roll_rad) * math.cos(pitch_rad))
    else:
        thrust_n = mass_kg * norm
    thrust_n, thrust_clamped = _clamp(thrust_n, thrust_min_n, thrust_max_n)
    return thrust_n, roll_rad, pitch_rad, thrust_saturated or thrust_clamped, tilt_saturated


@kernel
def _clamp(value: float, low: float, high: float) -> tuple[float, bool]:
    """``value`` within ``[low, high]`` (``high`` wins if they cross) and whether it was moved."""
    if value > high:
        return high, True
    if value < low:
        return low, True
    return value, False


@kernel
def limit_torques(thrust_n: float, torques_nm: tuple[float, float, float],
                  rotor: tuple[float, float, float, float],
                  speed_sq_range: tuple[float, float]
                  ) -> tuple[float, float, float, bool, bool, bool]:
    """Torques clamped to what the four rotors can add to ``thrust_n`` within their speed limits.

    ``torques_nm`` are the demanded roll, pitch and yaw torques; ``rotor`` the constants of
    ``core.mixer.rotor_coefficients`` (``c`` thrust coefficient, ``d`` arm length, ``k`` rotor
    drag-torque coefficient, the layout's rotor azimuth); ``speed_sq_range`` the squared motor
    speed limits ``(w2_min, w2_max)``. With
    ``T = U1/4c`` and ``Y = U4/4k`` the squared speeds are ``T + a_i + Y`` on motors 1, 3 and
    ``T + a_i - Y`` on motors 2, 4, where ``a_i`` is the roll/pitch share of motor i:

    * "+": ``a = (-P, -R, P, R)``, ``R = U2/2dc``, ``P = U3/2dc``. Roll and pitch use
      separate motor pairs, so each is clamped on its own to ``|R|, |P| <= room``,
      ``room = min(T - w2_min, w2_max - T)``.
    * X: ``a = (-R-P, -R+P, R+P, R-P)``, ``R = U2/4sc``, ``P = U3/4sc``, ``s = d/sqrt(2)``.
      Every rotor carries both, so ``|R| + |P| <= room``; beyond it both are scaled by one
      factor, which keeps the direction of the tilt torque (and flags both saturated).

    Yaw gets what is left on every motor, ``Y <= min(w2_max - T - A, T - B - w2_min)`` and
    ``Y >= max(w2_min - T + A, T + B - w2_max)`` with ``A = max(|a_1|, |a_3|)``,
    ``B = max(|a_2|, |a_4|)``, so the thrust is never traded for attitude and yaw (the weakest
    axis) gives way first.

    Returns
    -------
    tuple
        ``(roll_nm, pitch_nm, yaw_nm, roll_saturated, pitch_saturated, yaw_saturated)``.
    """
    roll_nm, pitch_nm, yaw_nm = torques_nm
    thrust_coeff_n_s2, arm_length_m, torque_coeff_nm_s2, rotor_azimuth_rad = rotor
    w2_min, w2_max = speed_sq_range
    c = thrust_coeff_n_s2
    t = thrust_n / (4.0 * c)
    x_frame = rotor_azimuth_rad != 0.0
    arm = (4.0 * math.sqrt(0.5) if x_frame else 2.0) * arm_length_m * c
    r = roll_nm / arm
    p = pitch_nm / arm
    y = yaw_nm / (4.0 * torque_coeff_nm_s2)
    room = min(t - w2_min, w2_max - t)
    room = room if room > 0.0 else 0.0
    if x_frame:
        tilt = abs(r) + abs(p)
        roll_sat = pitch_sat = tilt > room
        if roll_sat:
            factor = room / tilt
            r, p = r * factor, p * factor
        a_odd, a_even = abs(r + p), abs(r - p)
    else:
        r, roll_sat = _clamp(r, -room, room)
        p, pitch_sat = _clamp(p, -room, room)
        a_odd = p if p >= 0.0 else -p
        a_even = r if r >= 0.0 else -r
    y_max = min(w2_max - t - a_odd, t - a_even - w2_min)
    y_min = max(w2_min - t + a_odd, t + a_even - w2_max)
    y, yaw_sat = _clamp(y, y_min, y_max)
    return r * arm, p * arm, y * 4.0 * torque_coeff_nm_s2, roll_sat, pitch_sat, yaw_sat
