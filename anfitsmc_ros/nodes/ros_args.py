# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""A node's command line and param files as rcl will read them, checked before rclpy starts.

:func:`ros_arguments` finds the ``--params-file``s, ``-p`` overrides and namespace of a
``--ros-args`` command line; :func:`parse_value` types a value as rcl's YAML parser types it;
:func:`preflight` refuses what would end in an RCLError traceback (a file that is not YAML, a
list mixing types) with one error naming the file, the key and the value. The checks of the
declared parameters themselves are :mod:`anfitsmc_ros.nodes.params`.
"""
from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, field
from typing import Any

import yaml

from anfitsmc_ros.core.config import ConfigError, flatten, load_yaml


class ParameterError(ValueError):
    """A bad parameter; the message names the parameter, its value and the rule it breaks."""


@dataclass
class RosArguments:
    """What a ``--ros-args`` command line says about parameters."""

    #: ``--params-file`` paths, in order.
    param_files: list[str] = field(default_factory=list)
    #: ``-p`` overrides as (node name or '', parameter name, value text), in order.
    overrides: list[tuple[str, str, str]] = field(default_factory=list)
    #: ``-r __ns:=...``, '' when not given.
    namespace: str = ''
    #: ``--log-level`` rules (``debug``, ``rcl:=info``), in order.
    log_levels: list[str] = field(default_factory=list)
    #: Whether the command line ends inside a ``--ros-args`` section (more may be appended).
    ends_inside: bool = False


# ros2 options that take one argument (so that argument is not read as an option).
_WITH_ARGUMENT = {'-r', '--remap', '-e', '--enclave', '--log-level', '--log-file-name',
                  '--log-config-file'}


def ros_arguments(argv: list[str] | None = None) -> RosArguments:
    """Find the param files, ``-p`` overrides and namespace of ``argv`` (default ``sys.argv``)."""
    argv = sys.argv if argv is None else argv
    out = RosArguments()
    inside = False
    tokens = iter(argv)
    for token in tokens:
        if token == '--ros-args':
            inside = True
        elif token == '--':
            inside = False
        elif not inside:
            continue
        elif token in ('-p', '--param'):
            rule = next(tokens, '')
            head, _, text = rule.partition(':=')
            node, _, name = head.rpartition(':')
            out.overrides.append((node, name, text))
        elif token == '--params-file':
            out.param_files.append(next(tokens, ''))
        elif token in _WITH_ARGUMENT:
            argument = next(tokens, '')
            if token in ('-r', '--remap') and argument.startswith('__ns:='):
                out.namespace = argument.partition(':=')[2]
            elif token == '--log-level':
                out.log_levels.append(argument)
    out.ends_inside = inside
    return out


# ----------------------------------------------------------------------- rcl's YAML typing
_TRUE = {'y', 'Y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON'}
_FALSE = {'n', 'N', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF'}
_SPECIAL = {'.nan': math.nan, '.NaN': math.nan, '.NAN': math.nan, '.inf': math.inf,
            '.Inf': math.inf, '.INF': math.inf, '+.inf': math.inf, '+.Inf': math.inf,
            '+.INF': math.inf, '-.inf': -math.inf, '-.Inf': -math.inf, '-.INF': -math.inf}
_INTEGER = re.compile(r'[-+]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_DOUBLE = re.compile(r'[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|[-+]?(inf|infinity|nan)',
                     re.IGNORECASE)


def _scalar(text: str, quoted: bool) -> Any:
    """Type a YAML scalar as rcl types it: quoted = string, then bool, int, double, string."""
    if quoted:
        return text
    if text in _TRUE or text in _FALSE:
        return text in _TRUE
    if _INTEGER.fullmatch(text):
        body = text.lstrip('+-')
        number = int(body, 16) if body[:2] in ('0x', '0X') else int(body, 8 if
                                                                    body.startswith('0') else 10)
        return -number if text.startswith('-') else number
    if text in _SPECIAL:
        return _SPECIAL[text]
    match = _DOUBLE.fullmatch(text)
    if match is None:
        return text
    number = float(text)
    # strtod reports an overflow (1e400) as an error: rcl keeps the text as a string. The
    # words inf and nan are strtod's own and stay numbers.
    overflow = match.group(1) is not None and not math.isfinite(number)
    return text if overflow else number


def _typed(node: yaml.Node) -> Any:
    if isinstance(node, yaml.ScalarNode):
        return _scalar(node.value, node.style in ('"', "'"))
    if isinstance(node, yaml.SequenceNode):
        return [_typed(item) for item in node.value]
    if isinstance(node, yaml.MappingNode):
        return {_typed(key): _typed(value) for key, value in node.value}
    return None


def parse_value(text: str) -> Any:
    """Parse a ``-p name:=<text>`` value as rcl does (``250`` int, ``1e-3`` float, ``abc`` str).

    Raises
    ------
    ParameterError
        When the text is not YAML.
    """
    try:
        node = yaml.compose(text)
    except yaml.YAMLError as err:
        raise ParameterError(f'{text!r} is not a YAML value ({err})'.replace('\n', ' ')) from err
    return None if node is None else _typed(node)


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'integer'
    if isinstance(value, float):
        return 'double'
    if isinstance(value, str):
        return 'string'
    return type(value).__name__


def _check_list(where: str, name: str, value: Any) -> None:
    if isinstance(value, list):
        kinds = sorted({_kind(v) for v in value})
        if len(kinds) > 1:
            raise ParameterError(f'{where}{name} = {value!r}: a list must hold values of one '
                                 f'type, this one mixes {" and ".join(kinds)} (write every '
                                 'number of a list of doubles with a decimal point)')
        if any(isinstance(v, (list, dict)) for v in value):
            raise ParameterError(f'{where}{name} = {value!r}: a list must hold plain values')


def preflight(argv: list[str] | None = None) -> RosArguments:
    """Check the param files and ``-p`` values of ``argv`` as rcl will need them.

    Returns
    -------
    RosArguments
        What ``argv`` says about parameters.

    Raises
    ------
    ParameterError
        Naming the file, the section and the parameter: a file that cannot be read or is not
        YAML, a section without ``ros__parameters``, a list mixing types, a ``-p`` value that
        is not YAML.
    """
    args = ros_arguments(argv)
    for path in args.param_files:
        try:
            load_yaml(path)         # readable, YAML, a mapping: else the error names the file
        except ConfigError as err:
            raise ParameterError(f'parameter file {err}'.replace('\n', ' ')) from err
        with open(path, encoding='utf-8') as stream:
            typed = _typed(yaml.compose(stream))
        for key, section in typed.items():
            if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'),
                                                               dict):
                raise ParameterError(f"parameter file {path}: {key}: must be a mapping with a "
                                     "'ros__parameters' mapping")
            for name, value in flatten(section['ros__parameters']).items():
                _check_list(f'parameter file {path}: {key}: ', name, value)
    for node, name, text in args.overrides:
        value = parse_value(text)
        _check_list('-p ', f'{node}:{name}' if node else name, value)
    return args
