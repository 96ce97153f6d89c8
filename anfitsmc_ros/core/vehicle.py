"""The vehicle parameters (Table 1 and the rotor constants) from ``config/vehicle.yaml``.

The file is a ROS 2 parameter file (``/**: ros__parameters: vehicle: {...}``) so that the
controller and plant nodes read the very file the batch simulator reads.
"""
from __future__ import annotations

from pathlib import Path

from anfitsmc_ros.core.config import (ConfigError, config_dir, get_number, get_vector,
                                      load_param_file)

#: Keys of the vehicle mapping, each with its validation (units in the names or the YAML).
_SCALARS = {
    'mass_kg': {'positive': True},
    'gravity_mps2': {'positive': True},
    'thrust_coeff': {'positive': True},          # c (N*s^2)
    'arm_length_m': {'positive': True},          # d (m)
    'torque_coeff': {'positive': True},          # kp (N*m*s^2)
    'motor_speed_min_radps': {'minimum': 0.0},
    'motor_speed_max_radps': {'positive': True},
}
_VECTORS = {
    'inertia_kgm2': {'positive': True},          # Ixx, Iyy, Izz
    'drag_linear': {'minimum': 0.0},             # kx, ky, kz (N*s/m)
    'drag_angular': {'minimum': 0.0},            # k1, k2, k3 (N*m*s/rad)
}
SCALAR_KEYS = tuple(_SCALARS)
VECTOR_KEYS = tuple(_VECTORS)
VEHICLE_KEYS = SCALAR_KEYS + VECTOR_KEYS


def default_vehicle_path() -> Path:
    """``config/vehicle.yaml`` of the package."""
    return config_dir() / 'vehicle.yaml'


def load_vehicle(path: str | Path | None = None) -> dict:
    """Read and validate the vehicle parameters.

    Parameters
    ----------
    path : str or Path, optional
        A ROS 2 parameter file with a ``vehicle`` mapping; default ``config/vehicle.yaml``.

    Returns
    -------
    dict
        ``mass_kg, inertia_kgm2[3], drag_linear[3], drag_angular[3], gravity_mps2,
        thrust_coeff, arm_length_m, torque_coeff, motor_speed_min_radps,
        motor_speed_max_radps`` as floats and lists of floats.

    Raises
    ------
    ConfigError
        Naming the file and the key (``vehicle.mass_kg``) of any missing, unknown or
        invalid value.
    """
    path = Path(path) if path is not None else default_vehicle_path()
    params = load_param_file(path, 'vehicle')
    section = params.get('vehicle')
    if not isinstance(section, dict):
        raise ConfigError(path, 'vehicle', 'must be a mapping of vehicle parameters')
    return validate_vehicle(section, path)


def validate_vehicle(section: dict, source: str | Path = '<vehicle>') -> dict:
    """Check a vehicle mapping (as :func:`load_vehicle` returns) and return a clean copy."""
    unknown = sorted(set(section) - set(VEHICLE_KEYS))
    if unknown:
        raise ConfigError(source, f'vehicle.{unknown[0]}',
                          f'unknown key (expected one of {", ".join(VEHICLE_KEYS)})')
    prefixed = {f'vehicle.{key}': value for key, value in section.items()}
    vehicle: dict = {}
    for key, bounds in _SCALARS.items():
        vehicle[key] = get_number(prefixed, f'vehicle.{key}', source, **bounds)
    for key, bounds in _VECTORS.items():
        vehicle[key] = get_vector(prefixed, f'vehicle.{key}', source, 3, **bounds)
    if vehicle['motor_speed_max_radps'] <= vehicle['motor_speed_min_radps']:
        raise ConfigError(source, 'vehicle.motor_speed_max_radps',
                          'must be > vehicle.motor_speed_min_radps')
    weight_n = vehicle['mass_kg'] * vehicle['gravity_mps2']
    max_thrust_n = 4.0 * vehicle['thrust_coeff'] * vehicle['motor_speed_max_radps'] ** 2
    if max_thrust_n <= weight_n:
        raise ConfigError(source, 'vehicle.motor_speed_max_radps',
                          f'the rotors give at most {max_thrust_n:.2f} N, not more than the '
                          f'weight {weight_n:.2f} N: the vehicle cannot hover')
    return vehicle


def scaled_vehicle(vehicle: dict, scale: dict, source: str | Path = '<vehicle>') -> dict:
    """A copy of ``vehicle`` with parameters multiplied by ``scale`` (vectors element-wise).

    Parameters
    ----------
    vehicle : dict
        Vehicle parameters as :func:`load_vehicle` returns them.
    scale : dict
        Factors by parameter name: a number for a scalar, a list of 3 for a vector.
    source : str or Path
        Named in the error if the scaled vehicle is invalid.

    Raises
    ------
    ConfigError
        If the scaled vehicle breaks a rule of :func:`validate_vehicle` (e.g. cannot hover).
    """
    scaled = {key: (list(value) if isinstance(value, list) else value)
              for key, value in vehicle.items()}
    for key, factor in scale.items():
        if key in _VECTORS:
            scaled[key] = [v * f for v, f in zip(vehicle[key], factor)]
        else:
            scaled[key] = vehicle[key] * factor
    return validate_vehicle(scaled, source)
