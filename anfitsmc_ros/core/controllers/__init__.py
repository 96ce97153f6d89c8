# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The controllers behind one small interface (``types.Controller``).

``make_controller(name, vehicle, gains, dt_s)`` builds one of the registered laws
(:mod:`registry`; :data:`CONTROLLER_TYPES` lists them); the gains are the nested
``ros__parameters`` of the ``controller`` node (``config/controller.yaml``, read by
:func:`load_gains`). :func:`gain_rules` gives each parameter's description and rule; the ROS node
turns them into ParameterDescriptors and refuses what :func:`validate_gains` refuses.
"""
from __future__ import annotations

from anfitsmc_ros.core.controllers import registry
from anfitsmc_ros.core.controllers.base import ControllerBase, InputRefused
from anfitsmc_ros.core.controllers.gains import (ALLOCATION, GainError, GainRule,
                                                 default_gains_path, gain_rules, load_gains,
                                                 restarted_states, validate_gains,
                                                 validate_section)
from anfitsmc_ros.core.vehicle import VehicleParams

__all__ = ['ALLOCATION', 'CONTROLLER_TYPES', 'ControllerBase', 'GainError', 'GainRule',
           'InputRefused', 'default_gains_path', 'gain_rules', 'load_gains', 'make_controller',
           'restarted_states', 'validate_gains', 'validate_section']


def __getattr__(name: str):
    # The laws registered now, in report order (registry.names()).
    if name == 'CONTROLLER_TYPES':
        return registry.names()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def make_controller(name: str, vehicle: VehicleParams, gains: dict | None,
                    dt_s: float) -> ControllerBase:
    """Build a controller of type ``name`` for ``vehicle`` running every ``dt_s`` seconds.

    Parameters
    ----------
    name
        A registered law (:data:`CONTROLLER_TYPES`).
    vehicle
        The vehicle parameters (``core.vehicle.load_vehicle()``).
    gains
        The controller node's nested parameters; ``None`` reads ``config/controller.yaml``.
    dt_s
        Control period (s).

    Raises
    ------
    GainError
        For an unknown ``name`` or an invalid gain (the parameter and the rule are named).
    """
    law = registry.get(name)
    return ControllerBase(law, vehicle, load_gains() if gains is None else gains, dt_s)
