# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Monte Carlo campaigns: file validation, reproducible draws, Dask == one process, replay."""
from __future__ import annotations

import copy
import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from anfitsmc_ros.campaign import (draw_sample, fly_case, load_campaign, sample_scenario,
                                   sample_seed, summarize, wilson_interval)
from anfitsmc_ros.campaign.spec import parse_path
from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES
from anfitsmc_ros.core.scenario import scenario_from_dict
from anfitsmc_ros.core.vehicle import load_vehicle

REPO = Path(__file__).resolve().parents[1]
CAMPAIGNS = REPO / 'config' / 'campaigns'
SMOKE = CAMPAIGNS / 'smoke.yaml'


def _cli(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'anfitsmc_ros.campaign', *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope='module')
def smoke_runs(tmp_path_factory):
    """Run the smoke campaign by the command line in this process and on two Dask workers."""
    runs = {}
    for label, workers in (('single', '0'), ('dask', '2')):
        output = tmp_path_factory.mktemp(label)
        result = _cli('--campaign', str(SMOKE), '--controller', 'all', '--workers', workers,
                      '--output', str(output), '--json')
        assert result.returncode == 0, result.stderr
        runs[label] = (output, result)
    return runs


# ----------------------------------------------------------------------------- campaign files
def test_shipped_campaigns_load_and_smoke_uses_every_distribution():
    for path in sorted(CAMPAIGNS.glob('*.yaml')):
        load_campaign(path)
    smoke = load_campaign(SMOKE)
    assert {q.distribution for q in smoke.vary} == {'uniform', 'normal', 'choice', 'fixed'}
    assert all(q.unit for q in smoke.vary)


def _set(path, value):
    def change(data):
        node = data
        for part in path[:-1]:
            node = node[part]
        node[path[-1]] = value
    return change


def _delete(path):
    def change(data):
        node = data
        for part in path[:-1]:
            node = node[part]
        del node[path[-1]]
    return change


MALFORMED = [
    ('typo at the top', _set(['sampels'], 3), 'sampels'),
    ('no vary', _delete(['vary']), 'vary'),
    ('no samples', _set(['samples'], 0), 'samples'),
    ('scenario file missing', _set(['scenario'], 'nowhere.yaml'), 'scenario'),
    ('bad override', _set(['overrides', 'model'], 'quadrotor'), 'overrides'),
    ('success typo', _set(['success', 'form_s'], 1.0), 'success.form_s'),
    ('success from a word', _set(['success', 'from_s'], 'later'), 'success.from_s'),
    ('unknown distribution', _set(['vary', 0, 'distribution'], 'beta'), 'vary[0].distribution'),
    ('uniform without high', _delete(['vary', 0, 'high']), 'vary[0].high'),
    ('uniform upside down', _set(['vary', 0, 'high'], 0.1), 'vary[0].high'),
    ('key of another distribution', _set(['vary', 0, 'std'], 1.0), 'vary[0].std'),
    ('no unit', _delete(['vary', 1, 'unit']), 'vary[1].unit'),
    ('path not in the scenario', _set(['vary', 1, 'at'], 'disturbances[3].amplitude'),
     'vary[1].at'),
    ('path unreadable', _set(['vary', 1, 'at'], 'disturbances[x].amplitude'), 'vary[1].at'),
    ('second path wrong', _set(['vary', 1, 'at'], ['disturbances[0].amplitude', 'nope']),
     'vary[1].at[1]'),
    ('choice weights too short', _set(['vary', 3, 'weights'], [1.0]), 'vary[3].weights'),
    ('choice of words', _set(['vary', 3, 'values'], ['front']), 'vary[3].values'),
    ('normal std zero', _set(['vary', 5, 'std'], 0.0), 'vary[5].std'),
    ('normal with no mass in range', _set(['vary', 5, 'low'], 1.5), 'vary[5].high'),
    ('normal far in the tail', _set(['vary', 5, 'mean'], 2.0), 'vary[5].low'),
    ('name twice', _set(['vary', 1, 'name'], 'push_onset_s'), 'vary[1].name'),
    ('name not an identifier', _set(['vary', 1, 'name'], 'Push'), 'vary[1].name'),
    ('name of an outcome', _set(['vary', 1, 'name'], 'success'), 'vary[1].name'),
    ('name of a phase column', _set(['vary', 1, 'name'], 'phase0_x_m'), 'vary[1].name'),
    ('effectiveness above 1 at the edge', _set(['vary', 4, 'high'], 1.5), 'vary[4]'),
    ('a plant that cannot hover', _set(['vary', 5], {
        'name': 'mass_scale', 'unit': '1', 'at': 'plant_vehicle.scale.mass_kg',
        'distribution': 'uniform', 'low': 1.0, 'high': 100.0}), 'vary[5]'),
    ('motor index out of range', _set(['vary', 3, 'values'], [1, 2, 3, 5]), 'vary[3]'),
    ('fault of no direction', _set(['vary', 4, 'fault'], 'sideways'), 'vary[4].fault'),
    ('gain the gains file lacks', _set(['vary', 1, 'at'], 'controller.allocation.nope'),
     'vary[1].at'),
    ('gains section without a gain', _set(['vary', 1, 'at'], 'controller.allocation'),
     'vary[1].at'),
    ('a delay the gain rule refuses at the edge',
     _set(['vary', 1, 'at'], 'controller.allocation.odometry_delay_s'), 'vary[1]'),
]


