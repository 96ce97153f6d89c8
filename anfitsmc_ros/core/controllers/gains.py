# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Controller gains: the one place their rules live, their validation and loading.

Each law declares its own section's rules (``registry.Law.gains``); the shared ``allocation``
section's are here. The ROS node builds its ParameterDescriptors from :func:`gain_rules` and
refuses a ``ros2 param set`` with :func:`validate_gains`, so the node and the core refuse the
same values.
Per-axis gains are lists of six in the order of ``types.AXES`` (x, y, z, roll, pitch, yaw).
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from anfitsmc_ros.core import envelope
from anfitsmc_ros.core.config import ConfigError, config_dir, get_number, load_param_file
from anfitsmc_ros.core.controllers import registry
from anfitsmc_ros.core.controllers.rules import PREDICTION, POSITIVE, GainError, GainRule, \
    N_AXES, flag, scalar

__all__ = ['ALLOCATION', 'GainError', 'GainRule', 'default_gains_path',
           'gain_rules', 'load_gains', 'restarted_states', 'restarts_table', 'validate_gains',
           'validate_section']

#: The section shared by every law (allocation, command filter, limits).
ALLOCATION = 'allocation'
#: Node name whose ``ros__parameters`` hold the gains in ``config/controller.yaml``.
NODE_NAME = 'controller'

#: Longest odometry latency a controller predicts over (s): beyond 0.1 s a model-based
#: prediction of a multirotor with unmodelled faults is a guess, not a compensation.
MAX_PREDICTION_S = 0.1

_ALLOCATION_RULES: dict[str, GainRule] = {
    'tilt_max_deg': scalar('tilt_max_deg', 'largest commanded |roll|, |pitch| (deg)',
                           lower=0.0, upper=90.0),
    'vertical_accel_floor_mps2': scalar(
        'vertical_accel_floor_mps2', 'floor of u_z + g: never command inverted flight '
        '(m/s^2)', **POSITIVE),
    'filter_natural_frequency_radps': scalar(
        'filter_natural_frequency_radps', 'natural frequency of the roll/pitch command '
        'filter (rad/s)', **POSITIVE),
    'filter_damping': scalar('filter_damping', 'damping ratio of the roll/pitch command '
                             'filter (-)', **POSITIVE),
    'anti_windup_per_channel': flag(
        'anti_windup_per_channel', 'anti-windup: false holds the x, y, z integrals together '
        'on a thrust or tilt clamp (the paper), true holds x, y on either and z on the thrust '
        'only', default=False),
    'odometry_delay_s': scalar(
        'odometry_delay_s', "the odometry's known latency: each update first predicts "
        'the state this far forward with the commands sent meanwhile (s; 0 = none)',
        lower=0.0, upper=MAX_PREDICTION_S, lower_closed=True, upper_closed=True,
        default=0.0, restarts=(PREDICTION,)),
    'motor_time_constant_s': scalar(
        'motor_time_constant_s', 'first-order time constant the prediction believes the '
        'motors follow their commands with (s; 0 = at once; used with odometry_delay_s)',
        lower=0.0, upper=0.1, lower_closed=True, upper_closed=True, default=0.0,
        restarts=(PREDICTION,)),
    'heading_lead_s': scalar(
        'heading_lead_s', 'the tilt is commanded for the heading the vehicle will have '
        'this long ahead at its present yaw rate, psi + tau dpsi/dt: the attitude loop '
        'realises a tilt that late, and a spinning vehicle (yaw given up to a stuck motor) '
        'turns meanwhile (s; 0 = the present heading, the paper)',
        lower=0.0, upper=0.1, lower_closed=True, upper_closed=True, default=0.0),
    'fault_tolerance': flag(
        'fault_tolerance', 'the rotor fault observer and re-allocation (docs/FAULTS.md): a '
        'rotor found faulty gets its command scaled by the inverse of its estimated '
        'effectiveness; false flies every input as the law gives it (the paper)',
        default=False),
    'fault_three_rotor_flight': flag(
        'fault_three_rotor_flight', 'a rotor found lost makes the vehicle give up yaw and '
        'spin on the three rotors left, its thrust direction flown by an LQR about the '
        'relaxed hover (docs/FAULTS.md); false scales a lost rotor like a degraded one',
        default=True),
    'fault_degraded_loss': scalar(
        'fault_degraded_loss', 'share of its command a rotor must miss (or exceed) for '
        '20 ms before it is declared faulty (-)', lower=0.0, upper=1.0,
        default=0.2),
    'fault_lost_effectiveness': scalar(
        'fault_lost_effectiveness', 'effectiveness below which a faulty rotor is declared '
        'lost: flown around on the three others (fault_three_rotor_flight) instead of '
        'scaled (-)', lower=0.0,
        upper=1.0, default=0.4),
    'fault_spin_rate_radps': scalar(
        'fault_spin_rate_radps', 'yaw rate of the relaxed hover the three-rotor flight '
        'holds (rad/s; at 25 the vehicle of config/vehicle.yaml tilts its spin axis 36 '
        'degrees from body z and asks 80 % of its top thrust of the opposite rotor)',
        lower=25.0,
        upper=100.0, lower_closed=True, upper_closed=True, default=30.0),
}


