# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Controller gains: the one place their rules live, their validation and loading.

The ROS node builds its ParameterDescriptors from :func:`gain_rules` and refuses a
``ros2 param set`` with :func:`validate_gains`, so the node and the core refuse the same values.
Per-axis gains are lists of six in the order of ``types.AXES`` (x, y, z, roll, pitch, yaw).
"""
from __future__ import annotations

import copy
import math
import numbers
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from anfitsmc_ros.core import envelope
from anfitsmc_ros.core.config import ConfigError, config_dir, get_number, load_param_file
from anfitsmc_ros.core.types import AXES

#: Controller laws, in the order the comparison reports them.
CONTROLLER_TYPES = ('anfitsmc', 'tsmc', 'ftsmc', 'pid')
#: The section shared by every law (allocation, command filter, limits).
ALLOCATION = 'allocation'
#: Node name whose ``ros__parameters`` hold the gains in ``config/controller.yaml``.
NODE_NAME = 'controller'

N_AXES = len(AXES)
#: Largest magnitude any gain may have: beyond it a value is a typo or an overflow in waiting
#: (``h = 1e300`` times a surface of 1e9 is inf), never a tuning.
GAIN_MAGNITUDE_MAX = 1e6
#: Longest odometry latency a controller predicts over (s): beyond 0.1 s a model-based
#: prediction of a multirotor with unmodelled faults is a guess, not a compensation.
MAX_PREDICTION_S = 0.1


class GainError(ValueError):
    """An invalid gain; the message names the parameter (``anfitsmc.n[3]``) and the rule."""


@dataclass(frozen=True)
class GainRule:
    """How one parameter must look.

    ``length`` is ``N_AXES`` for a per-axis list, ``None`` for a scalar. Bounds are open
    (strict) unless ``*_closed`` says otherwise; ``None`` means unbounded. ``choices``, when
    set, lists the only values allowed (a switch written as a double). ``default``, when set,
    makes the parameter optional: a gain file without it gets this value (every optional
    parameter defaults to the paper's behaviour, so older gain files fly as before).
    """

    symbol: str
    description: str            # with the unit
    length: int | None
    lower: float | None = None
    upper: float | None = None
    lower_closed: bool = False
    upper_closed: bool = False
    choices: tuple[float, ...] | None = None
    default: float | None = None

    def text(self) -> str:
        """Return the rule as a user reads it, e.g. ``1 < n < 2`` or ``gamma >= 0``."""
        if self.choices is not None:
            return f'{self.symbol} in {{{", ".join(_fmt(c) for c in self.choices)}}}'
        low = '<=' if self.lower_closed else '<'
        up = '<=' if self.upper_closed else '<'
        if self.lower is not None and self.upper is not None:
            return f'{_fmt(self.lower)} {low} {self.symbol} {up} {_fmt(self.upper)}'
        if self.lower is not None:
            return f'{self.symbol} {">=" if self.lower_closed else ">"} {_fmt(self.lower)}'
        if self.upper is not None:
            return f'{self.symbol} {up} {_fmt(self.upper)}'
        return f'{self.symbol} finite'

    def check(self, name: str, value: Any) -> list[float] | float:
        """``value`` as float(s) if it obeys the rule, else GainError naming ``name``, the rule."""
        if self.length is None:
            return self._check_number(name, value)
        if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
            raise GainError(f'{name} = {value!r}: must be a list of {self.length} numbers '
                            f'(one per axis {", ".join(AXES)})')
        if len(value) != self.length:
            raise GainError(f'{name} has {len(value)} values: must be a list of {self.length} '
                            f'numbers (one per axis {", ".join(AXES)})')
        return [self._check_number(f'{name}[{i}]', v) for i, v in enumerate(value)]

    def _check_number(self, name: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise GainError(f'{name} = {value!r}: must be a number ({self.text()})')
        number = float(value)
        if not math.isfinite(number):
            raise GainError(f'{name} = {number}: must be finite ({self.text()})')
        if abs(number) > GAIN_MAGNITUDE_MAX:
            raise GainError(f'{name} = {number:g}: must be at most {GAIN_MAGNITUDE_MAX:g} in '
                            f'magnitude ({self.text()})')
        if self.lower is not None and (number < self.lower or
                                       (number == self.lower and not self.lower_closed)):
            raise GainError(f'{name} = {number:g} breaks the rule {self.text()}')
        if self.upper is not None and (number > self.upper or
                                       (number == self.upper and not self.upper_closed)):
            raise GainError(f'{name} = {number:g} breaks the rule {self.text()}')
        if self.choices is not None and number not in self.choices:
            raise GainError(f'{name} = {number:g} breaks the rule {self.text()}')
        return number

    def default_value(self) -> list[float] | float:
        """Return an absent optional parameter's value (a list of six for a per-axis one)."""
        if self.default is None:
            raise GainError(f'{self.symbol} has no default: it is required')
        return float(self.default) if self.length is None else [float(self.default)] * self.length


def _fmt(bound: float) -> str:
    return f'{bound:g}'


def _axes(symbol: str, description: str, **bounds) -> GainRule:
    return GainRule(symbol, description, N_AXES, **bounds)


def _scalar(symbol: str, description: str, **bounds) -> GainRule:
    return GainRule(symbol, description, None, **bounds)


_POSITIVE = {'lower': 0.0}
_NON_NEGATIVE = {'lower': 0.0, 'lower_closed': True}

_RULES: dict[str, dict[str, GainRule]] = {
    'anfitsmc': {
        'eta': _axes('eta', 'weight of sig(e)^p in the surface (-)', **_POSITIVE),
        'mu': _axes('mu', 'weight of sig(de)^n in the surface (s^n / m^(n-1) per axis unit)',
                    **_POSITIVE),
        'p': _axes('p', 'power of the error in the surface, n < p < 2 (-)', lower=1.0, upper=2.0),
        'n': _axes('n', 'power of the error rate in the surface (-)', lower=1.0, upper=2.0),
        'gamma': _axes('gamma', 'adaptation gain of the drag estimate k_hat (0 freezes it)',
                       **_NON_NEGATIVE),
        'lambda': _axes('lambda', 'adaptation gain of the disturbance bound sigma_hat '
                                  '(0 freezes it)', **_NON_NEGATIVE),
        'b': _axes('b', 'boundary-layer width of tanh(s/b) (surface units)', **_POSITIVE),
        'h': _axes('h', 'linear reaching gain on s (1/s)', **_POSITIVE),
        'k_max': _axes('k_max', 'upper projection bound of k_hat (N*s/m; N*m*s/rad)',
                       **_POSITIVE),
        'sigma_max': _axes('sigma_max', 'upper projection bound of sigma_hat (m/s^2; rad/s^2)',
                           **_POSITIVE),
        'k_hat_initial': _axes('k_hat_initial', 'initial drag estimate, 0 <= k_hat <= k_max',
                               **_NON_NEGATIVE),
        'sigma_hat_initial': _axes('sigma_hat_initial', 'initial disturbance-bound estimate, '
                                   '0 <= sigma_hat <= sigma_max', **_NON_NEGATIVE),
        'epsilon': _scalar('epsilon', 'floor of |de| in |de|^(1-n) (axis unit per s)',
                           **_POSITIVE),
        # Robust adaptation (docs/CONTROL_LAW.md#robust-adaptation); 0 = off = the paper.
        'sigma_leakage': _axes('sigma_leakage', 'leakage rate of sigma_hat toward '
                               'sigma_hat_initial, sigma-modification (1/s; 0 = none)',
                               default=0.0, **_NON_NEGATIVE),
        'k_leakage': _axes('k_leakage', 'leakage rate of k_hat toward k_hat_initial, '
                           'sigma-modification (1/s; 0 = none)', default=0.0, **_NON_NEGATIVE),
        'adaptation_deadzone': _axes('adaptation_deadzone', 'no adaptation of k_hat, sigma_hat '
                                     'while |s| < this (surface units; 0 = none)',
                                     default=0.0, **_NON_NEGATIVE),
    },
    'tsmc': {
        'beta': _axes('beta', 'weight of sig(e)^(q/p) in the surface', **_POSITIVE),
        'q_over_p': _axes('q_over_p', 'terminal power q/p of the surface (-)',
                          lower=0.0, upper=1.0),
        'k': _axes('k', 'switching gain of k*tanh(s/b) (m/s^2; rad/s^2)', **_POSITIVE),
        'b': _axes('b', 'boundary-layer width of tanh(s/b) (surface units)', **_POSITIVE),
        'epsilon': _scalar('epsilon', 'floor of |e| in |e|^(q/p-1) (axis unit)', **_POSITIVE),
    },
    'ftsmc': {
        'alpha': _axes('alpha', 'linear weight of e in the surface (1/s)', **_POSITIVE),
        'beta': _axes('beta', 'weight of sig(e)^(q/p) in the surface', **_POSITIVE),
        'q_over_p': _axes('q_over_p', 'terminal power q/p of the surface (-)',
                          lower=0.0, upper=1.0),
        'k1': _axes('k1', 'linear reaching gain on s (1/s)', **_POSITIVE),
        'k2': _axes('k2', 'gain of the terminal reaching term sig(s)^r', **_POSITIVE),
        'r': _axes('r', 'power of the terminal reaching term (-)', lower=0.0, upper=1.0),
        'epsilon': _scalar('epsilon', 'floor of |e| in |e|^(q/p-1) (axis unit)', **_POSITIVE),
    },
    'pid': {
        'kp': _axes('kp', 'proportional gain (1/s^2)', **_POSITIVE),
        'ki': _axes('ki', 'integral gain (1/s^3; 0 = none, the attitude loop is PD)',
                    **_NON_NEGATIVE),
        'kd': _axes('kd', 'derivative gain (1/s)', **_POSITIVE),
    },
    ALLOCATION: {
        'tilt_max_deg': _scalar('tilt_max_deg', 'largest commanded |roll|, |pitch| (deg)',
                                lower=0.0, upper=90.0),
        'vertical_accel_floor_mps2': _scalar(
            'vertical_accel_floor_mps2', 'floor of u_z + g: never command inverted flight '
            '(m/s^2)', **_POSITIVE),
        'filter_natural_frequency_radps': _scalar(
            'filter_natural_frequency_radps', 'natural frequency of the roll/pitch command '
            'filter (rad/s)', **_POSITIVE),
        'filter_damping': _scalar('filter_damping', 'damping ratio of the roll/pitch command '
                                  'filter (-)', **_POSITIVE),
        'anti_windup_per_channel': _scalar(
            'anti_windup_per_channel', 'anti-windup: 0 holds the x, y, z integrals together on '
            'a thrust or tilt clamp (the paper), 1 holds x, y on either and z on the thrust only',
            choices=(0.0, 1.0), default=0.0),
        'odometry_delay_s': _scalar(
            'odometry_delay_s', "the odometry's known latency: each update first predicts "
            'the state this far forward with the commands sent meanwhile (s; 0 = none)',
            lower=0.0, upper=MAX_PREDICTION_S, lower_closed=True, upper_closed=True,
            default=0.0),
        'motor_time_constant_s': _scalar(
            'motor_time_constant_s', 'first-order time constant the prediction believes the '
            'motors follow their commands with (s; 0 = at once; used with odometry_delay_s)',
            lower=0.0, upper=0.1, lower_closed=True, upper_closed=True, default=0.0),
        'heading_lead_s': _scalar(
            'heading_lead_s', 'the tilt is commanded for the heading the vehicle will have '
            'this long ahead at its present yaw rate, psi + tau dpsi/dt: the attitude loop '
            'realises a tilt that late, and a spinning vehicle (yaw given up to a stuck motor) '
            'turns meanwhile (s; 0 = the present heading, the paper)',
            lower=0.0, upper=0.1, lower_closed=True, upper_closed=True, default=0.0),
    },
}

# Rules between two parameters of one section, per axis: (section, smaller, larger, rule text).
_ORDER_RULES = (
    ('anfitsmc', 'n', 'p', 'n < p'),
    ('anfitsmc', 'k_hat_initial', 'k_max', 'k_hat_initial <= k_max'),
    ('anfitsmc', 'sigma_hat_initial', 'sigma_max', 'sigma_hat_initial <= sigma_max'),
)


def gain_rules(name: str) -> dict[str, GainRule]:
    """Return section ``name``'s rules by parameter (a controller type or ``'allocation'``)."""
    if name not in _RULES:
        raise GainError(f'unknown controller {name!r}: expected one of '
                        f'{", ".join(CONTROLLER_TYPES)} (or {ALLOCATION!r})')
    return dict(_RULES[name])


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
    for owner, small, large, text in _ORDER_RULES:
        if owner != section:
            continue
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
        One of :data:`CONTROLLER_TYPES`.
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
    if name not in CONTROLLER_TYPES:
        raise GainError(f'controller_type = {name!r}: must be one of '
                    f'{", ".join(CONTROLLER_TYPES)}')
    if not isinstance(gains, dict):
        raise GainError(f'gains must be a mapping, got {type(gains).__name__}')
    out = {}
    for section in (name, ALLOCATION):
        if section not in gains:
            raise GainError(f'{section}: missing section')
        out[section] = validate_section(section, gains[section])
    return out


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
    for section in (*CONTROLLER_TYPES, ALLOCATION):
        if section not in params:
            raise ConfigError(path, f'{NODE_NAME}.ros__parameters.{section}', 'missing section')
        try:
            params[section] = validate_section(section, params[section])
        except GainError as err:
            raise ConfigError(path, f'{NODE_NAME}.ros__parameters', str(err)) from err
    if 'control_rate_hz' in params:     # the node parameter's range (core.envelope)
        get_number(params, 'control_rate_hz', path, minimum=envelope.CONTROL_RATE_MIN_HZ,
                   maximum=envelope.CONTROL_RATE_MAX_HZ)
    kind = params.get('controller_type', CONTROLLER_TYPES[0])
    if kind not in CONTROLLER_TYPES:
        raise ConfigError(path, 'controller_type',
                          f'{kind!r} is not one of {", ".join(CONTROLLER_TYPES)}')
    return params
