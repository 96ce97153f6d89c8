# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Campaign files: a base scenario, the distribution of every varied quantity, success.

The file's keys, addressing and distributions: docs/CAMPAIGNS.md. Every malformed file fails
at load with a ConfigError naming the file and the key.
"""
from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from anfitsmc_ros.campaign.columns import OUTCOME_COLUMNS, PHASE_PREFIX
from anfitsmc_ros.core.config import (ConfigError, get_number, load_yaml, named_document,
                                      reject_unknown_keys)
from anfitsmc_ros.core.controllers import GainError, load_gains, validate_section
from anfitsmc_ros.core.plant import make_plant
from anfitsmc_ros.core.scenario import Scenario, scenario_from_dict
from anfitsmc_ros.core.vehicle import load_vehicle

DISTRIBUTIONS = {            # distribution -> (required keys, optional keys)
    'uniform': (('low', 'high'), ()),
    'normal': (('mean', 'std', 'low', 'high'), ()),
    'choice': (('values',), ('weights',)),
    'integer': (('low', 'high'), ()),
    'fixed': (('value',), ()),
}
FIRST_DISTURBANCE = 'first_disturbance'
#: Most samples of one run (file or ``--samples``): the table's rows are held for the summary
#: (about 2 kB a row, per law), and 20 000 samples give a success rate within +-0.7 %.
MAX_SAMPLES = 20_000
_REQUIRED = ('name', 'scenario', 'vary')
_OPTIONAL = ('description', 'samples', 'seed', 'overrides', 'success', 'vehicle', 'gains')
_QUANTITY_KEYS = ('name', 'unit', 'at', 'distribution')
#: ``fault``: the direction in which the quantity is a growing fault size (the report's
#: tolerated fault); a quantity without it is not a fault size.
FAULT_DIRECTIONS = ('increasing', 'decreasing')
_QUANTITY_OPTIONAL = ('fault',)
_SUCCESS_KEYS = ('position_error_below_m', 'from_s')
_NAME = re.compile(r'[a-z][a-z0-9_]*\Z')
_PATH = re.compile(r'[A-Za-z_]\w*(\[\d+\])*(\.[A-Za-z_]\w*(\[\d+\])*)*\Z')
_PATH_TOKEN = re.compile(r'([A-Za-z_]\w*)|\[(\d+)\]')
#: Largest |low|, |high| of an ``integer`` quantity: every integer up to it is exact in the
#: YAML float it may be written as, and numpy draws it within int64.
MAX_INTEGER = 2 ** 53
# A truncated normal is drawn by rejection; below this mass in [low, high] it would spin.
_MIN_NORMAL_MASS = 1e-3
#: The first key of a path into the controller's gains instead of the scenario.
CONTROLLER_ROOT = 'controller'


@dataclass(frozen=True)
class Quantity:
    """One varied quantity: its column name, unit, where it goes and how it is drawn."""

    name: str
    unit: str
    at: tuple[str, ...]                 # paths in the scenario mapping, as written
    distribution: str
    params: dict
    fault: str | None = None            # 'increasing' / 'decreasing': the fault grows so

    def draw(self, rng: np.random.Generator) -> float | int:
        """Draw one value (a ``fixed`` quantity consumes no random numbers)."""
        p = self.params
        if self.distribution == 'fixed':
            return p['value']
        if self.distribution == 'uniform':
            return float(rng.uniform(p['low'], p['high']))
        if self.distribution == 'integer':
            return int(rng.integers(p['low'], p['high'] + 1))
        if self.distribution == 'choice':
            weights = p.get('weights')
            total = None if weights is None else float(sum(weights))
            probabilities = None if weights is None else [w / total for w in weights]
            return p['values'][int(rng.choice(len(p['values']), p=probabilities))]
        while True:  # normal, truncated: the mass check at load bounds the expected tries
            value = float(rng.normal(p['mean'], p['std']))
            if p['low'] <= value <= p['high']:
                return value

    def extremes(self) -> list[float | int]:
        """Return the values at the edges of the support (the load-time check builds each)."""
        p = self.params
        if self.distribution == 'fixed':
            return [p['value']]
        if self.distribution == 'choice':
            return list(p['values'])
        return [p['low'], p['high']]


@dataclass(frozen=True)
class SuccessRule:
    """A flight succeeds if it never diverged and its error stayed below the bound from then."""

    position_error_below_m: float = 1.0
    from_s: float | str = FIRST_DISTURBANCE     # seconds, or the first disturbance's onset

    def start_s(self, scenario: Scenario) -> float:
        """Return the time from which the bound applies for this (drawn) scenario."""
        if self.from_s != FIRST_DISTURBANCE:
            return float(self.from_s)
        return first_disturbance_s(scenario)


@dataclass(frozen=True)
class Campaign:
    """A loaded, validated campaign file (plain data: it travels to the workers)."""

    name: str
    source: str
    scenario_path: str
    base: dict                          # the scenario mapping with the overrides applied
    vary: tuple[Quantity, ...]
    success: SuccessRule
    samples: int
    seed: int
    phases: tuple[tuple[float, float], ...]
    description: str = ''
    vehicle_path: str | None = None
    gains_path: str | None = None


def first_disturbance_s(scenario: Scenario) -> float:
    """Return the earliest start of a disturbance, actuator or motor fault (0 if none)."""
    starts = [term.start_s for term in scenario.disturbances.terms]
    starts += [term.start_s for term in scenario.actuator_faults.terms]
    starts += [fault.start_s for fault in scenario.motor_faults]
    return min(starts) if starts else 0.0


def is_controller_path(path: tuple[str | int, ...]) -> bool:
    """Whether a parsed ``at`` path addresses the controller's gains (``controller.<section>``)."""
    return path[0] == CONTROLLER_ROOT