@pytest.mark.parametrize('what, change, key', MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_campaigns_are_refused_naming_file_and_key(tmp_path, what, change, key):
    data = yaml.safe_load(SMOKE.read_text())
    data['scenario'] = str(REPO / 'config' / 'scenarios' / 'motor_loss.yaml')
    if what == 'scenario file missing':
        data['scenario'] = 'nowhere.yaml'
    change(data)
    path = tmp_path / 'campaign.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.key == key, f'{what}: {err.value}'
    assert err.value.source == str(path)


def test_cli_names_the_file_and_key_and_exits_2(tmp_path):
    data = yaml.safe_load(SMOKE.read_text())
    data['scenario'] = str(REPO / 'config' / 'scenarios' / 'motor_loss.yaml')
    data['vary'][0]['distribution'] = 'beta'
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(data))
    result = _cli('--campaign', str(path), '--output', str(tmp_path / 'out'))
    assert result.returncode == 2
    assert f'{path}: vary[0].distribution: must be one of' in result.stderr


def test_paths_are_read_as_written():
    assert parse_path('disturbances[0].amplitude') == ('disturbances', 0, 'amplitude')
    assert parse_path('initial_state.position_m[2]') == ('initial_state', 'position_m', 2)
    assert parse_path('plant_vehicle.scale.mass_kg') == ('plant_vehicle', 'scale', 'mass_kg')
    for bad in ('[0].a', 'a..b', 'a.', 'a[0]b', 'a[-1]', ''):
        with pytest.raises(ValueError):
            parse_path(bad)


# ----------------------------------------------------------------------------- draws
def test_sample_seed_is_the_spawned_child():
    children = np.random.SeedSequence(42).spawn(5)
    for index, child in enumerate(children):
        mine = sample_seed(42, index)
        assert mine.generate_state(4).tolist() == child.generate_state(4).tolist()


def test_draws_follow_their_distributions():
    campaign = load_campaign(SMOKE)
    by_name = {q.name: q for q in campaign.vary}
    draws = [draw_sample(campaign, i) for i in range(2000)]
    onset = np.array([d['push_onset_s'] for d in draws])
    assert 0.8 <= onset.min() and onset.max() <= 1.6
    assert abs(onset.mean() - 1.2) < 0.02
    mass = np.array([d['mass_scale'] for d in draws])
    assert 0.9 <= mass.min() and mass.max() <= 1.1 and abs(mass.mean() - 1.0) < 0.005
    assert 0.04 < mass.std() < 0.05                   # truncated at 2 sigma: std 0.0440
    motors = [d['failed_motor'] for d in draws]
    assert set(motors) == {1, 2, 3, 4} and all(isinstance(m, int) for m in motors)
    assert abs(motors.count(1) / len(motors) - 0.4) < 0.04   # weights 2:1:1:1
    assert {d['initial_yaw_rad'] for d in draws} == {by_name['initial_yaw_rad'].params['value']}
    # Each sample is its own stream: not the same values twice.
    assert len({d['push_mps2'] for d in draws}) == len(draws)


