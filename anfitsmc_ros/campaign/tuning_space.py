# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The robust tuner's search space (``config/tuning/space.yaml``) and its cost.

What CMA-ES searches per law, scaled onto [0, :data:`SCALE`], and what a candidate costs from
its campaign rows: docs/CONTROLLERS.md, "Robust tuning".
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from anfitsmc_ros.core.config import ConfigError, config_dir, load_yaml
from anfitsmc_ros.core.controllers import ALLOCATION, CONTROLLER_TYPES

#: The scaled range of every coordinate CMA-ES sees.
SCALE = 10.0
_PARAMETER_KEYS = ('name', 'section', 'gain', 'axes', 'low', 'high', 'choices')
_COST_KEYS = ('percentile', 'chattering_weight_m_per_nm_per_s', 'lost_penalty_m')


def default_space_path() -> Path:
    """Return ``config/tuning/space.yaml`` of the package."""
    return config_dir() / 'tuning' / 'space.yaml'


@dataclass(frozen=True)
class Parameter:
    """One searched coordinate: a value set on ``axes`` of ``section.gain``.

    Continuous (``choices`` None): log-uniform scaling of [low, high] onto [0, SCALE].
    Discrete: ``choices`` split [0, SCALE] into equal bins.
    """

    name: str
    section: str
    gain: str
    axes: tuple[int, ...] | None        # None: a scalar gain
    low: float = math.nan
    high: float = math.nan
    choices: tuple[float, ...] | None = None

    def value(self, coordinate: float) -> float:
        """Return the gain value of a scaled coordinate (clipped into [0, SCALE])."""
        u = min(max(float(coordinate), 0.0), SCALE)
        if self.choices is not None:
            index = min(int(u / SCALE * len(self.choices)), len(self.choices) - 1)
            return float(self.choices[index])
        log_low, log_high = math.log(self.low), math.log(self.high)
        return float(math.exp(log_low + u / SCALE * (log_high - log_low)))

    def coordinate(self, value: float) -> float:
        """Return the scaled coordinate of a gain value (clipped into the range)."""
        if self.choices is not None:
            nearest = min(range(len(self.choices)), key=lambda i: abs(self.choices[i] - value))
            return (nearest + 0.5) * SCALE / len(self.choices)
        if not value > 0.0:
            return 0.0
        log_low, log_high = math.log(self.low), math.log(self.high)
        u = (math.log(value) - log_low) / (log_high - log_low) * SCALE
        return min(max(u, 0.0), SCALE)

    def read(self, gains: dict) -> float:
        """Return this parameter's value in ``gains``: the geometric mean over its axes."""
        current = gains[self.section][self.gain]
        if self.axes is None:
            return float(current)
        values = [float(current[i]) for i in self.axes]
        if self.choices is not None or any(v <= 0.0 for v in values):
            return values[0]
        return float(math.exp(np.mean(np.log(values))))

    def write(self, gains: dict, value: float) -> None:
        """Set ``value`` on this parameter's axes of ``gains`` (in place)."""
        section = gains[self.section]
        if self.axes is None:
            section[self.gain] = float(value)
            return
        values = list(section[self.gain])
        for i in self.axes:
            values[i] = float(value)
        section[self.gain] = values


@dataclass(frozen=True)
class CostSpec:
    """The cost's constants (config/tuning/space.yaml ``cost:``)."""

    percentile: float = 90.0
    chattering_weight_m_per_nm_per_s: float = 1e-4
    lost_penalty_m: float = 1.0


@dataclass(frozen=True)
class SearchSpace:
    """A loaded ``space.yaml``: CMA-ES's initial step, the cost, the parameters of each law."""

    source: str
    sigma0: float
    cost: CostSpec
    laws: dict


def load_space(path: str | Path | None = None) -> SearchSpace:
    """Read and check a search-space file (default :func:`default_space_path`).

    Raises
    ------
    ConfigError
        Naming the file and the key: an unknown key or law, a gain the law does not have,
        or bounds not 0 < low < high.
    """
    path = Path(path) if path is not None else default_space_path()
    source = str(path)
    data = load_yaml(path)
    for key in data:
        if key not in ('sigma0', 'cost', 'laws'):
            raise ConfigError(source, str(key), 'unknown key (expected sigma0, cost, laws)')
    sigma0 = data.get('sigma0', 2.0)
    if not isinstance(sigma0, (int, float)) or not 0.0 < sigma0 < SCALE:
        raise ConfigError(source, 'sigma0', f'must be a number in (0, {SCALE:g}), got {sigma0!r}')
    cost_data = data.get('cost', {}) or {}
    for key in cost_data:
        if key not in _COST_KEYS:
            raise ConfigError(source, f'cost.{key}', f'unknown key ({", ".join(_COST_KEYS)})')
    cost = CostSpec(**{k: float(v) for k, v in cost_data.items()})
    if not 0.0 <= cost.percentile <= 100.0:
        raise ConfigError(source, 'cost.percentile', 'must be within 0..100')
    if cost.chattering_weight_m_per_nm_per_s < 0.0 or cost.lost_penalty_m <= 0.0:
        raise ConfigError(source, 'cost', 'the weight must be >= 0 and the penalty > 0')
    # Each law's coordinates are declared with the law (registry.Law.search); the file may
    # replace a law's list.
    from anfitsmc_ros.core.controllers import registry
    laws_data = {name: registry.search_space(name) for name in registry.names()
                 if registry.get(name).search}
    file_laws = data.get('laws', {})
    if not isinstance(file_laws, dict):
        raise ConfigError(source, 'laws', 'must map laws to their lists of parameters')
    laws_data.update(file_laws)
    laws = {}
    for law, entries in laws_data.items():
        if law not in CONTROLLER_TYPES:
            raise ConfigError(source, f'laws.{law}',
                              f'unknown law ({", ".join(CONTROLLER_TYPES)})')
        if not isinstance(entries, list) or not entries:
            raise ConfigError(source, f'laws.{law}', 'must be a non-empty list of parameters')
        laws[law] = tuple(_parameter(entry, law, f'laws.{law}[{i}]', source)
                          for i, entry in enumerate(entries))
        names = [p.name for p in laws[law]]
        if len(set(names)) != len(names):
            raise ConfigError(source, f'laws.{law}', 'parameter names must be unique')
    return SearchSpace(source, float(sigma0), cost, laws)


