# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The package's import graph: no circle, and every arrow points down the layers.

The layers, bottom up (docs/ARCHITECTURE.md draws them):

- ``core``: models, controllers, references, scenarios, metrics; numpy, numba, PyYAML, stdlib.
- ``mavlink`` (pymavlink) and ``bag`` (rosbags): each on the core only.
- ``tools``: the ROS-free command lines ``sim``, ``report``, ``campaign``, ``tune_baselines``;
  ``sim`` may fly the MAVLink closed loop in process, so tools may import ``mavlink``.
- ``nodes``: the rclpy translators; the only importers of ``nodes``.
- ``flight``: the orchestration of child processes for ``fly``; starts nodes by their command
  lines, never imports them.
- ``cli``: ``fly``, the entry script.

The graph is read from the source with ``ast`` (imports inside functions count too), so a lazy
import cannot hide an upward arrow.
"""
from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = 'anfitsmc_ros'

#: The group of each top-level part of the package, and the groups each may import.
GROUP_OF = {
    PACKAGE: 'core', 'core': 'core',
    'mavlink': 'mavlink', 'bag': 'bag',
    'sim': 'tools', 'report': 'tools', 'campaign': 'tools', 'tune_baselines': 'tools',
    'nodes': 'nodes',
    'flight': 'flight',
    'fly': 'cli',
}
MAY_IMPORT = {
    'core': {'core'},
    'mavlink': {'core', 'mavlink'},
    'bag': {'core', 'bag'},
    'tools': {'core', 'bag', 'mavlink', 'tools'},
    'nodes': {'core', 'mavlink', 'bag', 'nodes'},
    'flight': {'core', 'mavlink', 'bag', 'tools', 'flight'},
    'cli': {'core', 'mavlink', 'bag', 'tools', 'flight', 'cli'},
}


def module_files(root: Path) -> dict[str, Path]:
    """Map each module name of the package under ``root`` to its file."""
    modules = {}
    for path in sorted((root / PACKAGE).rglob('*.py')):
        parts = list(path.relative_to(root).with_suffix('').parts)
        if parts[-1] == '__init__':
            parts.pop()
        modules['.'.join(parts)] = path
    return modules


def import_graph(root: Path) -> dict[str, set[str]]:
    """Map each module of the package to the package modules it imports (anywhere in it)."""
    modules = module_files(root)
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        is_package = path.name == '__init__.py'
        tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ''
                if node.level:
                    anchor = name.split('.')
                    anchor = anchor[:len(anchor) - node.level + (1 if is_package else 0)]
                    base = '.'.join(anchor + ([base] if base else []))
                targets = [f'{base}.{alias.name}' if f'{base}.{alias.name}' in modules else base
                           for alias in node.names]
            else:
                continue
            for target in targets:
                while target and target not in modules:
                    target = target.rpartition('.')[0]      # a name inside a module
                if target and target != name:
                    graph[name].add(target)
    return graph


def group(module: str) -> str:
    """Return the layer group of a package module (see ``GROUP_OF``)."""
    parts = module.split('.')
    key = parts[1] if len(parts) > 1 else PACKAGE
    if key not in GROUP_OF:
        raise AssertionError(f'{module}: no layer assigned; add it to GROUP_OF and the docs')
    return GROUP_OF[key]


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Every import whose target's group the importer's group may not import."""
    return sorted(f'{source} ({group(source)}) imports {target} ({group(target)})'
                  for source, targets in graph.items() for target in targets
                  if group(target) not in MAY_IMPORT[group(source)])


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Find the strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_package_has_no_import_circle():
    assert circles(import_graph(REPO)) == []


def test_every_import_points_down_the_layers():
    assert upward_imports(import_graph(REPO)) == []


def test_the_checks_see_a_circle_and_an_upward_import(tmp_path):
    package = tmp_path / PACKAGE
    for folder in ('core', 'nodes'):
        (package / folder).mkdir(parents=True)
        (package / folder / '__init__.py').write_text('')
    (package / '__init__.py').write_text('')
    # A lazy import inside a function counts, and a relative one is resolved.
    (package / 'core' / 'a.py').write_text('def f():\n    from anfitsmc_ros.nodes import b\n')
    (package / 'nodes' / 'b.py').write_text('from ..core import a\n')
    graph = import_graph(tmp_path)
    assert graph[f'{PACKAGE}.core.a'] == {f'{PACKAGE}.nodes.b'}
    assert graph[f'{PACKAGE}.nodes.b'] == {f'{PACKAGE}.core.a'}
    assert circles(graph) == [[f'{PACKAGE}.core.a', f'{PACKAGE}.nodes.b']]
    assert upward_imports(graph) == [
        f'{PACKAGE}.core.a (core) imports {PACKAGE}.nodes.b (nodes)']