def _integer_seed_campaign(tmp_path: Path, low, high) -> Path:
    data = yaml.safe_load(SMOKE.read_text())
    data['scenario'] = str(REPO / 'config' / 'scenarios' / 'motor_loss.yaml')
    data['overrides']['sensing'] = {'seed': 0}
    data['vary'] = [{'name': 'noise_seed', 'unit': '1', 'at': 'sensing.seed',
                     'distribution': 'integer', 'low': low, 'high': high}]
    path = tmp_path / 'seeds.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def test_integer_draws_cover_their_range_and_reach_the_scenario(tmp_path):
    campaign = load_campaign(_integer_seed_campaign(tmp_path, 3, 7))
    draws = [draw_sample(campaign, i)['noise_seed'] for i in range(500)]
    assert all(isinstance(d, int) for d in draws) and set(draws) == {3, 4, 5, 6, 7}
    # Equally likely: each of the five within 4 sigma of 100.
    assert all(abs(draws.count(v) - 100) < 36 for v in range(3, 8))
    scenario, drawn = sample_scenario(campaign, 0)
    assert scenario.sensing.seed == drawn['noise_seed'] == draws[0]
    with pytest.raises(ConfigError) as err:
        load_campaign(_integer_seed_campaign(tmp_path, 0.5, 7))
    assert err.value.key == 'vary[0].low'
    with pytest.raises(ConfigError) as err:
        load_campaign(_integer_seed_campaign(tmp_path, 7, 3))
    assert err.value.key == 'vary[0].high'


def test_a_sample_does_not_depend_on_the_sample_count_and_a_seed_changes_it():
    campaign = load_campaign(SMOKE)
    small = dataclasses.replace(campaign, samples=2)
    assert [draw_sample(small, i) for i in range(2)] == [draw_sample(campaign, i)
                                                         for i in range(2)]
    other = dataclasses.replace(campaign, seed=campaign.seed + 1)
    assert draw_sample(other, 0) != draw_sample(campaign, 0)


# ----------------------------------------------------------------------------- runs
def test_same_seed_gives_the_same_table_and_summary(tmp_path, smoke_runs):
    output, _ = smoke_runs['single']
    again = tmp_path / 'again'
    result = _cli('--campaign', str(SMOKE), '--controller', 'all', '--workers', '0',
                  '--output', str(again), '--quiet')
    assert result.returncode == 0, result.stderr
    assert (again / 'samples.csv').read_bytes() == (output / 'samples.csv').read_bytes()
    assert (again / 'summary.json').read_bytes() == (output / 'summary.json').read_bytes()
    other = tmp_path / 'other'
    result = _cli('--campaign', str(SMOKE), '--controller', 'pid', '--workers', '0',
                  '--seed', '8', '--output', str(other), '--quiet')
    table, first = pd.read_csv(other / 'samples.csv'), pd.read_csv(output / 'samples.csv')
    assert not np.array_equal(table['push_mps2'], first[first.controller == 'pid']['push_mps2'])


def test_two_dask_workers_give_the_single_process_numbers_bit_for_bit(smoke_runs):
    single, dask = smoke_runs['single'][0], smoke_runs['dask'][0]
    assert (dask / 'samples.csv').read_bytes() == (single / 'samples.csv').read_bytes()
    assert (dask / 'summary.json').read_bytes() == (single / 'summary.json').read_bytes()
    assert smoke_runs['dask'][1].stdout == smoke_runs['single'][1].stdout
    # Not a trivial equality: the flights differ from each other.
    table = pd.read_csv(single / 'samples.csv')
    assert table['rmse_position_m'].nunique() == len(table)


def test_an_external_scheduler_gives_the_same_rows(tmp_path, smoke_runs):
    import logging

    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        result = _cli('--campaign', str(SMOKE), '--controller', 'pid', '--quiet',
                      '--scheduler', cluster.scheduler_address, '--output', str(tmp_path))
    assert result.returncode == 0, result.stderr
    header, *rows = (tmp_path / 'samples.csv').read_text().splitlines()
    single = (smoke_runs['single'][0] / 'samples.csv').read_text().splitlines()
    assert header == single[0]
    assert rows == [line for line in single[1:] if line.startswith('pid,')]


