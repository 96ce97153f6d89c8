"""From virtual accelerations to collective thrust and desired roll/pitch (CONTROL.md §5).

Plain floats and ``math``: this runs once per control update. The thrust and torque limits come
from :func:`anfitsmc_ros.core.mixer.input_limits` (the motor speed limits).
"""
from __future__ import annotations

import math


def allocate(ux: float, uy: float, uz: float, yaw_rad: float, mass_kg: float,
             gravity_mps2: float, thrust_min_n: float, thrust_max_n: float,
             tilt_max_rad: float, vertical_floor_mps2: float
             ) -> tuple[float, float, float, bool, bool]:
    """Collective thrust and desired roll/pitch that realise ``(ux, uy, uz)`` (uz without g).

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
    tilt_saturated = False
    if roll_rad > tilt_max_rad:
        roll_rad, tilt_saturated = tilt_max_rad, True
    elif roll_rad < -tilt_max_rad:
        roll_rad, tilt_saturated = -tilt_max_rad, True
    if pitch_rad > tilt_max_rad:
        pitch_rad, tilt_saturated = tilt_max_rad, True
    elif pitch_rad < -tilt_max_rad:
        pitch_rad, tilt_saturated = -tilt_max_rad, True
    if tilt_saturated:
        # Vertical priority: with the tilt clamped, the full |m u| would turn the horizontal
        # demand it cannot meet into climb; thrust for the vertical demand instead.
        thrust_n = mass_kg * vertical / (math.cos(roll_rad) * math.cos(pitch_rad))
    else:
        thrust_n = mass_kg * norm
    if thrust_n > thrust_max_n:
        thrust_n = thrust_max_n
        thrust_saturated = True
    elif thrust_n < thrust_min_n:
        thrust_n = thrust_min_n
        thrust_saturated = True
    return thrust_n, roll_rad, pitch_rad, thrust_saturated, tilt_saturated