def parse_path(text: str) -> tuple[str | int, ...]:
    """Split ``'disturbances[0].amplitude'`` into ``('disturbances', 0, 'amplitude')``.

    Raises
    ------
    ValueError
        If ``text`` is not keys joined by dots, each with optional ``[index]`` after it.
    """
    if not _PATH.match(text):
        raise ValueError(f'cannot read {text!r} as key.key[index]')
    return tuple(key if key else int(index) for key, index in _PATH_TOKEN.findall(text))


def set_path(data: dict, path: tuple[str | int, ...], value) -> None:
    """Set ``value`` at ``path`` in nested dicts and lists (the path must exist).

    Raises
    ------
    KeyError
        If a key or index on the way does not exist.
    """
    node = data
    for depth, token in enumerate(path):
        exists = (isinstance(node, dict) and isinstance(token, str) and token in node) or (
            isinstance(node, list) and isinstance(token, int) and token < len(node))
        if not exists:
            raise KeyError(_format_path(path[:depth + 1]))
        if depth == len(path) - 1:
            node[token] = value
        else:
            node = node[token]


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign file.

    Raises
    ------
    ConfigError
        Naming the file and the key of the first problem found (also for a varied value
        that makes the scenario invalid).
    """
    return campaign_from_dict(load_yaml(path), path)


def campaign_from_dict(data: dict, source: str | Path) -> Campaign:
    """Validate a campaign mapping; paths in it are relative to ``source``'s folder."""
    source = str(source)
    folder = Path(source).resolve().parent
    name, description = named_document(data, _REQUIRED, _OPTIONAL, source)
    scenario_path = _file(data, 'scenario', folder, source)
    vehicle_path = _file(data, 'vehicle', folder, source) if 'vehicle' in data else None
    gains_path = _file(data, 'gains', folder, source) if 'gains' in data else None
    samples = _count(data, 'samples', 100, source, minimum=1, maximum=MAX_SAMPLES)
    seed = _count(data, 'seed', 0, source, minimum=0)
    try:
        base = load_yaml(scenario_path)
    except ConfigError as err:
        raise ConfigError(source, 'scenario', f'{err}') from err
    overrides = data.get('overrides', {})
    if not isinstance(overrides, dict):
        raise ConfigError(source, 'overrides', 'must be a mapping of scenario keys')
    base.update(copy.deepcopy(overrides))
    nominal = _build(base, source, 'overrides', vehicle_path)
    success = _success(data.get('success', {}), source)
    try:
        gains = load_gains(gains_path)
    except ConfigError as err:
        raise ConfigError(source, 'gains', f'{err}') from err
    vary = _quantities(data['vary'], base, gains, source)
    campaign = Campaign(name=name, source=source, scenario_path=scenario_path, base=base,
                        vary=vary, success=success, samples=samples, seed=seed,
                        phases=tuple(nominal.phases), description=description,
                        vehicle_path=vehicle_path, gains_path=gains_path)
    # Each edge of each distribution, alone, must give a valid scenario and plant: a bound
    # typed wrong fails here, naming the quantity, not halfway through a long campaign.
    for index, quantity in enumerate(vary):
        for value in quantity.extremes():
            data_at_edge = copy.deepcopy(base)
            gains_at_edge = copy.deepcopy(gains)
            for text in quantity.at:
                path = parse_path(text)
                if is_controller_path(path):
                    set_path(gains_at_edge, path[1:], value)
                    _check_section(gains_at_edge, path[1], source, f'vary[{index}]',
                                   f'{quantity.name} = {value!r} ')
                else:
                    set_path(data_at_edge, path, value)
            _build(data_at_edge, source, f'vary[{index}]', vehicle_path,
                   f'{quantity.name} = {value!r} ')
    return campaign


