# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The campaign report: figures from a real campaign table, its numbers, the rules, bad tables."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.campaign import load_campaign
from anfitsmc_ros.campaign.summary import (MIN_BIN_SAMPLES, bin_members, binned_success,
                                           quantity_bins, tolerated_fault)
from test_campaign import _wilson_by_bisection

REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / 'config' / 'campaigns' / 'smoke.yaml'
#: 20 samples: 4 equal-count bins of 5 per continuous quantity, one bin per failed motor.
SAMPLES = 20
Z_95 = 1.959963984540054


def _run(module: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', module, *args], cwd=REPO, capture_output=True,
                          text=True, timeout=600)


@pytest.fixture(scope='module')
def campaign_run(tmp_path_factory):
    """Run a real small campaign; the campaign command draws its report itself."""
    output = tmp_path_factory.mktemp('campaign')
    result = _run('anfitsmc_ros.campaign', '--campaign', str(SMOKE), '--controller', 'all',
                  '--samples', str(SAMPLES), '--workers', '0', '--output', str(output))
    assert result.returncode == 0, result.stderr
    return output, result


def _drawn_quantities() -> list[str]:
    """Return the smoke campaign's quantities that take more than one value (a figure each)."""
    return [q.name for q in load_campaign(SMOKE).vary if q.distribution != 'fixed']


def _markdown_tables(text: str) -> dict[str, list[dict]]:
    """Map each ``##``/``###`` heading of the report to the rows of the table under it."""
    tables: dict[str, list[dict]] = {}
    heading, header = None, None
    for line in text.splitlines():
        if line.startswith('#'):
            heading, header = line.lstrip('#').strip(), None
        elif line.startswith('|') and not line.startswith('|---'):
            cells = [c.strip() for c in line.strip('|').split('|')]
            if header is None:
                header = cells
            else:
                tables.setdefault(heading, []).append(dict(zip(header, cells)))
    return tables


# ----------------------------------------------------------------------------- figures
def test_a_campaign_run_draws_valid_png_figures_with_a_progress_bar(campaign_run):
    output, result = campaign_run
    names = [f'success_{name}.png' for name in _drawn_quantities()] + ['rmse_position.png']
    assert sorted(p.name for p in output.glob('*.png')) == sorted(names)
    for name in names:
        image = matplotlib.image.imread(output / name)
        assert image.ndim == 3 and image.shape[0] > 200 and image.shape[1] > 200, name
        assert np.ptp(image[..., :3]) > 0.5, f'{name} is blank'
    assert f'{len(names)}/{len(names)} figures' in result.stderr
    assert 'report: ' in result.stdout and 'campaign_report.md' in result.stdout
    text = (output / 'campaign_report.md').read_text()
    for name in names:
        assert f'`{name}`' in text


def test_the_report_command_redraws_the_same_report_elsewhere(campaign_run, tmp_path):
    output, _ = campaign_run
    result = _run('anfitsmc_ros.campaign.report', '--table', str(output / 'samples.csv'),
                  '--output', str(tmp_path / 'again'), '--quiet')
    assert result.returncode == 0, result.stderr
    assert result.stderr == ''
    assert ((tmp_path / 'again' / 'campaign_report.md').read_text()
            == (output / 'campaign_report.md').read_text())
    assert len(list((tmp_path / 'again').glob('*.png'))) == len(_drawn_quantities()) + 1


def test_no_report_draws_nothing(tmp_path):
    result = _run('anfitsmc_ros.campaign', '--campaign', str(SMOKE), '--controller', 'pid',
                  '--samples', '2', '--workers', '0', '--output', str(tmp_path), '--quiet',
                  '--no-report')
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['samples.csv', 'summary.json']


