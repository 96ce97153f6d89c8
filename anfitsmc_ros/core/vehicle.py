# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The vehicle parameters (Table 1 and the rotor constants) from ``config/vehicle.yaml``.

The file is a ROS 2 parameter file (``/**: ros__parameters: vehicle: {...}``) so that the
controller and plant nodes read the very file the batch simulator reads. Its keys, the ROS
parameters ``vehicle.<name>`` and the fields of :class:`VehicleParams` are the same names.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from anfitsmc_ros.core.config import (ConfigError, config_dir, get_number, get_vector,
                                      load_param_file)
from anfitsmc_ros.core.envelope import VEHICLE_MAXIMA


def _checked(length: int | None = None, **bounds: Any) -> Any:
    """Make a dataclass field whose metadata says how :meth:`VehicleParams.from_mapping` checks it.

    ``length`` is None for a scalar, the number of entries for a vector; ``bounds`` are the
    keyword arguments of :func:`~anfitsmc_ros.core.config.get_number`.
    """
    return field(metadata={'length': length, 'bounds': bounds})


#: The rotor layouts (``VehicleParams.rotor_layout``): "+" (rotor 1 on body +x, the paper's)
#: and X (rotor 1 front-right, 45 degrees off body +x); see ``core.mixer``.
ROTOR_LAYOUTS = ('plus', 'x')


Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class VehicleParams:
    """The quadcopter's physical parameters: the paper's Table 1 plus the rotor constants.

    Build it with :func:`load_vehicle` or :meth:`from_mapping`, which validate every value;
    make a modified copy (a mass error, no drag) with :func:`dataclasses.replace`, which does
    not validate.

    Attributes
    ----------
    mass_kg : float
        Mass m (kg), > 0.
    gravity_mps2 : float
        Gravitational acceleration g (m/s^2), > 0.
    thrust_coeff_n_s2 : float
        Rotor thrust coefficient c (N*s^2): one rotor's thrust is ``c * omega^2``, > 0.
    arm_length_m : float
        Distance d from a rotor to the centre, "+" frame (m), > 0.
    torque_coeff_nm_s2 : float
        Rotor drag-torque coefficient (N*m*s^2): one rotor's reaction torque about body z is
        ``torque_coeff_nm_s2 * omega^2`` (the paper's kp), > 0.
    motor_speed_min_radps, motor_speed_max_radps : float
        Motor speed limits (rad/s), ``0 <= min < max``; at ``max`` the four rotors lift more
        than the weight.
    inertia_kgm2 : tuple of 3 float
        Principal moments of inertia Ixx, Iyy, Izz (kg*m^2), each > 0.
    drag_linear_n_s_per_m : tuple of 3 float
        Translational drag kx, ky, kz on world velocity (N*s/m), each >= 0.
    drag_angular_nm_s_per_rad : tuple of 3 float
        Rotational damping k1, k2, k3 about body axes (N*m*s/rad), each >= 0.
    rotor_layout : str
        ``'plus'`` (default, the paper's) or ``'x'`` (:data:`ROTOR_LAYOUTS`): where the rotors
        sit, hence the mixer, the allocation and the torque limits (``core.mixer``).
    """

    # Upper bounds: the physical envelope (core.envelope.VEHICLE_MAXIMA, with the reasons).
    mass_kg: float = _checked(positive=True, maximum=VEHICLE_MAXIMA['mass_kg'])
    gravity_mps2: float = _checked(positive=True, maximum=VEHICLE_MAXIMA['gravity_mps2'])
    thrust_coeff_n_s2: float = _checked(positive=True,
                                        maximum=VEHICLE_MAXIMA['thrust_coeff_n_s2'])
    arm_length_m: float = _checked(positive=True, maximum=VEHICLE_MAXIMA['arm_length_m'])
    torque_coeff_nm_s2: float = _checked(positive=True,
                                         maximum=VEHICLE_MAXIMA['torque_coeff_nm_s2'])
    motor_speed_min_radps: float = _checked(minimum=0.0,
                                            maximum=VEHICLE_MAXIMA['motor_speed_min_radps'])
    motor_speed_max_radps: float = _checked(positive=True,
                                            maximum=VEHICLE_MAXIMA['motor_speed_max_radps'])
    inertia_kgm2: Vector3 = _checked(3, positive=True, maximum=VEHICLE_MAXIMA['inertia_kgm2'])
    drag_linear_n_s_per_m: Vector3 = _checked(
        3, minimum=0.0, maximum=VEHICLE_MAXIMA['drag_linear_n_s_per_m'])
    drag_angular_nm_s_per_rad: Vector3 = _checked(
        3, minimum=0.0, maximum=VEHICLE_MAXIMA['drag_angular_nm_s_per_rad'])
    rotor_layout: str = field(default='plus', metadata={'length': None, 'bounds': None,
                                                        'choices': ROTOR_LAYOUTS})

    @classmethod
    def from_mapping(cls, section: Mapping[str, Any],
                     source: str | Path = '<vehicle>') -> VehicleParams:
        """Validate a mapping of field names to values and build the parameters from it.

        Parameters
        ----------
        section : mapping
            The ``vehicle`` mapping of a parameter file (or of the ``vehicle.*`` parameters):
            field name -> number, or list of 3 numbers for the vectors; ``rotor_layout`` a
            name of :data:`ROTOR_LAYOUTS`, ``'plus'`` when absent.
        source : str or Path
            Where the mapping came from, named in errors (a file, ``parameter vehicle``).

        Returns
        -------
        VehicleParams
            Floats, and tuples of floats for the vectors.

        Raises
        ------
        ConfigError
            Naming the source and the key (``vehicle.mass_kg``) of any missing, unknown or
            invalid value; an unknown key's message lists the expected ones.
        """
        # Keys as text: YAML keys may be numbers or null, which do not sort with strings.
        unknown = sorted(str(k) for k in set(section) - set(VEHICLE_KEYS))
        if unknown:
            raise ConfigError(source, f'vehicle.{unknown[0]}',
                              f'unknown key (expected one of {", ".join(VEHICLE_KEYS)})')
        prefixed = {f'vehicle.{key}': value for key, value in section.items()}
        values: dict[str, Any] = {}
        for spec in dataclasses.fields(cls):
            key, length = f'vehicle.{spec.name}', spec.metadata['length']
            bounds, choices = spec.metadata['bounds'], spec.metadata.get('choices')
            if choices is not None:
                values[spec.name] = _choice(section.get(spec.name, spec.default), key, choices,
                                            source)
                continue
            values[spec.name] = (get_number(prefixed, key, source, **bounds) if length is None
                                 else tuple(get_vector(prefixed, key, source, length, **bounds)))
        vehicle = cls(**values)
        if vehicle.motor_speed_max_radps <= vehicle.motor_speed_min_radps:
            raise ConfigError(source, 'vehicle.motor_speed_max_radps',
                              'must be > vehicle.motor_speed_min_radps')
        weight_n = vehicle.mass_kg * vehicle.gravity_mps2
        max_thrust_n = 4.0 * vehicle.thrust_coeff_n_s2 * vehicle.motor_speed_max_radps ** 2
        if max_thrust_n <= weight_n:
            raise ConfigError(source, 'vehicle.motor_speed_max_radps',
                              f'the rotors give at most {max_thrust_n:.2f} N, not more than the '
                              f'weight {weight_n:.2f} N: the vehicle cannot hover')
        return vehicle

    def to_mapping(self) -> dict[str, float | list[float] | str]:
        """Return the parameters as a parameter file holds them (inverse of :meth:`from_mapping`).

        Returns
        -------
        dict
            Field name -> float, list of floats for the vectors (YAML and ROS parameters
            take lists), the layout name.
        """
        return {key: list(value) if isinstance(value, tuple) else value
                for key, value in ((spec.name, getattr(self, spec.name))
                                   for spec in dataclasses.fields(self))}


def _choice(value: Any, key: str, choices: tuple[str, ...], source: str | Path) -> str:
    """``value`` if it is one of ``choices``, else a ConfigError naming ``key``."""
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(source, key, f'must be one of {", ".join(choices)}, got {value!r}')
    return value


#: The keys of the ``vehicle`` mapping: the fields of :class:`VehicleParams`, in order.
VEHICLE_KEYS = tuple(spec.name for spec in dataclasses.fields(VehicleParams))
#: The scalar and the 3-vector numeric fields (the vectors scale element-wise); the rotor
#: layout is a name, neither.
SCALAR_KEYS = tuple(spec.name for spec in dataclasses.fields(VehicleParams)
                    if spec.metadata['length'] is None and 'choices' not in spec.metadata)
VECTOR_KEYS = tuple(spec.name for spec in dataclasses.fields(VehicleParams)
                    if spec.metadata['length'] is not None)


def default_vehicle_path() -> Path:
    """``config/vehicle.yaml`` of the package."""
    return config_dir() / 'vehicle.yaml'


def load_vehicle(path: str | Path | None = None) -> VehicleParams:
    """Read and validate the vehicle parameters.

    Parameters
    ----------
    path : str or Path, optional
        A ROS 2 parameter file with a ``vehicle`` mapping; default ``config/vehicle.yaml``.

    Returns
    -------
    VehicleParams
        The validated parameters (:meth:`VehicleParams.from_mapping`).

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
    return VehicleParams.from_mapping(section, path)


def scaled_vehicle(vehicle: VehicleParams, scale: Mapping[str, Any],
                   source: str | Path = '<vehicle>') -> VehicleParams:
    """Return a copy of ``vehicle`` with parameters multiplied by ``scale`` (vectors element-wise).

    Parameters
    ----------
    vehicle : VehicleParams
        The nominal parameters.
    scale : mapping
        Factors by field name: a number for a scalar, a list of 3 for a vector.
    source : str or Path
        Named in the error if the scaled vehicle is invalid.

    Raises
    ------
    ConfigError
        If the scaled vehicle breaks a rule of :meth:`VehicleParams.from_mapping` (e.g. it
        cannot hover).
    """
    scaled = vehicle.to_mapping()
    for key, factor in scale.items():
        if key in VECTOR_KEYS:
            scaled[key] = [v * f for v, f in zip(scaled[key], factor)]
        else:
            scaled[key] = scaled[key] * factor
    return VehicleParams.from_mapping(scaled, source)