def __getattr__(name: str):
    # The laws registered now (a law registered later is listed too), in report order.
    if name == 'CONTROLLER_TYPES':
        return registry.names()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def gain_rules(name: str) -> dict[str, GainRule]:
    """Return section ``name``'s rules by parameter (a controller type or ``'allocation'``)."""
    if name == ALLOCATION:
        return dict(_ALLOCATION_RULES)
    if name not in registry.names():
        raise GainError(f'unknown controller {name!r}: expected one of '
                        f'{", ".join(registry.names())} (or {ALLOCATION!r})')
    return dict(registry.get(name).gains)


def validate_section(section: str, values: Any) -> dict:
    """One section's gains as floats (lists for per-axis gains); GainError when any is invalid.

    An optional parameter (``GainRule.default``) absent from ``values`` gets its default.
    """
    rules = gain_rules(section)
    if not isinstance(values, dict):
        raise GainError(f'{section}: must be a mapping of gains, got {values!r}')
    unknown = sorted(set(values) - set(rules))
    if unknown:
        raise GainError(f'{section}.{unknown[0]}: unknown gain (known: {", ".join(rules)})')
    missing = [key for key, rule in rules.items() if key not in values and rule.default is None]
    if missing:
        raise GainError(f'{section}.{missing[0]}: missing ({rules[missing[0]].description})')
    checked = {key: rule.check(f'{section}.{key}', values[key]) if key in values
               else rule.default_value() for key, rule in rules.items()}
    order_rules = () if section == ALLOCATION else registry.get(section).order_rules
    for small, large, text in order_rules:
        strict = '<=' not in text
        for i, (a, b) in enumerate(zip(checked[small], checked[large])):
            if a > b or (strict and a == b):
                raise GainError(f'{section}.{small}[{i}] = {a:g} and {section}.{large}[{i}] = '
                                f'{b:g} break the rule {text}')
    return checked


def validate_gains(name: str, gains: Any) -> dict:
    """Check the gains law ``name`` needs: its own section and ``allocation``.

    Parameters
    ----------
    name
        A registered law (``registry.names()``).
    gains
        The nested ``ros__parameters`` of the controller node (other keys are ignored).

    Returns
    -------
    dict
        ``{name: {...}, 'allocation': {...}}`` with every value a float or a list of floats.

    Raises
    ------
    GainError
        Naming the parameter and the rule it breaks.
    """
    registry.get(name)          # GainError naming the known laws
    if not isinstance(gains, dict):
        raise GainError(f'gains must be a mapping, got {type(gains).__name__}')
    out = {}
    for section in (name, ALLOCATION):
        if section not in gains:
            raise GainError(f'{section}: missing section')
        out[section] = validate_section(section, gains[section])
    return out


def restarted_states(name: str, before: dict, after: dict) -> dict[str, tuple[int, ...]]:
    """Return what a gain change of law ``name`` restarts: state -> its channels.

    ``before`` and ``after`` are :func:`validate_gains` results. Each changed gain restarts
    what its rule's ``restarts`` names, on the channels whose value changed (all six for a
    scalar gain; none for ``rules.PREDICTION``, which is the vehicle's); nothing else restarts
    (an empty dict: everything carries over).
    """
    out: dict[str, set[int]] = {}
    for section in (name, ALLOCATION):
        for key, rule in gain_rules(section).items():
            old, new = before[section][key], after[section][key]
            if old == new or not rule.restarts:
                continue
            channels = range(N_AXES) if rule.length is None else \
                [i for i, (a, b) in enumerate(zip(old, new)) if a != b]
            for state in rule.restarts:
                # The prediction is one for the vehicle, not per channel.
                out.setdefault(state, set()).update(() if state == PREDICTION else channels)
    return {state: tuple(sorted(channels)) for state, channels in sorted(out.items())}


def restarts_table() -> str:
    """Return the table of docs/CONTROLLERS.md of the gains whose change restarts a state."""
    lines = ['| section | gain | a change restarts |', '| --- | --- | --- |']
    for section in (*registry.names(), ALLOCATION):
        for key, rule in gain_rules(section).items():
            where = 'all channels' if rule.length is None else 'the channels changed'
            what = ['the prediction (inputs sent, observed bias)' if state == PREDICTION
                    else f'{state} ({where})' for state in rule.restarts]
            if what:
                lines.append(f'| {section} | `{key}` | {", ".join(what)} |')
    return '\n'.join(lines) + '\n'


def default_gains_path() -> Path:
    """``config/controller.yaml`` of the package."""
    return config_dir() / 'controller.yaml'


def load_gains(path: str | Path | None = None) -> dict:
    """Load and validate the controller node's parameters.

    They come from ``config/controller.yaml`` (or ``path``).

    Every law's section and ``allocation`` are checked, so a bad file fails at load with the
    file and the parameter named (ConfigError, a ValueError).
    """
    path = Path(path) if path is not None else default_gains_path()
    params = load_param_file(path, NODE_NAME)
    params = copy.deepcopy(params)
    types = registry.names()
    for section in (*types, ALLOCATION):
        if section not in params:
            raise ConfigError(path, f'{NODE_NAME}.ros__parameters.{section}', 'missing section')
        try:
            params[section] = validate_section(section, params[section])
        except GainError as err:
            raise ConfigError(path, f'{NODE_NAME}.ros__parameters', str(err)) from err
    if 'control_rate_hz' in params:     # the node parameter's range (core.envelope)
        get_number(params, 'control_rate_hz', path, minimum=envelope.CONTROL_RATE_MIN_HZ,
                   maximum=envelope.CONTROL_RATE_MAX_HZ)
    kind = params.get('controller_type', types[0])
    if kind not in types:
        raise ConfigError(path, 'controller_type', f'{kind!r} is not one of {", ".join(types)}')
    return params