def test_table_has_a_row_per_controller_and_sample_and_every_column(smoke_runs):
    campaign = load_campaign(SMOKE)
    table = pd.read_csv(smoke_runs['single'][0] / 'samples.csv')
    assert len(table) == len(CONTROLLER_TYPES) * campaign.samples
    assert list(table['controller']) == [c for c in CONTROLLER_TYPES
                                         for _ in range(campaign.samples)]
    assert list(table['sample']) == list(range(campaign.samples)) * len(CONTROLLER_TYPES)
    for quantity in campaign.vary:
        assert quantity.name in table.columns
    for column in ('success', 'diverged', 'diverged_at_s', 'phase1_rmse_position_m',
                   'phase1_max_position_error_m', 'phase1_saturation_share',
                   'phase1_chattering_roll_nm_per_s'):
        assert column in table.columns
    assert table['success'].dtype == bool and table['diverged'].dtype == bool
    # Every controller flies the same drawn cases.
    for name in CONTROLLER_TYPES[1:]:
        np.testing.assert_array_equal(table[table.controller == name]['push_mps2'],
                                      table[table.controller == 'anfitsmc']['push_mps2'])


def test_replay_flies_the_row_of_the_table(smoke_runs):
    table = pd.read_csv(smoke_runs['single'][0] / 'samples.csv')
    diverged = table[table.diverged]
    sample = int(diverged['sample'].iloc[0]) if len(diverged) else 3
    result = _cli('--campaign', str(SMOKE), '--controller', 'all', '--replay', str(sample),
                  '--json')
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert [r['controller'] for r in rows] == list(CONTROLLER_TYPES)
    for row in rows:
        expected = table[(table.controller == row['controller'])
                         & (table['sample'] == sample)].iloc[0]
        assert list(row) == list(table.columns)
        for column, value in row.items():
            if value is None:
                assert math.isnan(expected[column]), column
            else:
                assert value == expected[column], column
    text = _cli('--campaign', str(SMOKE), '--controller', 'pid', '--replay', str(sample))
    assert 'phase1_rmse_position_m' in text.stdout and f'sample {sample}' in text.stdout


def _told_delay_campaign(folder: Path) -> Path:
    """Write the smoke campaign with a drawn odometry delay the controller is told."""
    data = yaml.safe_load(SMOKE.read_text())
    data['scenario'] = str(REPO / 'config' / 'scenarios' / 'motor_loss.yaml')
    data['overrides']['sensing'] = {'delay_s': 0.0, 'seed': 1}
    data['vary'].append({'name': 'odometry_delay_s', 'unit': 's', 'distribution': 'choice',
                         'values': [0.004, 0.008, 0.012],
                         'at': ['sensing.delay_s', 'controller.allocation.odometry_delay_s']})
    path = folder / 'told.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_draws_into_the_gains_reach_the_controller_and_the_replayed_files(tmp_path):
    from anfitsmc_ros.campaign.replay import replay_case, write_case
    from anfitsmc_ros.core.controllers import load_gains
    campaign = load_campaign(_told_delay_campaign(tmp_path))
    scenario, draws = sample_scenario(campaign, 2)
    assert scenario.sensing.delay_s == draws['odometry_delay_s'] > 0.0
    gains = load_gains()
    gains['allocation']['odometry_delay_s'] = draws['odometry_delay_s']
    by_hand, _ = run_closed_loop(scenario, 'pid', load_vehicle(), gains)
    row = fly_case(campaign, 'pid', 2)
    assert row['rmse_position_m'] == float(np.sqrt(np.mean(by_hand.position_error_m() ** 2)))
    blind, _ = run_closed_loop(scenario, 'pid', load_vehicle(), load_gains())
    assert row['rmse_position_m'] != float(np.sqrt(np.mean(blind.position_error_m() ** 2)))
    # Replayed, the case carries its own gains file with the drawn delay; the scenario
    # mapping has no controller key.
    case = replay_case(campaign.source, 2)
    assert 'controller' not in case.scenario_data
    files = write_case(case, tmp_path / 'replay')
    assert load_gains(files.gains_file) == gains


def test_replay_of_a_sample_beyond_the_campaign_is_refused_naming_the_range():
    result = _cli('--campaign', str(SMOKE), '--replay', '6')
    assert result.returncode == 2
    assert '--replay 6: the campaign has samples 0..5' in result.stderr
    result = _cli('--campaign', str(SMOKE), '--controller', 'pid', '--replay', '6',
                  '--samples', '7', '--json')
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)[0]['sample'] == 6


