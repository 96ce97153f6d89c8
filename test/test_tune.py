# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The robust tuner (anfitsmc_ros.campaign.tune) on a tiny budget.

A 2-sample training campaign of 1.5 s flights (train.yaml with its onsets moved into the
flight) and 3 x 2 evaluations: the cost against the campaign command's own table, determinism
of the whole output, a refused candidate penalised, the written gain file loaded and flown, and
the held-out draws disjoint from the training ones.
"""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from anfitsmc_ros.campaign import draw_sample, load_campaign
from anfitsmc_ros.campaign import tune, tuning_space
from anfitsmc_ros.campaign.spec import campaign_from_dict, is_controller_path, parse_path
from anfitsmc_ros.core.config import load_yaml
from anfitsmc_ros.core.controllers import load_gains

REPO = Path(__file__).resolve().parents[1]
TRAIN = REPO / 'config' / 'campaigns' / 'train.yaml'
HELDOUT = REPO / 'config' / 'campaigns' / 'heldout.yaml'
LAW = 'pid'
POPSIZE, GENERATIONS = 3, 2


def tiny_campaign_data(path: Path, samples: int = 2) -> dict:
    """``path``'s campaign cut to 1.5 s with the disturbance and motor-loss onsets inside.

    Without the plant family's lag, drag and sensing: six evaluations on so short a flight
    tell the tuner's mechanics, not how well it copes with a noisy, delayed plant.
    """
    data = load_yaml(path)
    for key in ('plant', 'sensing'):
        del data['overrides'][key]
    data['vary'] = [q for q in data['vary']
                    if not any(str(at).startswith(('plant.', 'sensing.', 'controller.'))
                               for at in (q['at'] if isinstance(q['at'], list) else [q['at']]))]
    data['overrides']['duration_s'] = 1.5
    data['overrides']['phases'] = [[0.0, 0.5], [0.5, 1.5]]
    for quantity in data['vary']:
        if quantity['name'] in ('disturbance_onset_s', 'motor_loss_onset_s'):
            quantity['low'], quantity['high'] = 0.3, 0.6
    data['samples'] = samples
    return data


def tiny(path: Path, samples: int = 2):
    return campaign_from_dict(tiny_campaign_data(path, samples), path)


def write_tiny(path: Path, folder: Path) -> Path:
    data = tiny_campaign_data(path)
    data['scenario'] = str((path.parent / data['scenario']).resolve())
    out = folder / path.name
    out.write_text(yaml.safe_dump(data, sort_keys=False), encoding='utf-8')
    return out


def run_tiny(output: Path, seed: int = 1) -> dict:
    return tune.run([LAW], tune.load_space(), tiny(TRAIN), tiny(HELDOUT), load_gains(), output,
                    popsize=POPSIZE, generations=GENERATIONS, seed=seed, workers=0)


@pytest.fixture(scope='module')
def tuned(tmp_path_factory) -> Path:
    output = tmp_path_factory.mktemp('tune')
    run_tiny(output)
    return output


def test_the_search_space_covers_every_law_with_the_robust_options():
    space = tune.load_space()
    assert set(space.laws) == {'anfitsmc', 'tsmc', 'ftsmc', 'pid', 'se3'}
    names = {p.name for p in space.laws['anfitsmc']}
    assert {'eta_attitude', 'sigma_leakage', 'adaptation_deadzone'} <= names
    # One controller file serves the four laws: none may tune the allocation they share.
    for law, parameters in space.laws.items():
        assert all(p.section == law for p in parameters), law
    for parameter in space.laws['anfitsmc']:
        if parameter.choices is None:       # log scaling: the ends map onto the bounds
            assert math.isclose(parameter.value(0.0), parameter.low)
            assert math.isclose(parameter.value(tune.SCALE), parameter.high)
            middle = parameter.value(tune.SCALE / 2)
            assert math.isclose(middle, math.sqrt(parameter.low * parameter.high))


def test_the_cost_equals_an_independent_computation_from_the_campaign_table(tmp_path, tuned):
    # The campaign command flies the tuned gain file on the training cases and writes its own
    # table; the cost is recomputed from that CSV with pandas, by the documented formula.
    campaign_file = write_tiny(TRAIN, tmp_path)
    gains_file = tuned / f'controller_{LAW}.yaml'
    data = load_yaml(campaign_file)
    data['gains'] = str(gains_file)
    campaign_file.write_text(yaml.safe_dump(data, sort_keys=False), encoding='utf-8')
    result = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.campaign', '--campaign',
                             str(campaign_file), '--controller', LAW, '--workers', '0',
                             '--quiet', '--output', str(tmp_path / 'mc')],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    table = pd.read_csv(tmp_path / 'mc' / 'samples.csv')
    space = tune.load_space()
    bound_m = data['success']['position_error_below_m']
    ok = table['success'].to_numpy()
    r = np.where(ok, table['rmse_position_after_from_m'], bound_m)
    c = table['chattering_torque_after_from_nm_per_s'][ok]
    expected = (np.percentile(r, space.cost.percentile)
                + space.cost.chattering_weight_m_per_nm_per_s * (c.mean() if ok.any() else 0.0)
                + space.cost.lost_penalty_m * int((~ok).sum()))
    trace = pd.read_csv(tuned / f'trace_{LAW}.csv')
    best = trace['cost'].min()
    assert best == pytest.approx(expected, rel=1e-12, abs=1e-12)
    # The chattering column itself: total variation of U2..U4 per second after the onset.
    assert (table['chattering_torque_after_from_nm_per_s'] > 0).all()


def test_the_same_seed_gives_the_same_files_and_another_seed_other_candidates(tmp_path, tuned):
    again = tmp_path / 'again'
    run_tiny(again)
    for name in (f'controller_{LAW}.yaml', f'trace_{LAW}.csv', 'tuning.json',
                 'heldout/samples.csv', 'heldout/summary.json'):
        assert (again / name).read_bytes() == (tuned / name).read_bytes(), name
    other = tmp_path / 'other'
    run_tiny(other, seed=2)
    assert (other / f'trace_{LAW}.csv').read_bytes() != (tuned / f'trace_{LAW}.csv').read_bytes()


def test_a_candidate_breaking_a_gain_rule_is_penalised_not_raised(tmp_path):
    # q/p searched up to 1.5 while the rule is 0 < q/p < 1: the upper half of the range is
    # refused; every refused candidate costs invalid_cost and none of them is flown.
    space_data = load_yaml(tuning_space.default_space_path())
    space_data['laws'] = {'tsmc': [
        {'name': 'q_over_p', 'gain': 'q_over_p', 'axes': [0, 1, 2, 3, 4, 5], 'low': 0.9,
         'high': 1.5},
        {'name': 'k_position', 'gain': 'k', 'axes': [0, 1, 2], 'low': 4.0, 'high': 16.0}]}
    space_file = tmp_path / 'space.yaml'
    space_file.write_text(yaml.safe_dump(space_data), encoding='utf-8')
    space = tune.load_space(space_file)
    train = tiny(TRAIN)
    result = tune.tune_law('tsmc', space, train, load_gains(), popsize=4, generations=2, seed=3)
    refused = [e for e in result.trace if e['refused']]
    flown = [e for e in result.trace if not e['refused']]
    assert refused and flown
    bound_m = train.success.position_error_below_m
    penalty = tune.invalid_cost(train.samples, bound_m, space.cost)
    for entry in refused:
        assert entry['q_over_p'] >= 1.0 and 'q_over_p' in entry['refused']
        assert entry['cost'] == penalty
    assert all(e['q_over_p'] < 1.0 and e['cost'] < penalty for e in flown)
    assert result.gains['tsmc']['q_over_p'][0] < 1.0


def test_the_written_gain_file_loads_and_flies(tuned):
    from anfitsmc_ros.core.batch import run_closed_loop
    from anfitsmc_ros.core.scenario import load_scenario
    path = tuned / f'controller_{LAW}.yaml'
    text = path.read_text(encoding='utf-8')
    assert 'CMA-ES' in text and 'seed 1' in text and 'config/campaigns/train.yaml' in text
    assert all(len(line) <= 99 for line in text.splitlines())
    gains = load_gains(path)
    assert gains['controller_type'] == LAW
    trace = pd.read_csv(tuned / f'trace_{LAW}.csv')
    best = trace.loc[trace['cost'].idxmin()]
    assert gains[LAW]['kp'][0] == best['kp_position']
    assert gains[LAW]['kd'][5] == best['kd_yaw']
    assert len(trace) == POPSIZE * GENERATIONS
    scenario = load_scenario(REPO / 'config' / 'scenarios' / 'hover.yaml')
    log, diverged = run_closed_loop(scenario, LAW, None, gains)
    assert not diverged and len(log) > 0
    # Hover starts 1 m off its point: the tuned law must bring the vehicle there.
    assert float(np.max(log.position_error_m()[log.stamp_s >= log.stamp_s[-1] - 1.0])) < 0.1


def test_the_heldout_summary_has_the_campaign_shape_and_its_own_draws(tuned):
    import json
    summary = json.loads((tuned / 'heldout' / 'summary.json').read_text())
    assert summary['campaign']['name'] == 'heldout'
    assert summary['campaign']['controllers'] == [LAW]
    result = summary['controllers'][LAW]
    assert {'samples', 'successes', 'success_rate', 'success_ci95', 'diverged', 'phases',
            'worst'} <= set(result)
    table = pd.read_csv(tuned / 'heldout' / 'samples.csv')
    heldout = tiny(HELDOUT)
    for sample in range(heldout.samples):
        drawn = draw_sample(heldout, sample)
        assert table.loc[sample, 'push_mps2'] == drawn['push_mps2']


def test_the_heldout_campaign_draws_other_values_from_wider_ranges():
    train, heldout = load_campaign(TRAIN), load_campaign(HELDOUT)
    assert train.seed != heldout.seed
    # The same world is drawn (every quantity with a scenario path); what the controller is
    # told differs: training is blind, judging tells the delay and a believed motor lag.

    def world(campaign):
        return [q.name for q in campaign.vary
                if not all(is_controller_path(parse_path(at)) for at in q.at)]
    assert world(train) == world(heldout)
    told = [q for q in heldout.vary if q.name not in world(heldout)]
    assert [q.name for q in told] == ['believed_motor_time_constant_s']
    assert not any(is_controller_path(parse_path(at)) for q in train.vary for at in q.at)
    continuous = [q.name for q in train.vary if q.distribution == 'uniform']
    seen = {(name, draw_sample(train, i)[name]) for i in range(train.samples)
            for name in continuous}
    for i in range(heldout.samples):
        drawn = draw_sample(heldout, i)
        assert not any((name, drawn[name]) in seen for name in continuous), i
    held_out = {q.name: q for q in heldout.vary}
    for a in train.vary:
        b = held_out[a.name]
        if a.distribution == 'uniform':
            assert b.params['low'] <= a.params['low'] and b.params['high'] >= a.params['high']
            assert (b.params['low'], b.params['high']) != (a.params['low'], a.params['high'])


def test_a_cluster_gives_the_same_trace_as_this_process_over_generations():
    # Each generation scatters the campaign again: a repeated scatter of equal data must not
    # lose the previous generation's key (it did with hashed keys: "lost dependencies").
    from anfitsmc_ros.campaign.runner import dask_client
    space, train, start = tune.load_space(), tiny(TRAIN), load_gains()
    local = tune.tune_law(LAW, space, train, start, popsize=2, generations=3, seed=5)
    with dask_client(1) as client:
        remote = tune.tune_law(LAW, space, train, start, popsize=2, generations=3, seed=5,
                               client=client)
    assert remote.trace == local.trace


@pytest.mark.parametrize('at, hit', [
    ('controller.pid.kp[4]', True),        # kp on roll, pitch, yaw is searched as one group
    ('controller.pid.kp[5]', True),        # yaw's kp, a group of its own
    ('controller.pid.ki[4]', False),       # only the position axes' ki are searched
    ('controller.pid.kd[0]', True),
    ('controller.allocation.heading_lead_s', False),    # nothing in allocation is searched
])
def test_a_draw_into_a_searched_gain_is_refused_before_any_flight(at, hit):
    # The draw would replace every candidate's value: the search would move nothing it flies.
    data = tiny_campaign_data(TRAIN)
    data['vary'].append({'name': 'drawn_gain', 'unit': '1', 'at': at, 'distribution': 'fixed',
                         'value': 0.03 if 'allocation' in at else 5.0})
    train = campaign_from_dict(data, TRAIN)
    parameters = tune.load_space().laws[LAW]
    hits = tune.drawn_searched_gains(train, parameters)
    assert bool(hits) == hit
    if hit:
        with pytest.raises(ValueError, match=r"'drawn_gain' draws into .*searches|the search"):
            tune.tune_law(LAW, tune.load_space(), train, load_gains(), popsize=POPSIZE,
                          generations=GENERATIONS, seed=1)