def _format_path(path: tuple[str | int, ...]) -> str:
    out = ''
    for token in path:
        out += f'[{token}]' if isinstance(token, int) else (f'.{token}' if out else token)
    return out


def _file(data: dict, key: str, folder: Path, source: str) -> str:
    value = data[key]
    if not isinstance(value, str) or not value:
        raise ConfigError(source, key, f'must be a file path, got {value!r}')
    path = (folder / value).resolve()
    if not path.is_file():
        raise ConfigError(source, key, f'no such file: {path}')
    return str(path)


def _count(data: dict, key: str, default: int, source: str, minimum: int,
           maximum: int | None = None) -> int:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(source, key, f'must be an integer >= {minimum}, got {value!r}')
    if maximum is not None and value > maximum:
        raise ConfigError(source, key, f'{value} is more than {maximum} (MAX_SAMPLES)')
    return value


def check_samples(samples: int, where: str) -> int:
    """Return ``samples`` if it is 1 .. :data:`MAX_SAMPLES`; a ValueError names ``where``."""
    if not 1 <= samples <= MAX_SAMPLES:
        raise ValueError(f'{where} {samples}: must be within 1 .. {MAX_SAMPLES} (MAX_SAMPLES)')
    return samples


def _build(data: dict, source: str, key: str, vehicle_path: str | None,
           what: str = '') -> Scenario:
    """Build the scenario of ``data`` and its plant; a ConfigError names ``key``."""
    try:
        scenario = scenario_from_dict(copy.deepcopy(data), source)
        make_plant(scenario, load_vehicle(vehicle_path))
    except ConfigError as err:
        raise ConfigError(source, key, f'{what}gives an invalid scenario: {err.key}: '
                          f'{err.problem}') from err
    return scenario


def _check_section(gains: dict, section, source: str, key: str, what: str) -> None:
    """Validate the gains section a varied value went into; a ConfigError names ``key``."""
    try:
        validate_section(section, gains[section])
    except GainError as err:
        raise ConfigError(source, key, f'{what}gives invalid gains: {err}') from err


def _success(spec, source: str) -> SuccessRule:
    if not isinstance(spec, dict):
        raise ConfigError(source, 'success', 'must be a mapping')
    reject_unknown_keys(spec, 'success', _SUCCESS_KEYS, source)
    keyed = {f'success.{k}': v for k, v in spec.items()}
    bound = (get_number(keyed, 'success.position_error_below_m', source, positive=True)
             if 'position_error_below_m' in spec else 1.0)
    from_s: float | str = FIRST_DISTURBANCE
    if spec.get('from_s', FIRST_DISTURBANCE) != FIRST_DISTURBANCE:
        if isinstance(spec['from_s'], str):
            raise ConfigError(source, 'success.from_s', f'must be a number of seconds or '
                              f'{FIRST_DISTURBANCE}, got {spec["from_s"]!r}')
        from_s = get_number(keyed, 'success.from_s', source, minimum=0.0)
    return SuccessRule(bound, from_s)


def _quantities(entries, base: dict, gains: dict, source: str) -> tuple[Quantity, ...]:
    if not isinstance(entries, list) or not entries:
        raise ConfigError(source, 'vary', 'must be a non-empty list of varied quantities')
    quantities: list[Quantity] = []
    for index, entry in enumerate(entries):
        key = f'vary[{index}]'
        if not isinstance(entry, dict):
            raise ConfigError(source, key, 'must be a mapping')
        quantity = _quantity(entry, key, base, gains, source)
        if any(q.name == quantity.name for q in quantities):
            raise ConfigError(source, f'{key}.name', f'{quantity.name!r} is named twice')
        quantities.append(quantity)
    return tuple(quantities)


