# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The controller node's parameters: their declaration, and the gains they make.

Apart from the node (``nodes/controller.py``), which translates messages: what the node's
parameters are, with which rules, and how a set of parameter values (with changes applied)
becomes the validated gains of a law (``core.controllers``).
"""
from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import ParameterDescriptor

from anfitsmc_ros.core import envelope
from anfitsmc_ros.core.config import flatten, unflatten
from anfitsmc_ros.core.controllers import (CONTROLLER_TYPES, gain_rules, load_gains,
                                           validate_gains, validate_section)
from anfitsmc_ros.core.types import AXES
from anfitsmc_ros.nodes import declare_vehicle_parameters, float_range, integer_range, \
    plain_value
from anfitsmc_ros.nodes.params import NodeParameters


def declare_controller_parameters(params: NodeParameters) -> list[str]:
    """Declare the controller's parameters (node settings, every law's gains, the vehicle).

    Returns the gains' dotted names. Each gain's descriptor carries its rule
    (``gain_rules``); a flag takes its old spelling (0.0 / 1.0) as one.
    """
    declare = params.declare
    declare('controller_type', CONTROLLER_TYPES[0], ParameterDescriptor(
        description='control law', additional_constraints='one of ' +
        ', '.join(CONTROLLER_TYPES)))
    declare('control_rate_hz', 250.0, ParameterDescriptor(
        description='control rate (Hz); must equal the rate the odometry arrives at, the '
        'integral and adaptive states advance by 1/rate per update', read_only=True,
        floating_point_range=float_range(envelope.CONTROL_RATE_MIN_HZ,
                                         envelope.CONTROL_RATE_MAX_HZ)))
    declare('odom_timeout_s', 0.5, ParameterDescriptor(
        description='longest time (s, steady clock) without valid odometry before the '
        'controller stops commanding', floating_point_range=float_range(0.001, 60.0)))
    declare('odom_future_tolerance_s', 0.5, ParameterDescriptor(
        description='odometry stamped further than this (s) ahead of the node clock (sim '
        'time on use_sim_time), or jumping further ahead of the last one answered than the '
        'steady time since, is rejected', floating_point_range=float_range(0.001, 3600.0)))
    declare('quaternion_norm_tolerance', 1e-3, ParameterDescriptor(
        description='odometry whose quaternion norm differs from 1 by more is rejected (-)',
        floating_point_range=float_range(1e-9, 0.5)))
    declare('internals_subscribers', 0, ParameterDescriptor(
        description='subscribe to odom only once controller/internals has this many '
        'subscribers (fly: 1, the recorder), so a recording holds every step',
        read_only=True, integer_range=integer_range(0, 100)))
    declare('diagnostics_period_s', 1.0, ParameterDescriptor(
        description='period of the /diagnostics status (s, steady clock)', read_only=True,
        floating_point_range=float_range(0.01, 60.0)))
    # Gains: defaults from the package's config/controller.yaml, overridden by the
    # --params-file given; each descriptor carries the rule validate_gains enforces.
    names = []
    for name, value in flatten(load_gains()).items():
        section, _, key = name.partition('.')
        if not key:
            continue        # controller_type, control_rate_hz: declared above
        rule = gain_rules(section).get(key)
        descriptor = ParameterDescriptor(
            description=rule.description if rule else name,
            additional_constraints=rule.text() if rule else '')
        # A flag is a bool parameter; its old spelling (0.0 / 1.0) is taken as one.
        declare(name, value, descriptor,
                (lambda v, rule=rule, name=name: rule.check(name, v))
                if rule is not None and rule.flag else None)
        names.append(name)
    declare_vehicle_parameters(params)
    return names


def gains_from_parameters(node: Any, gain_names: list[str], changes: dict) -> tuple[str, dict]:
    """Return (controller type, nested gains) with ``changes`` (name -> value) applied.

    Validated: the active law's sections, and every section a change touches (a law
    switched to later must not find a gain that was let in broken).
    """
    flat = {name: plain_value(node.get_parameter(name).value) for name in gain_names}
    kind = node.get_parameter('controller_type').value
    for name, value in changes.items():
        if name == 'controller_type':
            kind = value
        elif name in flat:
            flat[name] = plain_value(value)
    gains = unflatten(flat)
    validate_gains(kind, gains)
    for section in sorted({name.partition('.')[0] for name in changes if '.' in name}):
        validate_section(section, gains[section])
    return kind, gains


def restart_text(restart: dict[str, tuple[int, ...]]) -> str:
    """``k_hat restarted on z, yaw``: what a gain change restarted, for the log."""
    return '; '.join(f'{state} restarted on ' + ', '.join(AXES[i] for i in channels)
                     if channels else f'{state} restarted' for state, channels in restart.items())