def test_summary_has_the_documented_shape(smoke_runs):
    output, result = smoke_runs['single']
    summary = json.loads(result.stdout)
    assert summary == json.loads((output / 'summary.json').read_text())
    campaign = load_campaign(SMOKE)
    meta = summary['campaign']
    assert (meta['name'], meta['samples'], meta['seed']) == ('smoke', 6, 7)
    assert [v['name'] for v in meta['varied']] == [q.name for q in campaign.vary]
    assert all('unit' in v and 'distribution' in v for v in meta['varied'])
    table = pd.read_csv(output / 'samples.csv')
    assert set(summary['controllers']) == set(CONTROLLER_TYPES)
    # Every two laws on the same drawn cases, counted from the table itself.
    kept = {name: dict(zip(table[table.controller == name]['sample'],
                           table[table.controller == name]['success']))
            for name in CONTROLLER_TYPES}
    assert [(p['first'], p['second']) for p in summary['paired']] == [
        (a, b) for i, a in enumerate(CONTROLLER_TYPES) for b in CONTROLLER_TYPES[i + 1:]]
    for pair in summary['paired']:
        a, b = kept[pair['first']], kept[pair['second']]
        assert pair['cases'] == 6
        assert pair['only_first'] == sum(1 for s in a if a[s] and not b[s])
        assert pair['only_second'] == sum(1 for s in a if b[s] and not a[s])
    for name, result in summary['controllers'].items():
        mine = table[table.controller == name]
        assert result['samples'] == len(mine)
        assert result['success_rate'] == mine['success'].sum() / len(mine)
        assert result['success_ci95'] == list(wilson_interval(int(mine['success'].sum()),
                                                              len(mine)))
        assert len(result['phases']) == len(campaign.phases)
        flown = mine[~mine.diverged]
        for index, phase in enumerate(result['phases']):
            assert (phase['start_s'], phase['end_s']) == campaign.phases[index]
            stats = phase['rmse_position_m']
            assert set(stats) == {'p50', 'p90', 'p99', 'max'}
            values = flown[f'phase{index}_rmse_position_m']
            if len(values):
                assert stats['max'] == values.max()
                assert stats['p50'] == np.percentile(values, 50)
                assert stats['p50'] <= stats['p90'] <= stats['p99'] <= stats['max']
        worst = result['worst']
        assert len(worst) == min(5, len(mine)) and len(set(worst)) == len(worst)
        first = mine[mine['sample'] == worst[0]].iloc[0]
        if mine['diverged'].any():
            assert first['diverged']
            assert first['diverged_at_s'] == mine[mine.diverged]['diverged_at_s'].min()
        else:
            assert (first['max_position_error_after_from_m']
                    == mine['max_position_error_after_from_m'].max())


def test_success_is_the_rule_of_the_file_computed_independently(smoke_runs):
    data = yaml.safe_load(SMOKE.read_text())
    bound_m = data['success']['position_error_below_m']
    table = pd.read_csv(smoke_runs['single'][0] / 'samples.csv')
    assert table['success'].any() and not table['success'].all()   # the rule decides
    for _, row in table.iterrows():
        assert row['success'] == (not row['diverged']
                                  and row['max_position_error_after_from_m'] < bound_m)
    # Two cases re-flown here from the file and the drawn values, without the campaign code.
    for controller, sample in (('pid', 0), ('anfitsmc', 1)):
        row = table[(table.controller == controller) & (table['sample'] == sample)].iloc[0]
        scenario_data = yaml.safe_load((REPO / 'config' / 'scenarios' /
                                        'motor_loss.yaml').read_text())
        scenario_data.update(copy.deepcopy(data['overrides']))
        scenario_data['disturbances'][0].update(start_s=row['push_onset_s'],
                                                amplitude=row['push_mps2'])
        scenario_data['motor_faults'][0].update(start_s=row['motor_loss_onset_s'],
                                                motor=int(row['failed_motor']),
                                                effectiveness=row['motor_effectiveness'])
        scenario_data['plant_vehicle']['scale']['mass_kg'] = row['mass_scale']
        scenario_data['initial_state']['position_m'][0] = row['initial_x_m']
        log, diverged = run_closed_loop(scenario_from_dict(scenario_data), controller,
                                        load_vehicle())
        onset_s = min(row['push_onset_s'], row['motor_loss_onset_s'])
        errors = np.linalg.norm(log.position_desired_m - log.position_m, axis=1)
        after = errors[log.stamp_s >= onset_s]
        assert row['success_from_s'] == onset_s
        assert row['diverged'] == diverged
        assert row['max_position_error_after_from_m'] == after.max()
        assert row['success'] == (not diverged and after.max() < bound_m)


