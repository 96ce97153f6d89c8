# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The paired comparison of two laws on the same cases (campaign.summary, campaign.paired)."""
from __future__ import annotations

import itertools
import json

import pandas as pd
import pytest

from anfitsmc_ros.campaign import paired
from anfitsmc_ros.campaign.summary import mcnemar_p_value, paired_comparison


def _p_by_enumeration(only_first: int, only_second: int) -> float:
    """P(a split at least as uneven as this one) when each discordant case is a fair coin."""
    n = only_first + only_second
    observed = abs(only_first - n / 2)
    splits = [sum(flips) for flips in itertools.product((0, 1), repeat=n)]
    return sum(1 for k in splits if abs(k - n / 2) >= observed) / len(splits)


@pytest.mark.parametrize('only_first, only_second', [(0, 0), (1, 0), (3, 3), (5, 0), (7, 2),
                                                     (2, 9), (10, 1), (6, 5)])
def test_mcnemar_p_value_is_the_exact_two_sided_binomial_test(only_first, only_second):
    assert mcnemar_p_value(only_first, only_second) == pytest.approx(
        _p_by_enumeration(only_first, only_second), rel=1e-12)


def test_paired_counts_only_the_cases_both_flew_and_keeps_tables_apart():
    rows = []
    # Table 0: samples 0..3; table 1 reuses the sample ids (another campaign's cases).
    outcomes = {('a', 0): [True, True, False, True], ('b', 0): [True, False, False, False],
                ('a', 1): [False, True], ('b', 1): [True, True]}
    for (law, table), kept in outcomes.items():
        rows += [{'controller': law, 'sample': i, 'success': ok, 'table': table}
                 for i, ok in enumerate(kept)]
    rows.append({'controller': 'a', 'sample': 9, 'success': True, 'table': 1})  # b never flew
    (pair,) = paired_comparison(rows, ['a', 'b'])
    assert pair == {'first': 'a', 'second': 'b', 'cases': 6, 'only_first': 2,
                    'only_second': 1, 'p_value': mcnemar_p_value(2, 1)}


def test_the_command_pools_tables_and_names_a_bad_one(tmp_path, capsys):
    paths = []
    for index, (anfitsmc, pid) in enumerate([([1, 1, 1, 0], [1, 0, 0, 0]), ([1, 1], [0, 1])]):
        frame = pd.DataFrame({'controller': ['anfitsmc'] * len(anfitsmc) + ['pid'] * len(pid),
                              'sample': list(range(len(anfitsmc))) + list(range(len(pid))),
                              'success': [bool(v) for v in anfitsmc + pid]})
        paths.append(tmp_path / f'samples{index}.csv')
        frame.to_csv(paths[-1], index=False)
    assert paired.main([str(p) for p in paths] + ['--json']) == 0
    (pair,) = json.loads(capsys.readouterr().out)
    assert (pair['first'], pair['second'], pair['cases']) == ('anfitsmc', 'pid', 6)
    assert (pair['only_first'], pair['only_second']) == (3, 0)
    assert paired.main([str(paths[0])]) == 0
    assert 'anfitsmc vs pid: 2 vehicles kept only by anfitsmc, 0 only by pid, of 4 cases' in \
        capsys.readouterr().out
    bad = tmp_path / 'bad.csv'
    bad.write_text('controller,sample\nanfitsmc,0\n')
    assert paired.main([str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and 'success' in err
