"""Loading ROS 2 parameter files and scenario files without ROS.

Parameter files use the ROS 2 layout ``node_name: {ros__parameters: {...}}``; the wildcard
``/**`` applies to every node. Errors name the file and the key, so a user can fix them.
"""
from __future__ import annotations

import math
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A configuration file or value is malformed; the message names the file and the key."""

    def __init__(self, source: str | Path, key: str, problem: str):
        self.source = str(source)
        self.key = key
        self.problem = problem
        super().__init__(f'{self.source}: {key}: {problem}')


def config_dir() -> Path:
    """The package's ``config/`` folder: the installed share directory, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        installed = Path(get_package_share_directory('anfitsmc_ros')) / 'config'
        if installed.is_dir():
            return installed
    except Exception:  # not installed in an ament prefix: fall back to the source tree
        pass
    return Path(__file__).resolve().parents[2] / 'config'


def load_yaml(path: str | Path) -> dict:
    """Read a YAML mapping; raise ConfigError naming the file for unreadable or non-mapping files."""
    path = Path(path)
    try:
        with path.open('r', encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except OSError as err:
        raise ConfigError(path, '<file>', f'cannot be read ({err.strerror})') from err
    except yaml.YAMLError as err:
        raise ConfigError(path, '<file>', f'is not valid YAML ({err})') from err
    if not isinstance(data, dict):
        raise ConfigError(path, '<file>', 'must contain a YAML mapping at the top level')
    return data


def load_param_file(path: str | Path, node_name: str) -> dict:
    """The ``ros__parameters`` of ``node_name`` in a ROS 2 param file, merged over ``/**``.

    Nested mappings are kept nested (``{'anfitsmc': {'eta': [...]}}``); ROS sees them as dotted
    names (``anfitsmc.eta``), see :func:`flatten`.
    """
    data = load_yaml(path)
    merged: dict = {}
    found = False
    for name in ('/**', node_name, '/' + node_name.lstrip('/')):
        section = data.get(name)
        if section is None:
            continue
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ConfigError(path, name, "must be a mapping with a 'ros__parameters' mapping")
        _deep_merge(merged, section['ros__parameters'])
        found = True
    if not found:
        raise ConfigError(path, node_name, "no section for this node (nor '/**')")
    return merged


def _deep_merge(into: dict, other: dict) -> None:
    for key, value in other.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _deep_merge(into[key], value)
        else:
            into[key] = value


def flatten(params: dict, prefix: str = '') -> dict[str, Any]:
    """Nested parameters as ROS dotted names: ``{'a': {'b': 1}} -> {'a.b': 1}``."""
    flat: dict[str, Any] = {}
    for key, value in params.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def unflatten(flat: dict[str, Any]) -> dict:
    """Inverse of :func:`flatten`."""
    nested: dict = {}
    for name, value in flat.items():
        node = nested
        *parents, leaf = name.split('.')
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return nested


def get_number(params: dict, key: str, source: str | Path, *, minimum: float | None = None,
               maximum: float | None = None, positive: bool = False) -> float:
    """``params[key]`` as a finite float within bounds, else ConfigError naming key and rule."""
    if key not in params:
        raise ConfigError(source, key, 'is missing')
    value = params[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(source, key, f'must be a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(source, key, f'must be finite, got {value}')
    if positive and value <= 0.0:
        raise ConfigError(source, key, f'must be > 0, got {value}')
    if minimum is not None and value < minimum:
        raise ConfigError(source, key, f'must be >= {minimum}, got {value}')
    if maximum is not None and value > maximum:
        raise ConfigError(source, key, f'must be <= {maximum}, got {value}')
    return value


def get_vector(params: dict, key: str, source: str | Path, length: int, **bounds) -> list[float]:
    """``params[key]`` as a list of ``length`` finite floats, each checked as :func:`get_number`."""
    if key not in params:
        raise ConfigError(source, key, 'is missing')
    value = params[key]
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ConfigError(source, key, f'must be a list of {length} numbers, got {value!r}')
    return [get_number({f'{key}[{i}]': v}, f'{key}[{i}]', source, **bounds)
            for i, v in enumerate(value)]


def get_integer(params: dict, key: str, source: str | Path, low: int, high: int) -> int:
    """``params[key]`` as an integer in ``[low, high]`` (a bool is not one), else ConfigError."""
    if key not in params:
        raise ConfigError(source, key, 'is missing')
    value = params[key]
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(source, key, f'must be an integer in [{low}, {high}], got {value!r}')
    return value


def get_choice(params: dict, key: str, source: str | Path, allowed: tuple) -> Any:
    """``params[key]`` if it is one of ``allowed``, else ConfigError listing them."""
    if key not in params:
        raise ConfigError(source, key, 'is missing')
    value = params[key]
    if value not in allowed:
        raise ConfigError(source, key, f'must be one of {allowed}, got {value!r}')
    return value


def get_flag(params: dict, key: str, source: str | Path) -> bool:
    """``params[key]`` as a bool (YAML ``true``/``false`` only, not 0/1), else ConfigError."""
    if key not in params:
        raise ConfigError(source, key, 'is missing')
    value = params[key]
    if not isinstance(value, bool):
        raise ConfigError(source, key, f'must be true or false, got {value!r}')
    return value


def get_text(params: dict, key: str, source: str | Path, rule: str,
             allow_empty: bool = True) -> str:
    """``params[key]`` as a string (non-empty unless ``allow_empty``), else ConfigError(rule)."""
    if key not in params:
        raise ConfigError(source, key, 'is missing')
    value = params[key]
    if not isinstance(value, str) or not (allow_empty or value):
        raise ConfigError(source, key, rule)
    return value


class ParamReader:
    """Checked reads of one parameter mapping whose missing keys fall back to defaults.

    The settings dataclasses (the MAVLink link's, the simulated vehicle's) validate through
    this, so every key is read, checked and reported (ConfigError naming key and rule) alike.

    Parameters
    ----------
    params : dict
        The parameters given (nested as in the param file).
    source : str or Path
        Named in every error (the file, or ``'parameter'``).
    defaults : dict
        The value of each key that ``params`` may leave out.
    """

    def __init__(self, params: dict, source: str | Path, defaults: dict):
        self.values = {**defaults, **params}
        self.source = source

    def number(self, key: str, **bounds) -> float:
        """A float as :func:`get_number`."""
        return get_number(self.values, key, self.source, **bounds)

    def vector(self, key: str, length: int, **bounds) -> tuple[float, ...]:
        """A tuple of floats as :func:`get_vector`."""
        return tuple(get_vector(self.values, key, self.source, length, **bounds))

    def integer(self, key: str, low: int, high: int) -> int:
        """An integer as :func:`get_integer`."""
        return get_integer(self.values, key, self.source, low, high)

    def choice(self, key: str, allowed: tuple) -> Any:
        """One of ``allowed`` as :func:`get_choice`."""
        return get_choice(self.values, key, self.source, allowed)

    def flag(self, key: str) -> bool:
        """A bool as :func:`get_flag`."""
        return get_flag(self.values, key, self.source)

    def text(self, key: str, rule: str, allow_empty: bool = True) -> str:
        """A string as :func:`get_text`."""
        return get_text(self.values, key, self.source, rule, allow_empty)


def dataclass_defaults(cls: type) -> dict[str, Any]:
    """``{field name: default}`` of a dataclass's fields that have a default."""
    defaults: dict[str, Any] = {}
    for item in fields(cls):
        if item.default is not MISSING:
            defaults[item.name] = item.default
        elif item.default_factory is not MISSING:
            defaults[item.name] = item.default_factory()
    return defaults