def test_a_numeric_success_start_is_used(tmp_path):
    data = yaml.safe_load(SMOKE.read_text())
    data['scenario'] = str(REPO / 'config' / 'scenarios' / 'motor_loss.yaml')
    data['success'] = {'position_error_below_m': 5.0, 'from_s': 2.0}
    path = tmp_path / 'late.yaml'
    path.write_text(yaml.safe_dump(data))
    campaign = load_campaign(path)
    row = fly_case(campaign, 'pid', 0)
    assert row['success_from_s'] == 2.0
    early = fly_case(load_campaign(SMOKE), 'pid', 0)
    assert row['max_position_error_after_from_m'] <= early['max_position_error_after_from_m']
    assert row['success']


def test_progress_bar_goes_to_stderr(smoke_runs):
    result = smoke_runs['dask'][1]
    flights = len(CONTROLLER_TYPES) * load_campaign(SMOKE).samples     # every law, every sample
    assert f'{flights}/{flights} flights' in result.stderr
    assert 'ETA' not in result.stdout


# ----------------------------------------------------------------------------- statistics
def _wilson_by_bisection(successes: int, trials: int, z: float) -> tuple[float, float]:
    """Compute the Wilson interval as defined: the p whose score test does not reject."""
    p_hat = successes / trials

    def inside(p: float) -> bool:
        return (p_hat - p) ** 2 <= z * z * p * (1.0 - p) / trials

    def edge(low: float, high: float, low_inside: bool) -> float:
        for _ in range(200):
            mid = (low + high) / 2.0
            if inside(mid) == low_inside:
                low = mid
            else:
                high = mid
        return (low + high) / 2.0
    lower = 0.0 if successes == 0 else edge(0.0, p_hat, False)
    upper = 1.0 if successes == trials else edge(p_hat, 1.0, True)
    return lower, upper


@pytest.mark.parametrize('successes, trials', [(0, 1), (0, 10), (3, 10), (5, 10), (10, 10),
                                               (1, 200), (187, 200), (50, 51)])
def test_wilson_interval_against_its_definition(successes, trials):
    low, high = wilson_interval(successes, trials)
    expected = _wilson_by_bisection(successes, trials, 1.959963984540054)
    assert low == pytest.approx(expected[0], abs=1e-12)
    assert high == pytest.approx(expected[1], abs=1e-12)


def test_wilson_interval_known_values():
    # n = 10, k = 0: the upper bound is z^2 / (n + z^2).
    z2 = 1.959963984540054 ** 2
    assert wilson_interval(0, 10) == (0.0, pytest.approx(z2 / (10 + z2), abs=1e-15))
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_summary_of_no_flown_flights_has_null_percentiles():
    campaign = dataclasses.replace(load_campaign(SMOKE), samples=1)
    row = {'controller': 'pid', 'sample': 0, **draw_sample(campaign, 0), 'success': False,
           'diverged': True, 'diverged_at_s': 0.5, 'max_position_error_after_from_m': math.nan}
    result = summarize(campaign, ['pid'], [row])['controllers']['pid']
    assert result['phases'][0]['rmse_position_m'] == {'p50': None, 'p90': None, 'p99': None,
                                                      'max': None}
    assert result['worst'] == [0] and result['diverged'] == 1
    # One sample is too few for a bin: no fault size is known to be tolerated.
    assert result['tolerated_fault'] == {'motor_effectiveness': {'value': None,
                                                                 'every_bin_passed': False}}


# ----------------------------------------------------------------------------- layering
def test_campaign_imports_only_the_core_and_itself():
    from test_import_graph import import_graph
    graph = import_graph(REPO)
    mine = {name: targets for name, targets in graph.items()
            if name.startswith('anfitsmc_ros.campaign')}
    assert mine, 'the campaign package was not found'
    outside = sorted(f'{name} imports {target}' for name, targets in mine.items()
                     for target in targets
                     if not target.startswith(('anfitsmc_ros.core', 'anfitsmc_ros.campaign')))
    assert outside == []
    for path in (REPO / 'anfitsmc_ros' / 'campaign').glob('*.py'):
        assert 'rclpy' not in path.read_text(encoding='utf-8'), path
