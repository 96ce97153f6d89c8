# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Loading ROS 2 parameter files and scenario files without ROS.

Parameter files use the ROS 2 layout ``node_name: {ros__parameters: {...}}``; the wildcard
``/**`` applies to every node. Errors name the file and the key, so a user can fix them.
"""
from __future__ import annotations

import json
import math
import re
import reprlib
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any, Sequence

import yaml


class ConfigError(ValueError):
    """A configuration file or value is malformed; the message names the file and the key."""

    def __init__(self, source: str | Path, key: str, problem: str):
        self.source = str(source)
        self.key = key
        self.problem = problem
        super().__init__(f'{self.source}: {key}: {problem}')


def config_dir() -> Path:
    """Find ``config/`` of the package: the installed share directory, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        installed = Path(get_package_share_directory('anfitsmc_ros')) / 'config'
        if installed.is_dir():
            return installed
    except Exception:  # not installed in an ament prefix: fall back to the source tree
        pass
    return Path(__file__).resolve().parents[2] / 'config'


#: Largest YAML file read (bytes): every config file of the package is a few kB.
MAX_YAML_BYTES = 1_000_000
#: Most nodes a YAML document may expand to, counting each alias as a copy of what it names:
#: bounds anchor/alias bombs ("billion laughs") before anything walks the data.
MAX_YAML_NODES = 100_000
#: Deepest nesting of YAML collections (the composer recurses once per level).
MAX_YAML_DEPTH = 64


class _DuplicateKey(yaml.YAMLError):
    """A mapping that names one key twice (raised while loading; load_yaml names the file)."""

    def __init__(self, key: str, first_line: int, second_line: int):
        self.key = key
        super().__init__(f'duplicate key (lines {first_line} and {second_line})')


class _TooLarge(yaml.YAMLError):
    """A document beyond MAX_YAML_NODES or MAX_YAML_DEPTH (or that contains itself)."""


class SafeLoader(yaml.SafeLoader):
    """PyYAML's SafeLoader that refuses duplicate keys and bounds the document's size.

    ``yaml.safe_load`` keeps the last of two equal keys, so a copy-paste slip silently
    changes a gain; here the second one is an error. The composed node graph is checked before
    construction: at most :data:`MAX_YAML_NODES` nodes with aliases expanded, at most
    :data:`MAX_YAML_DEPTH` levels, and no alias inside the node it names.
    """

    def get_single_node(self):  # noqa: D102 (PyYAML's hook)
        node = super().get_single_node()
        if node is not None:
            self._check(node)
        return node

    def compose_node(self, parent, index):  # noqa: D102 (PyYAML's hook)
        # The composer recurses once per nesting level: stop before Python's recursion limit.
        self._depth = getattr(self, '_depth', 0) + 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _TooLarge(f'nests deeper than {MAX_YAML_DEPTH} levels')
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def _check(self, root) -> None:
        """Check the expanded size and duplicate keys of the node graph, each node visited once."""
        sizes: dict[int, int] = {}
        open_nodes: set[int] = set()

        def size(node, path: str) -> int:
            known = sizes.get(id(node))
            if known is not None:
                return known
            if id(node) in open_nodes:
                raise _TooLarge(f'{path or "<root>"}: an alias refers to a node that contains it')
            open_nodes.add(id(node))
            total = 1
            if isinstance(node, yaml.MappingNode):
                seen: dict = {}
                for key_node, value_node in node.value:
                    name = self._key_name(key_node)
                    child = f'{path}.{name}' if path else name
                    if isinstance(key_node, yaml.ScalarNode) and key_node.tag != \
                            'tag:yaml.org,2002:merge':
                        ident = (key_node.tag, self.construct_object(key_node))
                        if ident in seen:
                            raise _DuplicateKey(child, seen[ident] + 1,
                                                key_node.start_mark.line + 1)
                        seen[ident] = key_node.start_mark.line
                    total += size(key_node, child) + size(value_node, child)
            elif isinstance(node, yaml.SequenceNode):
                for i, item in enumerate(node.value):
                    total += size(item, f'{path}[{i}]')
            if total > MAX_YAML_NODES:
                raise _TooLarge(f'expands to more than {MAX_YAML_NODES} nodes (aliases '
                                'counted as copies)')
            open_nodes.discard(id(node))
            sizes[id(node)] = total
            return total

        size(root, '')

    @staticmethod
    def _key_name(key_node) -> str:
        if isinstance(key_node, yaml.ScalarNode):
            return str(key_node.value)[:80]
        return '<complex key>'


def parse_yaml(text: str, source: str | Path = '<yaml>'):
    """Parse YAML text with :class:`SafeLoader`; ConfigError names ``source`` and the key.

    Duplicate keys, alias bombs, nesting beyond :data:`MAX_YAML_DEPTH` and invalid YAML are
    refused. The result is whatever the document holds (``None`` for an empty one).
    """
    loader = None
    try:
        loader = SafeLoader(text)   # its reader already refuses control characters
        return loader.get_single_data()
    except _DuplicateKey as err:
        raise ConfigError(source, err.key, str(err)) from err
    except _TooLarge as err:
        raise ConfigError(source, '<file>', str(err)) from err
    except yaml.YAMLError as err:
        raise ConfigError(source, '<file>', f'is not valid YAML ({err})') from err
    finally:
        if loader is not None:
            loader.dispose()


def load_yaml(path: str | Path) -> dict:
    """Read a YAML mapping through :class:`SafeLoader`, the one loader of the package's files.

    Vehicle, gains, param and scenario files all come through here.

    Raises
    ------
    ConfigError
        Naming the file (and the key where there is one) for a file that cannot be read, is
        larger than :data:`MAX_YAML_BYTES`, is not UTF-8 text, is not valid YAML, holds a
        duplicate key or an alias bomb, or is not a mapping at the top level.
    """
    path = Path(path)
    try:
        with path.open('rb') as stream:
            raw = stream.read(MAX_YAML_BYTES + 1)
    except OSError as err:
        raise ConfigError(path, '<file>', f'cannot be read ({err.strerror or err})') from err
    if len(raw) > MAX_YAML_BYTES:
        raise ConfigError(path, '<file>', f'is larger than {MAX_YAML_BYTES} bytes')
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as err:
        raise ConfigError(path, '<file>', f'is not UTF-8 text (byte 0x{raw[err.start]:02x} at '
                          f'offset {err.start})') from err
    data = parse_yaml(text, path)
    if data is None:
        raise ConfigError(path, '<file>', 'is empty (a YAML mapping is needed)')
    if not isinstance(data, dict):
        raise ConfigError(path, '<file>', 'must contain a YAML mapping at the top level, got '
                          f'{type(data).__name__}')
    return data


def node_name_matches(pattern: str, fully_qualified_name: str) -> bool:
    """Tell whether a param file's node key applies to the node ``fully_qualified_name``.

    Keys look like ``/**``, ``/**/controller``, ``/uav1/controller`` or ``controller`` and match
    as rcl matches them.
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
    """Load the ``ros__parameters`` of ``node_name`` in a ROS 2 param file, merged over ``/**``.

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


def parameter_text(value: Any) -> str:
    """Write ``value`` as the text of a ``-p name:=<text>`` override that rcl reads back as it.

    rcl reads that text as YAML: a string is double-quoted (JSON's escapes are YAML's), so
    names like ``true``, ``123``, ``*a``, ``#x``, ``a: b`` or ``-x`` stay strings; a list is a
    flow sequence of such items.
    """
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (int, float)):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(parameter_text(item) for item in value) + ']'
    return json.dumps(str(value))


_BRIEF = reprlib.Repr()
_BRIEF.maxstring = _BRIEF.maxother = 60


def brief(value: Any) -> str:
    """``repr(value)`` cut short, for error messages about values of any size."""
    return _BRIEF.repr(value)


def get_number(params: dict, key: str, source: str | Path, *, minimum: float | None = None,
               maximum: float | None = None, positive: bool = False) -> float:
    """``params[key]`` as a finite float within bounds, else ConfigError naming key and rule."""
    if key not in params:
        raise ConfigError(source, key, 'is missing')
    value = params[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(source, key, f'must be a number, got {brief(value)}')
    try:
        value = float(value)
    except OverflowError:       # a YAML integer beyond the largest float
        value = math.inf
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
    """``params[key]`` as a list of ``length`` finite floats, each checked as get_number."""
    if key not in params:
        raise ConfigError(source, key, 'is missing')
    value = params[key]
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ConfigError(source, key,
                          f'must be a list of {length} numbers, got {brief(value)}')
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


def reject_unknown_keys(spec: dict, key: str, allowed: Sequence[str],
                        source: str | Path) -> None:
    """Raise ConfigError naming ``key.name`` (``name`` at the top level) of a key not allowed.

    The message lists what is allowed, so a typo is answered with the right spelling.
    """
    for name in spec:
        if name not in allowed:
            raise ConfigError(source, f'{key}.{name}' if key else str(name),
                              f'unknown key (expected one of {", ".join(allowed)})')


def named_document(data: dict, required: Sequence[str], optional: Sequence[str],
                   source: str | Path) -> tuple[str, str]:
    """Check the top level of a named file (a scenario, a campaign) and return its name.

    Every key must be in ``required`` or ``optional`` and every ``required`` one present;
    ``name`` is a non-empty string, ``description`` (optional) a string.

    Returns
    -------
    tuple of str
        ``(name, description)``, the description ``''`` when absent.
    """
    reject_unknown_keys(data, '', tuple(required) + tuple(optional), source)
    for key in required:
        if key not in data:
            raise ConfigError(source, key, 'is missing')
    name = data['name']
    if not isinstance(name, str) or not name:
        raise ConfigError(source, 'name', f'must be a non-empty string, got {brief(name)}')
    description = data.get('description', '')
    if not isinstance(description, str):
        raise ConfigError(source, 'description', 'must be a string')
    return name, description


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
        """Read a float as :func:`get_number`."""
        return get_number(self.values, key, self.source, **bounds)

    def vector(self, key: str, length: int, **bounds) -> tuple[float, ...]:
        """Read a tuple of floats as :func:`get_vector`."""
        return tuple(get_vector(self.values, key, self.source, length, **bounds))

    def integer(self, key: str, low: int, high: int) -> int:
        """Read an integer as :func:`get_integer`."""
        return get_integer(self.values, key, self.source, low, high)

    def choice(self, key: str, allowed: tuple) -> Any:
        """One of ``allowed`` as :func:`get_choice`."""
        return get_choice(self.values, key, self.source, allowed)

    def flag(self, key: str) -> bool:
        """Read a bool as :func:`get_flag`."""
        return get_flag(self.values, key, self.source)

    def text(self, key: str, rule: str, allow_empty: bool = True) -> str:
        """Read a string as :func:`get_text`."""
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