# ----------------------------------------------------------------------------- numbers
def _bins_by_pandas(values: pd.Series) -> list[tuple[float, float]]:
    """Bin as documented, written with pandas instead of the report's code."""
    distinct = np.sort(values.unique())
    if len(distinct) <= 10 and len(values) >= MIN_BIN_SAMPLES * len(distinct):
        return [(v, v) for v in distinct]
    count = min(10, len(values) // MIN_BIN_SAMPLES)
    _, edges = pd.qcut(values, count, retbins=True, duplicates='drop')
    return list(zip(edges[:-1], edges[1:]))


def test_report_numbers_equal_an_independent_computation_from_the_csv(campaign_run):
    output, _ = campaign_run
    table = pd.read_csv(output / 'samples.csv')
    tables = _markdown_tables((output / 'campaign_report.md').read_text())
    samples = table[table.controller == 'pid'].set_index('sample')

    overall = tables['Success per controller']
    assert [r['controller'] for r in overall] == list(table.controller.unique())
    for row in overall:
        mine = table[table.controller == row['controller']]
        successes = int(mine.success.sum())
        assert int(row['flights']) == len(mine) and int(row['successes']) == successes
        assert int(row['lost']) == int(mine.diverged.sum())
        low, high = _wilson_by_bisection(successes, len(mine), Z_95)
        assert_allclose([float(row['success rate']), float(row['Wilson 95 % low']),
                         float(row['Wilson 95 % high'])],
                        [successes / len(mine), low, high], atol=5e-5)

    campaign = load_campaign(SMOKE)
    checked_bins = 0
    for quantity in campaign.vary:
        if quantity.distribution == 'fixed':
            assert not any(h.startswith(quantity.name) for h in tables)
            continue
        rows = tables[f'{quantity.name} ({quantity.unit})']
        bins = _bins_by_pandas(samples[quantity.name])
        assert len(rows) == len(bins) * table.controller.nunique()
        for row in rows:
            low, high = bins[int(row['bin'])]
            assert_allclose([float(row['low']), float(row['high'])], [low, high], rtol=1e-5)
            mine = table[table.controller == row['controller']]
            values = mine[quantity.name]
            if low == high:
                inside = values == low
            elif int(row['bin']) == len(bins) - 1:
                inside = (values >= low) & (values <= high)
            else:
                inside = (values >= low) & (values < high)
            count, successes = int(inside.sum()), int(mine.success[inside].sum())
            assert (int(row['flights']), int(row['successes'])) == (count, successes)
            assert row['drawn'] == ('yes' if count >= 5 else 'no')
            wilson = _wilson_by_bisection(successes, count, Z_95)
            assert_allclose([float(row['success rate']), float(row['Wilson 95 % low']),
                             float(row['Wilson 95 % high'])],
                            [successes / count, *wilson], atol=5e-5)
            checked_bins += 1
    assert checked_bins > 50

    rmse_rows = tables['Position RMSE per phase (m)']
    assert len(rmse_rows) == 2 * table.controller.nunique()
    for row in rmse_rows:
        mine = table[table.controller == row['controller']]
        flown = mine[~mine.diverged][row['column']]
        assert (int(row['flights']), int(row['lost'])) == (len(flown), int(mine.diverged.sum()))
        expected = [flown.min(), *flown.quantile([0.25, 0.5, 0.75]), flown.max()]
        assert_allclose([float(row[k]) for k in ('min', 'p25', 'median', 'p75', 'max')],
                        expected, rtol=1e-5)
    # The laws differ here (a test that cannot tell them apart would prove little).
    assert len({(r['column'], r['median']) for r in rmse_rows}) == len(rmse_rows)


def test_tolerated_fault_in_the_summary_the_report_and_by_hand_agree(campaign_run):
    output, _ = campaign_run
    summary = json.loads((output / 'summary.json').read_text())
    table = pd.read_csv(output / 'samples.csv')
    varied = {v['name']: v for v in summary['campaign']['varied']}
    assert varied['motor_effectiveness']['fault'] == 'decreasing'
    assert varied['push_mps2']['fault'] is None
    rows = {r['controller']: r for r in
            _markdown_tables((output / 'campaign_report.md').read_text())
            ['Tolerated fault at 90 % success']}
    bins = _bins_by_pandas(table[table.controller == 'pid'].set_index('sample')
                           ['motor_effectiveness'])
    values = set()
    for name, result in summary['controllers'].items():
        tolerated = result['tolerated_fault']['motor_effectiveness']
        mine = table[table.controller == name]
        expected = None
        # Walk down from the healthy (highest) bin while every bin keeps >= 90 % success.
        for index in reversed(range(len(bins))):
            low, high = bins[index]
            last = index == len(bins) - 1
            inside = (mine.motor_effectiveness >= low) & (
                (mine.motor_effectiveness <= high) if last else (mine.motor_effectiveness < high))
            if inside.sum() < 5 or mine.success[inside].mean() < 0.9:
                break
            expected = low
        if expected is None:
            assert tolerated['value'] is None and rows[name]['tolerated'] == 'n/a'
        else:
            assert_allclose(tolerated['value'], expected, rtol=1e-12)
            assert_allclose(float(rows[name]['tolerated']), expected, rtol=1e-5)
        assert rows[name]['every bin passed'] == ('yes' if tolerated['every_bin_passed']
                                                  else 'no')
        values.add(tolerated['value'])
    assert len(values) > 1, 'every law tolerates the same: the check would prove little'


def test_the_reports_paired_table_is_the_summarys_and_the_tables(campaign_run):
    output, _ = campaign_run
    summary = json.loads((output / 'summary.json').read_text())
    table = pd.read_csv(output / 'samples.csv')
    rows = _markdown_tables((output / 'campaign_report.md').read_text())['Paired: the same cases']
    assert [(r['first'], r['second'], int(r['cases']), int(r['kept only by the first']),
             int(r['kept only by the second'])) for r in rows] == \
        [(p['first'], p['second'], p['cases'], p['only_first'], p['only_second'])
         for p in summary['paired']]
    kept = table.pivot(index='sample', columns='controller', values='success')
    for pair in summary['paired']:
        a, b = kept[pair['first']], kept[pair['second']]
        assert pair['only_first'] == int((a & ~b).sum())
        assert pair['only_second'] == int((b & ~a).sum())


# ----------------------------------------------------------------------------- the rules
def test_binning_rule_on_known_values():
    # Equal counts between quantiles: 20 values, 4 bins of 5 (numpy's linear quantiles).
    assert_allclose(quantity_bins(np.arange(20.0)),
                    [(0.0, 4.75), (4.75, 9.5), (9.5, 14.25), (14.25, 19.0)])
    masks = bin_members(np.arange(20.0), quantity_bins(np.arange(20.0)))
    assert [int(m.sum()) for m in masks] == [5, 5, 5, 5]
    assert masks[-1][19] and not masks[0][5]            # [low, high), the last one closed
    # At most 10 bins however many samples.
    assert len(quantity_bins(np.linspace(0.0, 1.0, 500))) == 10
    # Few distinct values with >= 5 samples each on average: one bin per value.
    assert quantity_bins([1] * 10 + [2] * 10) == [(1.0, 1.0), (2.0, 2.0)]
    assert quantity_bins([3] * 5) == [(3.0, 3.0)]
    # Too few samples per value for that: quantile bins (here one, 8 // 5).
    assert quantity_bins([1, 1, 2, 2, 3, 3, 4, 4]) == [(1.0, 4.0)]
    # Fewer than 5 samples: no bin.
    assert quantity_bins([1.0, 2.0, 3.0, 4.0]) == []
    # Repeated quantile edges are merged: 12 zeros and 1..8 give [0, 3.25), [3.25, 8].
    assert_allclose(quantity_bins([0.0] * 12 + list(range(1, 9))), [(0.0, 3.25), (3.25, 8.0)])


def test_binned_success_counts_and_marks_small_bins():
    rows = [{'controller': 'pid', 'sample': i, 'x': float(v), 'success': ok}
            for i, (v, ok) in enumerate([(0, True)] * 6 + [(1, False)] * 3 + [(2, True)] * 6
                                        + [(2, False)] * 2)]
    bins = quantity_bins([r['x'] for r in rows])
    assert bins == [(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)]
    result = binned_success(rows, 'x', bins)
    assert [(b['samples'], b['successes'], b['drawn']) for b in result] == [
        (6, 6, True), (3, 0, False), (8, 6, True)]
    assert_allclose(result[2]['success_rate'], 0.75)
    assert_allclose(result[2]['success_ci95'], _wilson_by_bisection(6, 8, Z_95), atol=1e-12)
    # A small bin stops the walk: from the top, 2 fails (75 %); from the bottom, 1 is small.
    assert tolerated_fault(result, 'increasing') == {'value': 0.0, 'every_bin_passed': False}
    assert tolerated_fault(result, 'decreasing') == {'value': None, 'every_bin_passed': False}


def _hundred(failures_per_bin: list[int]) -> list[dict]:
    """100 samples x = 0..99 (10 bins of 10: [0, 9.9), [9.9, 19.8), ...), failures placed."""
    rows = []
    for index in range(10):
        for j in range(10):
            rows.append({'controller': 'pid', 'sample': 10 * index + j,
                         'x': float(10 * index + j), 'success': j >= failures_per_bin[index]})
    return rows


def test_tolerated_fault_rule_on_known_answers():
    bins = quantity_bins(np.arange(100.0))
    assert_allclose([b[0] for b in bins], 9.9 * np.arange(10))
    # Growing with x: bins 0..2 keep >= 90 % (9/10 counts), bin 3 has 8/10: up to its low edge.
    rows = _hundred([1, 0, 1, 2, 0, 0, 0, 0, 0, 0])
    result = tolerated_fault(binned_success(rows, 'x', bins), 'increasing')
    assert result['every_bin_passed'] is False
    assert_allclose(result['value'], 29.7)
    # Growing as x falls: from the top, bins 9..4 pass, bin 3 fails: down to bin 4's low edge.
    result = tolerated_fault(binned_success(rows, 'x', bins), 'decreasing')
    assert_allclose(result['value'], 39.6)
    # Every bin passes: the largest drawn size, flagged as a lower bound.
    everything = tolerated_fault(binned_success(_hundred([1] * 10), 'x', bins), 'increasing')
    assert everything['every_bin_passed'] is True
    assert_allclose(everything['value'], 99.0)
    # The first bin already fails: nothing tolerated.
    assert tolerated_fault(binned_success(_hundred([2] + [0] * 9), 'x', bins),
                           'increasing') == {'value': None, 'every_bin_passed': False}
    with pytest.raises(ValueError, match='sideways'):
        tolerated_fault([], 'sideways')


# ----------------------------------------------------------------------------- bad tables
def _edit_table(source: Path, target: Path, change) -> Path:
    lines = source.read_text().splitlines()
    rows = [line.split(',') for line in lines]
    change(rows)
    target.write_text('\n'.join(','.join(r) for r in rows) + '\n')
    return target


def _drop(name: str):
    def change(rows):
        index = rows[0].index(name)
        for row in rows:
            del row[index]
    return change


def _replace(name: str, line: int, text: str):
    def change(rows):
        rows[line - 1][rows[0].index(name)] = text
    return change


BAD_TABLES = [
    ('missing diverged', _drop('diverged'), 'missing column diverged'),
    ('missing phase RMSE', _drop('phase0_rmse_position_m'),
     'missing column phase0_rmse_position_m'),
    ('text in a metric', _replace('phase1_rmse_position_m', 3, 'fast'),
     "line 3: column phase1_rmse_position_m: 'fast' is not a number"),
    ('text in a drawn value', _replace('push_mps2', 7, '1,5'),
     'line 7: 33 values for 32 columns'),
    ('no drawn value', _replace('mass_scale', 4, 'nan'),
     'line 4: column mass_scale: a drawn value must be finite'),
    ('success not a boolean', _replace('success', 2, 'yes'),
     "line 2: column success: 'yes' is not True or False"),
    ('sample not an integer', _replace('sample', 5, '2.5'),
     "line 5: column sample: '2.5' is not an integer"),
]


@pytest.mark.parametrize('what, change, message', BAD_TABLES, ids=[b[0] for b in BAD_TABLES])
def test_a_bad_table_exits_2_naming_the_column(campaign_run, tmp_path, what, change, message):
    output, _ = campaign_run
    header = (output / 'samples.csv').read_text().splitlines()[0].split(',')
    if what == 'text in a drawn value':
        message = message.replace('33', str(len(header) + 1)).replace('32', str(len(header)))
    table = _edit_table(output / 'samples.csv', tmp_path / 'samples.csv', change)
    result = _run('anfitsmc_ros.campaign.report', '--table', str(table), '--quiet')
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and str(table) in result.stderr
    assert re.match(r'campaign\.report: error: ', result.stderr)
    assert not list(tmp_path.glob('*.png')) and not (tmp_path / 'campaign_report.md').exists()


def test_a_missing_table_exits_2(tmp_path):
    result = _run('anfitsmc_ros.campaign.report', '--table', str(tmp_path / 'none.csv'))
    assert result.returncode == 2 and 'none.csv' in result.stderr
