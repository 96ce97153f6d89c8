# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Node parameters that no param file, override or ``set_parameters`` can turn into a traceback.

:class:`NodeParameters` checks every value against its descriptor and gives ``-p`` on the node's
own command line precedence over every file; the rules: docs/NODES.md, "Bad input".
"""
from __future__ import annotations

import math
from array import array
from pathlib import Path
from typing import Any, Callable

from anfitsmc_ros.core.config import flatten, load_yaml, node_name_matches
# What runs before rclpy (the command line, the files' YAML typing), re-exported: one import
# for a node.
from anfitsmc_ros.nodes.ros_args import (ParameterError, RosArguments, parse_value, preflight,
                                         ros_arguments)

__all__ = ['NodeParameters', 'ParameterError', 'RosArguments', 'checked_value', 'parse_value',
           'preflight', 'ros_arguments']


# ------------------------------------------------------------------ checks per descriptor
def _type_word(kind: int) -> str:
    from rcl_interfaces.msg import ParameterType as T
    return {T.PARAMETER_DOUBLE: 'a number (a double such as 250.0; an integer is taken when '
                                'exactly representable)',
            T.PARAMETER_INTEGER: 'an integer', T.PARAMETER_BOOL: 'true or false',
            T.PARAMETER_STRING: 'a string',
            T.PARAMETER_DOUBLE_ARRAY: 'a non-empty list of numbers',
            T.PARAMETER_INTEGER_ARRAY: 'a list of integers',
            T.PARAMETER_STRING_ARRAY: 'a list of strings',
            T.PARAMETER_BOOL_ARRAY: 'a list of true/false'}.get(kind, f'of type {kind}')


def _double(name: str, value: Any, rule: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{name} = {value!r}: must be {rule}')
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if isinstance(value, int) and (not math.isfinite(number) or int(number) != value):
        raise ParameterError(f'{name} = {value!r}: this integer is not exactly a double')
    if not math.isfinite(number):
        raise ParameterError(f'{name} = {number}: must be finite')
    return number


def _within(name: str, value, ranges) -> Any:
    """Return ``value`` if it lies in every range of a descriptor, else ParameterError."""
    for bounds in ranges:
        low, high = bounds.from_value, bounds.to_value
        if not low <= value <= high:
            shown = [f'{end:g}' if isinstance(end, float) else str(end) for end in (low, high)]
            raise ParameterError(f'{name} = {value!r}: must be within [{shown[0]}, {shown[1]}]')
    return value


def checked_value(name: str, value: Any, descriptor: Any) -> Any:
    """``value`` for the parameter ``name`` as its descriptor's type, checked.

    The type is the descriptor's; an integer (or a list of them) is accepted for a double (a
    list of doubles) when exactly representable. Doubles must be finite and inside the
    descriptor's ``floating_point_range``, integers inside its ``integer_range``.

    Raises
    ------
    ParameterError
        Naming ``name``, the value and the rule.
    """
    from rcl_interfaces.msg import ParameterType as T
    kind = descriptor.type
    rule = _type_word(kind)
    if isinstance(value, array):
        value = value.tolist()
    if isinstance(value, tuple):
        value = list(value)
    if kind == T.PARAMETER_DOUBLE:
        return _within(name, _double(name, value, rule), descriptor.floating_point_range)
    if kind == T.PARAMETER_INTEGER:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f'{name} = {value!r}: must be {rule}')
        return _within(name, value, descriptor.integer_range)
    if kind == T.PARAMETER_BOOL:
        if not isinstance(value, bool):
            raise ParameterError(f'{name} = {value!r}: must be {rule}')
        return value
    if kind == T.PARAMETER_STRING:
        if not isinstance(value, str):
            raise ParameterError(f'{name} = {value!r}: must be {rule}')
        return value
    if kind == T.PARAMETER_DOUBLE_ARRAY:
        if not isinstance(value, list) or not value:
            raise ParameterError(f'{name} = {value!r}: must be {rule}')
        return [_double(f'{name}[{i}]', v, 'a number') for i, v in enumerate(value)]
    element = {T.PARAMETER_INTEGER_ARRAY: int, T.PARAMETER_STRING_ARRAY: str,
               T.PARAMETER_BOOL_ARRAY: bool}.get(kind)
    if element is not None:
        if not isinstance(value, list) or not all(
                isinstance(v, element) and (element is bool or not isinstance(v, bool))
                for v in value):
            raise ParameterError(f'{name} = {value!r}: must be {rule}')
    return value


class NodeParameters:
    """Declares a node's parameters, checked, with its own command line winning.

    Then guards ``set_parameters`` with the same checks.

    Parameters
    ----------
    node
        The rclpy node (built with its context's arguments).
    argv
        The command line the node was started with (default ``sys.argv``): its ``-p``
        overrides win over the param files.
    """

    def __init__(self, node: Any, argv: list[str] | None = None) -> None:
        self._node = node
        args = ros_arguments(argv)
        fqn = node.get_fully_qualified_name()
        #: Overrides from the node's own command line (plain or ``<node name>:``), typed.
        self.command_line: dict[str, Any] = {}
        for target, name, text in args.overrides:
            if target in ('', node.get_name()):
                self.command_line[name] = parse_value(text)
        #: The param files with at least one section that applies to this node.
        self.files_applied: list[str] = []
        # Names meant for this very node: an unknown one is a typo, never another node's.
        self._meant: set[str] = set(self.command_line)
        for path in args.param_files:
            data = load_yaml(path)
            keys = [key for key in data if isinstance(key, str) and node_name_matches(key, fqn)]
            if keys:
                self.files_applied.append(str(path))
            for key in keys:
                section = data[key]
                if key != '/**' and isinstance(section, dict) and \
                        isinstance(section.get('ros__parameters'), dict):
                    self._meant.update(flatten(section['ros__parameters']))
        self._descriptors: dict[str, Any] = {}
        self._spellings: dict[str, Callable[[Any], Any]] = {}

    def declare(self, name: str, default: Any, descriptor: Any,
                spelling: Callable[[Any], Any] | None = None) -> Any:
        """Declare ``name`` (type of ``default``) with its checked value; that value.

        The value is the node's own ``-p`` override, else what rcl resolved from the param
        files, else ``default``. ``spelling``, when given, turns another accepted spelling of a
        value into the parameter's type first (a flag's old 0.0 / 1.0), at start-up and on
        ``set_parameters``; it raises ValueError for a value it does not take. Raises
        ParameterError naming the parameter, value and rule.
        """
        from rclpy.parameter import Parameter
        descriptor.type = Parameter.Type.from_parameter_value(default).value
        overrides = _rcl_overrides(self._node)
        if name in self.command_line:
            value = self.command_line[name]
        elif name in overrides:
            value = overrides[name].value
        else:
            value = default
        if value is None:
            raise ParameterError(f'{name} has no value (an empty list or null): must be '
                                 f'{_type_word(descriptor.type)}')
        if spelling is not None:
            self._spellings[name] = spelling
            try:
                value = spelling(value)
            except ValueError as err:
                raise ParameterError(str(err)) from err
        value = checked_value(name, value, descriptor)
        self._node.declare_parameter(name, value, descriptor, ignore_override=True)
        self._descriptors[name] = descriptor
        return value

    def finish(self) -> None:
        """Refuse unknown overrides, then guard ``set_parameters`` with the declaration checks.

        Call once every parameter is declared and after the node's own on-set callback is
        added (this one then runs first, so the node never sees a value it would refuse).

        Raises
        ------
        ParameterError
            For an override the node does not know: named in a section or on a command line
            meant for this node, or under a prefix it knows (``anfitsmc.hh``).
        """
        node = self._node
        prefixes = {name.split('.')[0] + '.' for name in self._descriptors if '.' in name}
        for name in sorted(set(_rcl_overrides(node)) | set(self.command_line)):
            if node.has_parameter(name):
                continue
            prefix = name.split('.')[0] + '.'
            if name in self._meant or prefix in prefixes:
                known = sorted(n for n in self._descriptors if n.startswith(prefix)) \
                    if prefix in prefixes else []
                raise ParameterError(
                    f'{name}: unknown parameter of {node.get_fully_qualified_name()}' +
                    (f' (known under {prefix[:-1]}: '
                     f'{", ".join(n[len(prefix):] for n in known)})' if known else ''))
        node.add_pre_set_parameters_callback(self._integers_as_doubles)
        node.add_on_set_parameters_callback(self._check)

    def _integers_as_doubles(self, parameters: list) -> list:
        """Turn integers set on doubles (``ros2 param set rate 250``) into the exact doubles.

        So rclpy's type check takes them.
        """
        from rcl_interfaces.msg import ParameterType as T
        from rclpy.parameter import Parameter
        out = []
        for parameter in parameters:
            descriptor = self._descriptors.get(parameter.name)
            value = parameter.value
            spelling = self._spellings.get(parameter.name)
            if spelling is not None:
                try:
                    value = spelling(value)
                except ValueError:
                    pass            # refused with its reason by _check
                else:
                    parameter = Parameter(parameter.name, value=value)
            if descriptor is not None and descriptor.type in (T.PARAMETER_DOUBLE,
                                                              T.PARAMETER_DOUBLE_ARRAY):
                try:
                    value = checked_value(parameter.name, value, descriptor)
                except ParameterError:
                    pass            # refused with its reason by _check
                else:
                    parameter = Parameter(parameter.name, value=value)
            out.append(parameter)
        return out

    def _check(self, parameters: list) -> Any:
        from rcl_interfaces.msg import SetParametersResult
        for parameter in parameters:
            descriptor = self._descriptors.get(parameter.name)
            if descriptor is None:
                continue
            try:
                checked_value(parameter.name, parameter.value, descriptor)
            except ParameterError as err:
                self._node.get_logger().warn(f'parameter change refused: {err}')
                return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def log_start(self) -> None:
        """One line: the fully qualified name, the param files applied, the own overrides."""
        files = ', '.join(Path(f).name for f in self.files_applied) or 'none'
        overrides = ', '.join(sorted(self.command_line)) or 'none'
        self._node.get_logger().info(f'{self._node.get_fully_qualified_name()}: param files '
                                     f'applied: {files}; command-line overrides: {overrides}')


def _rcl_overrides(node: Any) -> dict:
    """Return what rcl resolved for this node from its files and ``-p`` (name -> Parameter).

    rclpy keeps it in ``Node._parameter_overrides`` and has no public accessor; reading it lets
    a wrong type end in one ParameterError instead of rclpy's exception at declare time.
    """
    return node._parameter_overrides
