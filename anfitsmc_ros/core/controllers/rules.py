# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""How a gain must look (:class:`GainRule`: rule, default, doc line) and how it is tuned.

A law declares its gains with these and its tuner's coordinates (:class:`SearchRange`) in its
module (:mod:`registry`); :mod:`gains` validates a section with them.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

from anfitsmc_ros.core.controllers.layout import CHANNEL_STATES
from anfitsmc_ros.core.types import AXES

N_AXES = len(AXES)
#: What a gain change may restart (``GainRule.restarts``): a per-channel state of
#: ``layout.CHANNEL_STATES``, or the prediction (the inputs sent and the bias observer).
PREDICTION = 'prediction'
RESTARTABLE = (*CHANNEL_STATES.names, PREDICTION)
#: Largest magnitude any gain may have: beyond it a value is a typo or an overflow in waiting
#: (``h = 1e300`` times a surface of 1e9 is inf), never a tuning.
GAIN_MAGNITUDE_MAX = 1e6


class GainError(ValueError):
    """An invalid gain; the message names the parameter (``anfitsmc.n[3]``) and the rule."""


@dataclass(frozen=True)
class SearchRange:
    """One coordinate the tuner searches: one value of ``gain`` on ``axes``, in [low, high].

    The tuner searches it log-uniformly.
    """

    name: str
    gain: str
    axes: tuple[int, ...]
    low: float
    high: float


@dataclass(frozen=True)
class GainRule:
    """How one parameter must look.

    ``length`` is ``N_AXES`` for a per-axis list, ``None`` for a scalar. Bounds are open
    (strict) unless ``*_closed`` says otherwise; ``None`` means unbounded. ``choices``, when
    set, lists the only values allowed (a switch written as a double). ``default``, when set,
    makes the parameter optional: a gain file without it gets this value (every optional
    parameter defaults to the paper's behaviour, so older gain files fly as before).

    ``restarts`` names what a change of this gain in flight makes meaningless (names of
    :data:`RESTARTABLE`): those states restart, from their initial values, on the channels
    whose value changed (all six for a scalar); every other state carries over, so a gain
    change is bumpless (docs/CONTROLLERS.md, "Gain changes in flight").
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
    restarts: tuple[str, ...] = ()
    #: A switch: true or false. The numbers 0 and 1 (how older gain files wrote it, as a
    #: double with ``choices`` (0, 1)) are read as false and true.
    flag: bool = False

    def __post_init__(self) -> None:
        unknown = sorted(set(self.restarts) - set(RESTARTABLE))
        if unknown:
            raise GainError(f'{self.symbol}: restarts {unknown}: must name states of '
                            f'{", ".join(RESTARTABLE)}')

    def text(self) -> str:
        """Return the rule as a user reads it, e.g. ``1 < n < 2`` or ``gamma >= 0``."""
        if self.flag:
            return f'{self.symbol}: true or false'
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

    def check(self, name: str, value: Any) -> list[float] | float | bool:
        """``value`` as float(s) if it obeys the rule, else GainError naming ``name``, the rule.

        A flag's value is a bool.
        """
        if self.flag:
            return self._check_flag(name, value)
        if self.length is None:
            return self._check_number(name, value)
        if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
            raise GainError(f'{name} = {value!r}: must be a list of {self.length} numbers '
                            f'(one per axis {", ".join(AXES)})')
        if len(value) != self.length:
            raise GainError(f'{name} has {len(value)} values: must be a list of {self.length} '
                            f'numbers (one per axis {", ".join(AXES)})')
        return [self._check_number(f'{name}[{i}]', v) for i, v in enumerate(value)]

    def _check_flag(self, name: str, value: Any) -> bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, numbers.Real) and float(value) in (0.0, 1.0):
            return float(value) == 1.0          # the old spelling, 0.0 / 1.0
        raise GainError(f'{name} = {value!r}: must be true or false (the old spelling 0.0 / '
                        '1.0 is read as false / true)')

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

    def default_value(self) -> list[float] | float | bool:
        """Return an absent optional parameter's value (a list of six for a per-axis one)."""
        if self.default is None:
            raise GainError(f'{self.symbol} has no default: it is required')
        if self.flag:
            return bool(self.default)
        return float(self.default) if self.length is None else [float(self.default)] * self.length


def _fmt(bound: float) -> str:
    return f'{bound:g}'


def per_axis(symbol: str, description: str, **bounds) -> GainRule:
    """Return the rule of a per-axis gain (a list of six)."""
    return GainRule(symbol, description, N_AXES, **bounds)


def scalar(symbol: str, description: str, **bounds) -> GainRule:
    """Return the rule of a scalar gain."""
    return GainRule(symbol, description, None, **bounds)


def flag(symbol: str, description: str, default: bool) -> GainRule:
    """Return the rule of a switch (true or false)."""
    return GainRule(symbol, description, None, default=default, flag=True)


#: Bounds of a gain that must be > 0, and of one that must be >= 0.
POSITIVE = {'lower': 0.0}
NON_NEGATIVE = {'lower': 0.0, 'lower_closed': True}
