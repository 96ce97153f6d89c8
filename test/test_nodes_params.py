# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Parameters of the controller, plant_sim and reference nodes.

What a param file or a ``-p`` override of the wrong type or range gets (exit 2, one line naming
the node, the parameter, the value and the rule; never a traceback), integers for doubles,
unknown names, and the own command line winning over the param files in a namespace.

The nodes are built in this process with their real ``main`` body (``nodes.run_node``) on a
private ROS_DOMAIN_ID; a few cases run the real executables.
"""
from __future__ import annotations

import math

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from anfitsmc_ros.core.config import flatten, node_name_matches
from anfitsmc_ros.core.controllers import load_gains
from anfitsmc_ros.nodes import EXIT_BAD_PARAMETER, MIDDLEWARE_LOGGERS, quiet_middleware, run_node
from anfitsmc_ros.nodes.controller import ControllerNode
from anfitsmc_ros.nodes.params import parse_value
from anfitsmc_ros.nodes.plant_sim import PlantSimNode
from anfitsmc_ros.nodes.reference import ReferenceNode
from node_harness import CONFIG, node_argv, start

CONTROLLER_FILES = ['vehicle.yaml', 'controller.yaml', 'fly.yaml']
NODES = {'controller': (ControllerNode, CONTROLLER_FILES),
         'plant_sim': (PlantSimNode, ['vehicle.yaml', 'plant_sim.yaml']),
         'reference': (ReferenceNode, ['reference.yaml'])}


@pytest.fixture(autouse=True)
def _private_domain(monkeypatch, ros_domain_id):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(ros_domain_id))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def start_up(node: str, *ros_args: str, files: list[str] | None = None) -> tuple[int, dict]:
    """Build ``node`` as its ``main`` does, with the shipped files (or ``files``) and ``ros_args``.

    Returns (exit status, {parameter: value} when it started).
    """
    cls, shipped = NODES[node]
    argv = [node, '--ros-args']
    for name in (shipped if files is None else files):
        argv += ['--params-file', str(CONFIG / name) if '/' not in name else name]
    argv += list(ros_args)
    seen: dict = {}

    def run(built) -> int:
        seen.update({name: built.get_parameter(name).value
                     for name in built._parameters})
        return 0
    return run_node(node, lambda: cls(argv), run, argv), seen


def refusal(capsys) -> str:
    """Return the one line a refused start printed (and check nothing like a traceback was)."""
    err = capsys.readouterr().err
    assert 'Traceback' not in err, err
    lines = [line for line in err.splitlines() if 'invalid parameter' in line]
    assert len(lines) == 1, err
    return lines[0]


def _file(tmp_path, text: str, name: str = 'p.yaml') -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize('override, named', [
    ('controller:control_rate_hz:=abc', ["control_rate_hz = 'abc'", 'must be a number']),
    ('control_rate_hz:=0', ['control_rate_hz = 0', 'within [1, 10000]']),
    ('control_rate_hz:=1e400', ["control_rate_hz = '1e400'", 'must be a number']),
    ('odom_timeout_s:=true', ['odom_timeout_s = True', 'must be a number']),
    ('anfitsmc.n:=[]', ['anfitsmc.n = []', 'non-empty list of numbers']),
    ('anfitsmc.hh:=1.0', ['anfitsmc.hh: unknown parameter of /controller', 'known under']),
    ('anfitsmc.h:=[1.0e300,5.0,5.0,112.0,112.0,112.0]', ['anfitsmc.h[0] = 1e+300',
                                                         'at most 1e+06']),
    ('anfitsmc.eta:=[1,2.5,1.5,3.0,3.0,3.0]', ['anfitsmc.eta', 'one type']),
    ('controller_type:=lqr', ["controller_type = 'lqr'", 'one of']),
    ('internals_subscribers:=1.5', ['internals_subscribers = 1.5', 'an integer']),
])
def test_bad_override_exits_2_with_one_line(capsys, override, named):
    code, _ = start_up('controller', '-p', override)
    assert code == EXIT_BAD_PARAMETER
    line = refusal(capsys)
    assert line.startswith('controller: invalid parameter: ')
    for part in named:
        assert part in line, line


@pytest.mark.parametrize('text, named', [
    ('/**/controller:\n  ros__parameters:\n    anfitsmc:\n      h: [1, 2.5, 5.0, 7.0, 7.0, 7.0]\n',
     ['p.yaml', 'anfitsmc.h', 'one type']),
    ('/**/controller:\n  ros__parameters:\n    anfitsmc:\n      epsilon: 1e400\n',
     ["anfitsmc.epsilon = '1e400'"]),
    ('/**/controller:\n  ros__parameters:\n    anfitsmc: {epsilon: [1.0e-3}\n',
     ['p.yaml', 'not valid YAML']),
    ('/**/controller:\n  ros__parameters:\n    anfitsmc: {k_max: 1.0}\n',
     ['anfitsmc.k_max = 1.0', 'list of numbers']),
    ('/**/controller:\n  ros__parameters:\n    tsmc: {kk: [1.0]}\n', ['tsmc.kk: unknown']),
    ('/**/controller:\n  ros__parameters:\n    odom_timeout: 0.3\n',
     ['odom_timeout: unknown parameter']),
    ('/**/controller: 3\n', ['p.yaml', 'ros__parameters']),
])
def test_bad_param_file_exits_2_naming_the_parameter(capsys, tmp_path, text, named):
    code, _ = start_up('controller', files=[*CONTROLLER_FILES, _file(tmp_path, text)])
    assert code == EXIT_BAD_PARAMETER
    line = refusal(capsys)
    for part in named:
        assert part in line, line


def test_the_geometric_law_is_a_controller_type_of_the_node(capsys):
    code, seen = start_up('controller', '-p', 'controller_type:=se3')
    assert code == 0, capsys.readouterr().err
    assert seen['controller_type'] == 'se3'
    assert list(seen['se3.k_error']) == load_gains()['se3']['k_error']
    code, _ = start_up('controller', '-p', 'controller_type:=se3', '-p', 'se3.k_rate:=[1.0]')
    assert code == EXIT_BAD_PARAMETER
    assert 'se3.k_rate' in refusal(capsys)


def test_integers_for_doubles_are_taken_when_exact(capsys, tmp_path):
    exact = _file(tmp_path, '/**/controller:\n  ros__parameters:\n    anfitsmc:\n'
                  '      h: [5, 5, 5, 112, 112, 112]\n')
    code, seen = start_up('controller', '-p', 'control_rate_hz:=250', '-p', 'odom_timeout_s:=1',
                          files=[*CONTROLLER_FILES, exact])
    assert code == 0, capsys.readouterr().err
    assert seen['control_rate_hz'] == 250.0 and isinstance(seen['control_rate_hz'], float)
    assert seen['odom_timeout_s'] == 1.0
    assert list(seen['anfitsmc.h']) == [5.0, 5.0, 5.0, 112.0, 112.0, 112.0]
    code, _ = start_up('controller', '-p', f'odom_timeout_s:={2 ** 53 + 1}')
    assert code == EXIT_BAD_PARAMETER
    assert 'not exactly a double' in refusal(capsys)


def test_own_command_line_wins_over_the_node_section_in_a_namespace(capsys):
    # rcl alone: the file's /**/controller section beats a plain -p, and -p controller:...
    # does not apply under a namespace. Both forms must reach the node.
    for override in ('odom_timeout_s:=0.25', 'controller:odom_timeout_s:=0.25'):
        code, seen = start_up('controller', '-r', '__ns:=/uav1', '-p', override)
        assert code == 0, capsys.readouterr().err
        assert seen['odom_timeout_s'] == 0.25, override
        # The shipped sections apply in the namespace: the vehicle and the gains are the files'.
        assert seen['vehicle.mass_kg'] == 2.0
        assert list(seen['anfitsmc.h']) == list(load_gains()['anfitsmc']['h'])


@pytest.mark.parametrize('node, override, named', [
    ('plant_sim', 'wait_for_subscribers:=two', "wait_for_subscribers = 'two'"),
    ('plant_sim', 'plant_sim:command_timeout_s:=0', 'command_timeout_s = 0'),
    ('plant_sim', 'settle_s:=.nan', 'settle_s = nan: must be finite'),
    ('plant_sim', 'lockstep:=2', 'lockstep = 2: must be true or false'),
    ('plant_sim', 'vehicle.mass:=2.0', 'vehicle.mass: unknown'),
    ('reference', 'knot_rate_hz:=abc', "knot_rate_hz = 'abc'"),
    ('reference', 'reference:start_time_s:=-1', 'start_time_s = -1'),
])
def test_plant_and_reference_refuse_bad_values(capsys, node, override, named):
    code, _ = start_up(node, '-p', override)
    assert code == EXIT_BAD_PARAMETER
    line = refusal(capsys)
    assert line.startswith(f'{node}: invalid parameter: ') and named in line, line


def test_node_keys_match_as_rcl_matches_them():
    assert node_name_matches('/**', '/uav1/controller')
    assert node_name_matches('/**/controller', '/controller')
    assert node_name_matches('/**/controller', '/uav1/a/controller')
    assert node_name_matches('/*/controller', '/uav1/controller')
    assert not node_name_matches('/*/controller', '/controller')
    assert node_name_matches('controller', '/controller')
    assert not node_name_matches('controller', '/uav1/controller')
    assert not node_name_matches('/**/controller', '/uav1/controller_2')


def test_override_values_are_typed_as_rcl_types_them():
    assert parse_value('250') == 250 and isinstance(parse_value('250'), int)
    assert parse_value('1e-3') == 1e-3 and parse_value('.5') == 0.5
    assert parse_value('1e400') == '1e400'          # strtod overflows: rcl keeps the text
    assert math.isinf(parse_value('.inf'))
    assert parse_value("'2.5'") == '2.5' and parse_value('yes') is True
    assert parse_value('[1.0, 2.0]') == [1.0, 2.0] and parse_value('[]') == []


# A value that might be written for any controller parameter: right, wrong type, out of range,
# non-finite, empty, mixed, nested.
_NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 10 ** 7),
                    st.sampled_from([0.0, 1.5, 1e-3, 1e6, 1e7, -1.0, 2.0]))
_VALUE = st.one_of(_NUMBER, st.booleans(), st.sampled_from(['abc', '', '1e400', 'pid', 'tsmc']),
                   st.lists(_NUMBER, max_size=7), st.lists(st.one_of(_NUMBER, st.text(max_size=2)),
                                                           max_size=3),
                   st.just({'x': 1.0}), st.none())
_NAMES = sorted(flatten(load_gains())) + ['odom_timeout_s', 'quaternion_norm_tolerance',
                                          'odom_future_tolerance_s', 'internals_subscribers',
                                          'anfitsmc.hh', 'pid.kk', 'vehicle.mass_kg',
                                          'vehicle.inertia_kgm2', 'odom_timeout']


@settings(max_examples=30, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(_NAMES), _VALUE, min_size=1, max_size=3))
def test_any_param_file_starts_clean_or_exits_2_naming_the_parameter(capsys, tmp_path, values):
    nested: dict = {}
    for name, value in values.items():
        node = nested
        *parents, leaf = name.split('.')
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    path = tmp_path / 'fuzz.yaml'
    path.write_text(yaml.safe_dump({'/**/controller': {'ros__parameters': nested}}))
    code, _ = start_up('controller', files=[*CONTROLLER_FILES, str(path)])
    err = capsys.readouterr().err
    assert 'Traceback' not in err, err
    if code == 0:
        return
    assert code == EXIT_BAD_PARAMETER, err
    lines = [line for line in err.splitlines() if 'invalid parameter' in line]
    assert len(lines) == 1, err
    assert lines[0].startswith('controller: invalid parameter: ')
    # The line names the parameter at fault (for a list: the list or its element).
    assert any(name.split('.')[-1] in lines[0] for name in values) or 'fuzz.yaml' in lines[0], \
        (values, lines[0])


@pytest.mark.parametrize('node, params, named', [
    ('controller', ['controller:control_rate_hz:=abc'], "control_rate_hz = 'abc'"),
    ('controller', ['anfitsmc.n:=[1,1.5,1.5,1.5,1.5,1.5]'], 'one type'),
    ('plant_sim', ['wait_for_subscribers:=two'], "wait_for_subscribers = 'two'"),
])
def test_real_executables_exit_2_with_one_line(ros_env, tmp_path, node, params, named):
    log = tmp_path / 'node.log'
    files = NODES[node][1]
    process = start(node_argv(node, files, *params), ros_env, log)
    assert process.wait(timeout=60) == EXIT_BAD_PARAMETER
    text = log.read_text()
    assert 'Traceback' not in text, text
    assert [line for line in text.splitlines() if line.strip()] == [
        line for line in text.splitlines() if line.startswith(f'{node}: invalid parameter: ')]
    assert named in text


@pytest.mark.parametrize('argv, quieted, opens_section', [
    (['node', '--ros-args', '--log-level', 'debug'], set(MIDDLEWARE_LOGGERS), False),
    # The section closed by '--': the added rules need a section of their own.
    (['node', '--ros-args', '--log-level', 'DEBUG', '--', 'tail'], set(MIDDLEWARE_LOGGERS),
     True),
    # A middleware logger the user names keeps the user's level.
    (['node', '--ros-args', '--log-level', 'debug', '--log-level', 'rcl:=debug'],
     set(MIDDLEWARE_LOGGERS) - {'rcl'}, False),
    (['node', '--ros-args', '-p', 'log_level:=debug'], set(), False),
    (['node', '--ros-args', '--log-level', 'info'], set(), False),
    # Only a --log-level inside --ros-args is rcl's.
    (['node', '--log-level', 'debug'], set(), False),
])
def test_debug_keeps_the_middleware_loggers_at_info_unless_named(argv, quieted, opens_section):
    out = quiet_middleware(argv)
    assert out[:len(argv)] == argv
    extra = out[len(argv):]
    if opens_section:
        assert extra[0] == '--ros-args'
        extra = extra[1:]
    added = {extra[i + 1].partition(':=')[0] for i in range(0, len(extra), 2)
             if extra[i] == '--log-level' and extra[i + 1].endswith(':=info')}
    assert added == quieted and len(extra) == 2 * len(quieted)
