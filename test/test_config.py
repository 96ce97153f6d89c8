# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Param-file loading without ROS: merge rules and errors that name file and key."""
import re

import pytest

from anfitsmc_ros.core import config, timebase
from anfitsmc_ros.core.config import ConfigError


def test_node_section_merges_over_wildcard(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    a: {x: 1, y: 2}\n    b: 3\n'
                    'ctl:\n  ros__parameters:\n    a: {y: 20}\n    c: 4\n')
    assert config.load_param_file(path, 'ctl') == {'a': {'x': 1, 'y': 20}, 'b': 3, 'c': 4}
    assert config.load_param_file(path, 'other') == {'a': {'x': 1, 'y': 2}, 'b': 3}


def test_missing_node_and_bad_yaml_name_the_file(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('ctl:\n  ros__parameters: {a: 1}\n')
    with pytest.raises(ConfigError, match=r'p\.yaml: plant: no section'):
        config.load_param_file(path, 'plant')
    path.write_text('ctl: [unclosed\n')
    with pytest.raises(ConfigError, match=r'p\.yaml: <file>: is not valid YAML'):
        config.load_param_file(path, 'ctl')
    path.write_text('ctl:\n  parameters: {a: 1}\n')
    with pytest.raises(ConfigError, match="ctl: must be a mapping with a 'ros__parameters'"):
        config.load_param_file(path, 'ctl')
    with pytest.raises(ConfigError, match='cannot be read'):
        config.load_yaml(tmp_path / 'absent.yaml')


def test_flatten_unflatten_round_trip():
    nested = {'anfitsmc': {'eta': [1.5, 3.0], 'epsilon': 1e-3}, 'controller_type': 'pid'}
    flat = config.flatten(nested)
    assert flat == {'anfitsmc.eta': [1.5, 3.0], 'anfitsmc.epsilon': 1e-3, 'controller_type': 'pid'}
    assert config.unflatten(flat) == nested


@pytest.mark.parametrize('value, rule', [(float('nan'), 'must be finite'),
                                         ('2', 'must be a number'),
                                         (True, 'must be a number'), (-1.0, 'must be > 0')])
def test_get_number_names_key_and_rule(value, rule):
    with pytest.raises(ConfigError, match=f'f.yaml: gain: {rule}'):
        config.get_number({'gain': value}, 'gain', 'f.yaml', positive=True)


def test_get_vector_checks_length_and_elements():
    assert config.get_vector({'v': [1, 2, 3]}, 'v', 'f', 3) == [1.0, 2.0, 3.0]
    with pytest.raises(ConfigError, match='must be a list of 3 numbers'):
        config.get_vector({'v': [1, 2]}, 'v', 'f', 3)
    with pytest.raises(ConfigError, match=r'v\[1\]: must be >= 0'):
        config.get_vector({'v': [1, -2, 3]}, 'v', 'f', 3, minimum=0.0)


def test_timebase_is_exact_in_integer_nanoseconds():
    assert timebase.control_period_ns(250.0) == 4_000_000
    assert timebase.control_period_ns(1000.0) == 1_000_000
    assert timebase.ns_to_stamp(timebase.step_time_ns(2501, 4_000_000)) == (10, 4_000_000)
    assert timebase.stamp_to_ns(10, 4_000_000) == 10_004_000_000
    with pytest.raises(ValueError, match='control rate must be > 0'):
        timebase.control_period_ns(0.0)


@pytest.mark.parametrize('value, rule', [(True, 'integer in [0, 10]'), (2.0, 'integer'),
                                         (11, 'integer in [0, 10]'), (-1, 'integer')])
def test_get_integer_refuses_bools_floats_and_out_of_range(value, rule):
    with pytest.raises(ConfigError, match=re.escape(rule)) as err:
        config.get_integer({'n': value}, 'n', 'f.yaml', 0, 10)
    assert err.value.key == 'n'
    assert config.get_integer({'n': 10}, 'n', 'f.yaml', 0, 10) == 10


def test_param_reader_falls_back_to_defaults_and_names_the_key():
    read = config.ParamReader({'mode': 'b', 'flag': 1}, 'f.yaml', {'mode': 'a', 'n': 3})
    assert read.choice('mode', ('a', 'b')) == 'b'
    assert read.integer('n', 0, 5) == 3                      # from the defaults
    with pytest.raises(ConfigError, match="one of \\('a',\\)"):
        read.choice('mode', ('a',))
    with pytest.raises(ConfigError, match='true or false') as err:
        read.flag('flag')                                    # 1 is not a YAML bool
    assert err.value.key == 'flag'
    with pytest.raises(ConfigError, match='is missing'):
        read.number('absent')


def test_node_keys_with_wildcards_apply_in_any_namespace(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters: {a: 1}\n'
                    '/**/ctl:\n  ros__parameters: {b: 2}\n'
                    '/uav1/ctl:\n  ros__parameters: {c: 3}\n')
    assert config.load_param_file(path, 'ctl') == {'a': 1, 'b': 2}
    assert config.load_param_file(path, '/uav1/ctl') == {'a': 1, 'b': 2, 'c': 3}
    assert config.load_param_file(path, '/uav2/other') == {'a': 1}
