"""Loading ROS 2 parameter files and scenario files without ROS.

Parameter files use the ROS 2 layout ``node_name: {ros__parameters: {...}}``; the wildcard
``/**`` applies to every node. Errors name the file and the key, so a user can fix them.
"""
from __future__ import annotations

import math
import re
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


def node_name_matches(pattern: str, fully_qualified_name: str) -> bool:
    """Whether a param file's node key (``/**``, ``/**/controller``, ``/uav1/controller``,
    ``controller``) applies to the node ``fully_qualified_name``, as rcl matches it.

    A key without a leading ``/`` is a name in the root namespace; ``/**`` stands for any
    number of namespace levels (none included) and ``/*`` for exactly one.
    """
    if not pattern.startswith('/'):
        pattern = '/' + pattern
    regex = ''
    for part in re.split(r'(/\*\*|/\*)', pattern):
        if part == '/**':
            regex += r'(?:/[^/]+)*'
        elif part == '/*':
            regex += r'/[^/]+'
        else:
            regex += re.escape(part)
    return re.fullmatch(regex, fully_qualified_name) is not None


def load_param_file(path: str | Path, node_name: str) -> dict:
    """The ``ros__parameters`` of ``node_name`` in a ROS 2 param file, merged over ``/**``.

    ``node_name`` is a node's name, or its fully qualified name (``/uav1/controller``); every
    section whose key applies to it (:func:`node_name_matches`: ``/**``, ``/**/controller``,
    ``controller`` ...) is merged in file order, the ``/**`` sections first, as rcl does.
    Nested mappings are kept nested (``{'anfitsmc': {'eta': [...]}}``); ROS sees them as dotted
    names (``anfitsmc.eta``), see :func:`flatten`.
    """
    data = load_yaml(path)
    fully_qualified = node_name if node_name.startswith('/') else '/' + node_name
    names = [name for name in data if isinstance(name, str)
             and node_name_matches(name, fully_qualified)]
    names.sort(key=lambda name: name != '/**')       # stable: file order after the wildcard
    merged: dict = {}
    for name in names:
        section = data[name]
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ConfigError(path, name, "must be a mapping with a 'ros__parameters' mapping")
        _deep_merge(merged, section['ros__parameters'])
    if not names:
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