def _quantity(entry: dict, key: str, base: dict, gains: dict, source: str) -> Quantity:
    distribution = entry.get('distribution')
    if distribution not in DISTRIBUTIONS:
        raise ConfigError(source, f'{key}.distribution',
                          f'must be one of {", ".join(DISTRIBUTIONS)}, got {distribution!r}')
    required, optional = DISTRIBUTIONS[distribution]
    known = _QUANTITY_KEYS + _QUANTITY_OPTIONAL + required + optional
    for name in entry:
        if name not in known:
            raise ConfigError(source, f'{key}.{name}', f'unknown key for {distribution} '
                              f'(expected {", ".join(known)})')
    for name in _QUANTITY_KEYS + required:
        if name not in entry:
            raise ConfigError(source, f'{key}.{name}', 'is missing')
    name = entry['name']
    if not isinstance(name, str) or not _NAME.match(name):
        raise ConfigError(source, f'{key}.name', 'must be a lower-case identifier with its unit '
                          f'as a suffix (disturbance_onset_s), got {name!r}')
    if name in OUTCOME_COLUMNS or name.startswith(PHASE_PREFIX):
        raise ConfigError(source, f'{key}.name', f'{name!r} is an outcome column')
    unit = entry['unit']
    if not isinstance(unit, str) or not unit:
        raise ConfigError(source, f'{key}.unit', f'must be a non-empty string, got {unit!r}')
    at = entry['at'] if isinstance(entry['at'], list) else [entry['at']]
    if not at:
        raise ConfigError(source, f'{key}.at', 'must name at least one scenario value')
    for i, text in enumerate(at):
        where = f'{key}.at[{i}]' if isinstance(entry['at'], list) else f'{key}.at'
        if not isinstance(text, str):
            raise ConfigError(source, where, f'must be a path like disturbances[0].amplitude, '
                              f'got {text!r}')
        try:
            path = parse_path(text)
            if is_controller_path(path):
                if len(path) < 3:
                    raise ValueError(f'{text!r}: a path into the gains names a section and a '
                                     'parameter (controller.allocation.odometry_delay_s)')
                set_path(copy.deepcopy(gains), path[1:], 0.0)
            else:
                set_path(copy.deepcopy(base), path, 0.0)
        except ValueError as err:
            raise ConfigError(source, where, str(err)) from err
        except KeyError as err:
            owner = ('the gains file' if is_controller_path(path)
                     else 'the scenario (with the overrides)')
            raise ConfigError(source, where, f'{text!r}: {owner} has no '
                              f'{err.args[0]}') from err
    params = _params(entry, distribution, key, source)
    fault = entry.get('fault')
    if fault is not None and fault not in FAULT_DIRECTIONS:
        raise ConfigError(source, f'{key}.fault', f'must be one of '
                          f'{", ".join(FAULT_DIRECTIONS)}, got {fault!r}')
    return Quantity(name=name, unit=unit, at=tuple(at), distribution=distribution,
                    params=params, fault=fault)


def _params(entry: dict, distribution: str, key: str, source: str) -> dict:
    keyed = {f'{key}.{k}': v for k, v in entry.items()}
    if distribution == 'fixed':
        value = entry['value']
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(source, f'{key}.value', f'must be a number, got {value!r}')
        return {'value': value}
    if distribution == 'choice':
        values = entry['values']
        if not isinstance(values, list) or not values or any(
                isinstance(v, bool) or not isinstance(v, (int, float)) for v in values):
            raise ConfigError(source, f'{key}.values',
                              f'must be a non-empty list of numbers, got {values!r}')
        params: dict = {'values': list(values)}
        if 'weights' in entry:
            weights = entry['weights']
            if not isinstance(weights, list) or len(weights) != len(values):
                raise ConfigError(source, f'{key}.weights',
                                  f'must be a list of {len(values)} numbers, got {weights!r}')
            checked = [get_number({f'{key}.weights[{i}]': w}, f'{key}.weights[{i}]', source,
                                  minimum=0.0) for i, w in enumerate(weights)]
            if sum(checked) <= 0.0:
                raise ConfigError(source, f'{key}.weights', 'must not all be zero')
            params['weights'] = checked
        return params
    params = {name: get_number(keyed, f'{key}.{name}', source)
              for name in DISTRIBUTIONS[distribution][0]}
    if distribution == 'integer':
        for name in ('low', 'high'):
            value = params[name]
            if isinstance(entry[name], bool) or not float(value).is_integer():
                raise ConfigError(source, f'{key}.{name}', f'must be an integer, got '
                                  f'{entry[name]!r}')
            if abs(value) > MAX_INTEGER:
                raise ConfigError(source, f'{key}.{name}', f'{value:g} is outside '
                                  f'|{name}| <= 2^53 = {MAX_INTEGER} (MAX_INTEGER)')
            params[name] = int(value)
        if params['high'] < params['low']:
            raise ConfigError(source, f'{key}.high', f'must be >= low ({params["low"]}), got '
                              f'{params["high"]}')
        return params
    if params['high'] <= params['low']:
        raise ConfigError(source, f'{key}.high', f'must be > low ({params["low"]}), got '
                          f'{params["high"]}')
    if distribution == 'normal':
        if params['std'] <= 0.0:
            raise ConfigError(source, f'{key}.std', f'must be > 0, got {params["std"]}')
        mass = _normal_mass(params)
        if mass < _MIN_NORMAL_MASS:
            raise ConfigError(source, f'{key}.low', f'[low, high] holds {mass:.2e} of the '
                              f'normal distribution (at least {_MIN_NORMAL_MASS:g} needed)')
    return params


def _normal_mass(p: dict) -> float:
    def cdf(x: float) -> float:
        return 0.5 * (1.0 + math.erf((x - p['mean']) / (p['std'] * math.sqrt(2.0))))
    return cdf(p['high']) - cdf(p['low'])
