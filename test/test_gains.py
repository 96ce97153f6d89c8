# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Gains: the shipped file is valid and holds Table 2.

Invalid values are refused with the parameter and the rule named, by the same rules the ROS node
uses.
"""
from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
import yaml

from anfitsmc_ros.core.config import ConfigError, config_dir, load_param_file
from anfitsmc_ros.core.controllers import (CONTROLLER_TYPES, GainError, default_gains_path,
                                           gain_rules, load_gains, make_controller,
                                           validate_gains)
from anfitsmc_ros.core.vehicle import load_vehicle

TABLE_2 = {
    'eta': [1.5, 1.5, 1.5, 3, 3, 3],
    'mu': [2, 2, 2, 2.5, 2.5, 2.5],
    'p': [1.5, 1.5, 1.5, 1.6, 1.6, 1.6],
    'n': [1.45, 1.45, 1.45, 1.52, 1.52, 1.52],
    'gamma': [0.4, 2, 0.5, 0.05, 0.01, 0.01],
    'lambda': [1.2, 1.2, 1.5, 0.01, 0.01, 0.01],
    'b': [0.02] * 6,
    'h': [5, 5, 5, 7, 7, 7],
}


def test_table2_file_is_valid_and_anfitsmc_is_table_2():
    gains = load_gains(config_dir() / 'controller_table2.yaml')
    assert gains['controller_type'] == 'anfitsmc'
    for key, values in TABLE_2.items():
        assert gains['anfitsmc'][key] == [float(v) for v in values], key
    assert gains['anfitsmc']['k_max'] == [1.0, 1.0, 1.0, 0.1, 0.1, 0.1]
    assert gains['anfitsmc']['sigma_max'] == [50.0] * 6
    assert gains['anfitsmc']['epsilon'] == 1e-3
    assert gains['allocation']['tilt_max_deg'] == 35.0
    assert gains['allocation']['filter_natural_frequency_radps'] == 40.0
    assert gains['allocation']['filter_damping'] == 0.9
    for name in CONTROLLER_TYPES:
        validate_gains(name, gains)


def test_shipped_file_is_valid_and_keeps_what_was_not_searched():
    shipped, table2 = load_gains(), load_gains(config_dir() / 'controller_table2.yaml')
    assert shipped['controller_type'] == 'anfitsmc'
    for name in CONTROLLER_TYPES:
        validate_gains(name, shipped)
    # The tuner searched eta, mu, h, lambda and the robust options; the rest is Table 2's.
    for key in ('p', 'n', 'gamma', 'b', 'k_max', 'sigma_max', 'epsilon'):
        assert shipped['anfitsmc'][key] == table2['anfitsmc'][key], key
    # The allocation is Table 2's but for the prediction's belief about the motors, which acts
    # only with a delay (and the shipped delay is 0), and the heading lead, chosen after the
    # tuning on the stuck-motor campaign; Table 2's file keeps the paper's 0.
    chosen_after = ('motor_time_constant_s', 'heading_lead_s')
    assert {k: v for k, v in shipped['allocation'].items() if k not in chosen_after} == \
        {k: v for k, v in table2['allocation'].items() if k not in chosen_after}
    assert shipped['allocation']['odometry_delay_s'] == 0.0
    assert shipped['allocation']['heading_lead_s'] == 0.03
    assert table2['allocation']['heading_lead_s'] == 0.0


def test_every_parameter_in_the_file_has_a_rule_and_every_rule_a_parameter():
    raw = load_param_file(default_gains_path(), 'controller')
    for section in (*CONTROLLER_TYPES, 'allocation'):
        rules = gain_rules(section)
        required = {key for key, rule in rules.items() if rule.default is None}
        # Optional parameters (robust adaptation, anti-windup mode) may be absent: they then
        # take their default, the paper's behaviour.
        assert required <= set(raw[section]) <= set(rules), section
        for key, rule in rules.items():
            assert rule.description
            if key not in raw[section]:
                continue
            value = raw[section][key]
            # Doubles only, so ROS sees one type per parameter.
            values = value if isinstance(value, list) else [value]
            assert all(isinstance(v, float) for v in values), (section, key)


@pytest.mark.parametrize('section, key, value, named, rule', [
    ('anfitsmc', 'n', [1.45, 1.45, 1.45, 2.0, 1.52, 1.52], 'anfitsmc.n[3]', '1 < n < 2'),
    ('anfitsmc', 'n', [1.0, 1.45, 1.45, 1.52, 1.52, 1.52], 'anfitsmc.n[0]', '1 < n < 2'),
    ('anfitsmc', 'p', [1.5, 1.5, 1.5, 1.6, 2.0, 1.6], 'anfitsmc.p[4]', '1 < p < 2'),
    ('anfitsmc', 'p', [1.5, 1.4, 1.5, 1.6, 1.6, 1.6], 'anfitsmc.n[1]', 'n < p'),
    ('anfitsmc', 'p', [1.5, 1.45, 1.5, 1.6, 1.6, 1.6], 'anfitsmc.n[1]', 'n < p'),
    ('anfitsmc', 'eta', [1.5, -1.5, 1.5, 3, 3, 3], 'anfitsmc.eta[1]', 'eta > 0'),
    ('anfitsmc', 'h', [5, 5, 0.0, 7, 7, 7], 'anfitsmc.h[2]', 'h > 0'),
    ('anfitsmc', 'h', [1e300, 5, 5, 7, 7, 7], 'anfitsmc.h[0]', 'at most 1e+06'),
    ('pid', 'kp', [22.4, 22.4, 22.4, 1920.0, -2e6, 480.0], 'pid.kp[4]', 'at most 1e+06'),
    ('anfitsmc', 'gamma', [0.4, 2, 0.5, -0.05, 0.01, 0.01], 'anfitsmc.gamma[3]', 'gamma >= 0'),
    ('anfitsmc', 'mu', [2, 2, 2, 2.5, math.nan, 2.5], 'anfitsmc.mu[4]', 'finite'),
    ('anfitsmc', 'b', [0.02, 0.02, math.inf, 0.02, 0.02, 0.02], 'anfitsmc.b[2]', 'finite'),
    ('anfitsmc', 'b', [0.02] * 5, 'anfitsmc.b', 'list of 6'),
    ('anfitsmc', 'b', 0.02, 'anfitsmc.b', 'list of 6'),
    ('anfitsmc', 'epsilon', 0.0, 'anfitsmc.epsilon', 'epsilon > 0'),
    ('anfitsmc', 'epsilon', 'small', 'anfitsmc.epsilon', 'must be a number'),
    ('anfitsmc', 'k_hat_initial', [2.0, 0, 0, 0, 0, 0], 'anfitsmc.k_hat_initial[0]',
     'k_hat_initial <= k_max'),
    ('tsmc', 'q_over_p', [0.6, 0.6, 1.0, 0.6, 0.6, 0.6], 'tsmc.q_over_p[2]',
     '0 < q_over_p < 1'),
    ('ftsmc', 'r', [0.5, 0.5, 0.5, 0.5, 0.5, 0.0], 'ftsmc.r[5]', '0 < r < 1'),
    ('pid', 'kd', [4, 4, 4, 40, True, 20], 'pid.kd[4]', 'must be a number'),
    ('allocation', 'tilt_max_deg', 95.0, 'allocation.tilt_max_deg', '0 < tilt_max_deg < 90'),
])
def test_invalid_gain_is_refused_naming_parameter_and_rule(section, key, value, named, rule):
    gains = copy.deepcopy(load_gains())
    gains[section][key] = value
    law = section if section != 'allocation' else 'anfitsmc'
    with pytest.raises(GainError) as err:
        validate_gains(law, gains)
    assert named in str(err.value)
    assert rule in str(err.value)
    # The controller refuses to be built from them too.
    with pytest.raises(GainError):
        make_controller(law, load_vehicle(), gains, 0.004)


def test_unknown_and_missing_keys_and_sections_are_refused():
    gains = copy.deepcopy(load_gains())
    gains['anfitsmc']['etta'] = [1.0] * 6
    with pytest.raises(GainError, match=r'anfitsmc\.etta: unknown gain'):
        validate_gains('anfitsmc', gains)
    gains = copy.deepcopy(load_gains())
    del gains['pid']['ki']
    with pytest.raises(GainError, match=r'pid\.ki: missing'):
        validate_gains('pid', gains)
    gains = copy.deepcopy(load_gains())
    del gains['allocation']
    with pytest.raises(GainError, match='allocation: missing section'):
        validate_gains('tsmc', gains)
    with pytest.raises(GainError, match='controller_type'):
        validate_gains('lqr', load_gains())
    with pytest.raises(GainError, match='controller_type'):
        make_controller('lqr', load_vehicle(), load_gains(), 0.004)


def test_bad_control_period_is_refused():
    for dt in (0.0, -0.004, math.nan):
        with pytest.raises(ValueError, match='dt_s'):
            make_controller('anfitsmc', load_vehicle(), load_gains(), dt)


def test_a_bad_file_fails_at_load_naming_file_and_parameter(tmp_path: Path):
    data = yaml.safe_load(default_gains_path().read_text())
    data['/**/controller']['ros__parameters']['ftsmc']['k1'][2] = -5.0
    bad = tmp_path / 'controller.yaml'
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as err:
        load_gains(bad)
    assert str(bad) in str(err.value)
    assert 'ftsmc.k1[2]' in str(err.value) and 'k1 > 0' in str(err.value)
    data['/**/controller']['ros__parameters']['ftsmc']['k1'][2] = 5.0
    del data['/**/controller']['ros__parameters']['pid']
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match='pid'):
        load_gains(bad)


def test_rules_accept_their_boundaries_as_stated():
    rules = gain_rules('anfitsmc')
    assert rules['n'].text() == '1 < n < 2'
    assert rules['gamma'].text() == 'gamma >= 0'
    assert rules['gamma'].check('anfitsmc.gamma', [0.0] * 6) == [0.0] * 6
    with pytest.raises(GainError):
        rules['n'].check('anfitsmc.n', [2.0] * 6)
    assert rules['n'].check('anfitsmc.n', [1.999] * 6) == [1.999] * 6


def test_optional_gains_default_to_the_paper_and_are_checked_when_given():
    gains = load_gains(config_dir() / 'controller_table2.yaml')
    # Absent from config/controller_table2.yaml (Table 2): filled in as off.
    assert gains['anfitsmc']['sigma_leakage'] == [0.0] * 6
    assert gains['anfitsmc']['k_leakage'] == [0.0] * 6
    assert gains['anfitsmc']['adaptation_deadzone'] == [0.0] * 6
    assert gains['allocation']['anti_windup_per_channel'] is False
    assert gain_rules('allocation')['anti_windup_per_channel'].text() == \
        'anti_windup_per_channel: true or false'
    for section, key, value, named in (
            ('anfitsmc', 'sigma_leakage', [0.0, 0.0, 0.0, -0.1, 0.0, 0.0],
             'anfitsmc.sigma_leakage[3]'),
            ('anfitsmc', 'adaptation_deadzone', [0.0] * 5, 'anfitsmc.adaptation_deadzone'),
            ('allocation', 'anti_windup_per_channel', 0.5, 'allocation.anti_windup_per_channel'),
            ('allocation', 'anti_windup_per_channel', 'true',
             'allocation.anti_windup_per_channel')):
        bad = copy.deepcopy(gains)
        bad[section][key] = value
        with pytest.raises(GainError, match=named.replace('[', r'\[').replace(']', r'\]')):
            validate_gains('anfitsmc', bad)


def test_a_gain_change_restarts_only_what_the_changed_gains_rules_name():
    from anfitsmc_ros.core.controllers import restarted_states
    before = load_gains()
    after = copy.deepcopy(before)
    after['anfitsmc']['eta'][1] *= 2.0            # carries over
    after['anfitsmc']['k_hat_initial'][4] = 0.01  # re-seeds k_hat on pitch
    after['allocation']['odometry_delay_s'] = 0.02
    assert restarted_states('anfitsmc', validate_gains('anfitsmc', before),
                            validate_gains('anfitsmc', after)) == {'k_hat': (4,),
                                                                   'prediction': ()}
    after = copy.deepcopy(before)
    after['pid']['ki'][0] += 1.0
    after['pid']['kp'][2] += 1.0
    assert restarted_states('pid', validate_gains('pid', before),
                            validate_gains('pid', after)) == {'integral': (0,)}


def test_carry_over_keeps_the_states_and_restarts_the_named_channels():
    gains = load_gains()
    old = make_controller('anfitsmc', load_vehicle(), gains, 0.004)
    old.integral[:] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    old.k_hat[:] = [0.01] * 6
    old.sigma_hat[:] = [0.2] * 6
    changed = copy.deepcopy(gains)
    changed['anfitsmc']['sigma_hat_initial'][3] = 0.7
    new = make_controller('anfitsmc', load_vehicle(), changed, 0.004)
    new.carry_over(old, {'sigma_hat': (3,)})
    assert new.integral == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    assert new.k_hat == [0.01] * 6
    assert new.sigma_hat == [0.2, 0.2, 0.2, 0.7, 0.2, 0.2]
    with pytest.raises(ValueError, match='another law starts afresh'):
        make_controller('pid', load_vehicle(), gains, 0.004).carry_over(old, {})


def test_a_rule_restarting_an_unknown_state_is_refused_and_the_docs_list_the_rules():
    from anfitsmc_ros.core.controllers.gains import restarts_table
    from anfitsmc_ros.core.controllers.rules import per_axis
    with pytest.raises(GainError, match=r"restarts \['k_tilde'\]"):
        per_axis('g', 'a gain', restarts=('k_tilde',))
    text = (Path(__file__).resolve().parents[1] / 'docs' / 'CONTROLLERS.md').read_text()
    assert restarts_table() in text


@pytest.mark.parametrize('value, taken', [(True, True), (False, False), (1.0, True),
                                          (0.0, False), (1, True)])
def test_the_anti_windup_switch_is_a_flag_and_its_old_spelling_is_read_as_one(value, taken):
    gains = load_gains()
    gains['allocation']['anti_windup_per_channel'] = value
    assert validate_gains('anfitsmc', gains)['allocation']['anti_windup_per_channel'] is taken
    # The kernel sees the same number the old double gave it: flights are unchanged.
    controller = make_controller('anfitsmc', load_vehicle(), gains, 0.004)
    assert controller.kernel_args()[1]['anti_windup_per_channel'][0] == float(taken)