def _parameter(entry, law: str, key: str, source: str) -> Parameter:
    from anfitsmc_ros.core.controllers import gain_rules
    if not isinstance(entry, dict):
        raise ConfigError(source, key, 'must be a mapping')
    for name in entry:
        if name not in _PARAMETER_KEYS:
            raise ConfigError(source, f'{key}.{name}',
                              f'unknown key ({", ".join(_PARAMETER_KEYS)})')
    section = entry.get('section', law)
    if section not in (law, ALLOCATION):
        raise ConfigError(source, f'{key}.section', f'must be {law} or {ALLOCATION}')
    rules = gain_rules(section)
    gain = entry.get('gain')
    if gain not in rules:
        raise ConfigError(source, f'{key}.gain', f'{gain!r} is not a gain of {section}')
    rule = rules[gain]
    axes = entry.get('axes')
    if (axes is None) != (rule.length is None):
        raise ConfigError(source, f'{key}.axes', 'a per-axis gain needs axes, a scalar none')
    if axes is not None:
        if (not isinstance(axes, list) or not axes
                or any(not isinstance(a, int) or not 0 <= a < rule.length for a in axes)):
            raise ConfigError(source, f'{key}.axes',
                              f'must list axis indices 0..{rule.length - 1}')
        axes = tuple(axes)
    name = entry.get('name')
    if not isinstance(name, str) or not name:
        raise ConfigError(source, f'{key}.name', 'must be a non-empty string')
    if 'choices' in entry:
        choices = entry['choices']
        if not isinstance(choices, list) or len(choices) < 2:
            raise ConfigError(source, f'{key}.choices', 'must list at least two values')
        return Parameter(name, section, gain, axes, choices=tuple(float(c) for c in choices))
    low, high = entry.get('low'), entry.get('high')
    if not all(isinstance(v, (int, float)) for v in (low, high)) or not 0.0 < low < high:
        raise ConfigError(source, key, f'needs 0 < low < high, got low={low!r}, high={high!r}')
    return Parameter(name, section, gain, axes, float(low), float(high))


def candidate_gains(start: dict, parameters, coordinates) -> dict:
    """Return a copy of ``start`` with each parameter set from its scaled coordinate."""
    gains = copy.deepcopy(start)
    for parameter, u in zip(parameters, coordinates):
        parameter.write(gains, parameter.value(u))
    return gains


def campaign_cost(rows: list[dict], success_bound_m: float, cost: CostSpec) -> dict:
    """Return the tuning cost of one candidate from its campaign rows (docs/CONTROLLERS.md).

    ``cost = P(r) + w * mean(c) + penalty * lost`` with, per sample, ``r`` = the position RMSE
    from the first disturbance on if the flight met the success rule, else the success bound;
    ``c`` = the torque chattering from the first disturbance on (N*m/s), averaged over the
    successful flights (0 if none); ``lost`` = the flights that diverged or passed the bound.

    Returns
    -------
    dict
        ``cost, rmse_percentile_m, chattering_torque_nm_per_s, lost`` (floats, lost an int).
    """
    succeeded = [bool(row['success']) for row in rows]
    rmse = [float(row['rmse_position_after_from_m']) if ok else success_bound_m
            for row, ok in zip(rows, succeeded)]
    chattering = [float(row['chattering_torque_after_from_nm_per_s'])
                  for row, ok in zip(rows, succeeded) if ok]
    chattering = [c for c in chattering if math.isfinite(c)]
    lost = len(rows) - sum(succeeded)
    rmse_p = float(np.percentile(rmse, cost.percentile)) if rmse else success_bound_m
    mean_chattering = float(np.mean(chattering)) if chattering else 0.0
    total = rmse_p + cost.chattering_weight_m_per_nm_per_s * mean_chattering \
        + cost.lost_penalty_m * lost
    return {'cost': total, 'rmse_percentile_m': rmse_p,
            'chattering_torque_nm_per_s': mean_chattering, 'lost': lost}


def invalid_cost(samples: int, success_bound_m: float, cost: CostSpec) -> float:
    """Return the cost of a candidate the gain rules refuse: above any flown candidate's.

    A flown candidate costs at most the bound plus its chattering term plus ``samples``
    penalties; a refused one costs the bound plus ``samples + 1`` penalties (the chattering of
    a lost flight is not counted, so every vehicle lost costs bound + samples penalties).
    """
    return success_bound_m + cost.lost_penalty_m * (samples + 1)
