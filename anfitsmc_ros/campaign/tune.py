# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
r"""Robust tuning of every law by one method: CMA-ES over a training campaign, judged held out.

    python -m anfitsmc_ros.campaign.tune --controller all --popsize 6 --generations 3 \
        --train-samples 8 --seed 1 --output runs/tune

Per law, CMA-ES (``cma``) searches the parameters declared in ``config/tuning/space.yaml``
(log space, each coordinate scaled to [0, 10]) from the start gains file, with the same budget
(population size times generations) for every law. Each candidate is checked with the gain
rules (``validate_gains``; a candidate that breaks one costs :func:`invalid_cost` and is not
flown) and flies samples 0 .. N-1 of the training campaign (the same drawn cases for every
candidate). Its cost (:func:`campaign_cost`) is the 90th percentile of the position RMSE after
the first disturbance, plus a torque-chattering term, plus a penalty per lost vehicle. The best
candidate of each law is then flown on the held-out campaign (other seed, wider ranges).

Output in ``--output DIR``: ``controller_<law>.yaml`` (a complete controller param file whose
header says how it was made), ``trace_<law>.csv`` (every evaluation), ``heldout/samples.csv``
and ``heldout/summary.json`` (the campaign table and summary), ``tuning.json`` (training and
held-out costs per law). The same seed gives the same files: the flights are deterministic and
CMA-ES draws from its own seeded generator.
"""
from __future__ import annotations

import argparse
import contextlib
import copy
import dataclasses
import json
import math
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import yaml

from anfitsmc_ros.campaign.runner import (PACKAGE_ROOT, Progress, dask_client, fly_cases,
                                          write_table)
from anfitsmc_ros.campaign.spec import (Campaign, check_samples, is_controller_path,
                                        load_campaign, parse_path)
from anfitsmc_ros.campaign.summary import SUMMARY_NAME, TABLE_NAME, summarize
from anfitsmc_ros.core.config import ConfigError, config_dir, load_yaml
from anfitsmc_ros.core.controllers import (ALLOCATION, CONTROLLER_TYPES, GainError, load_gains,
                                           validate_gains)
from anfitsmc_ros.core.entry import command

#: The scaled range of every coordinate CMA-ES sees.
SCALE = 10.0
HELDOUT_DIR = 'heldout'
_PARAMETER_KEYS = ('name', 'section', 'gain', 'axes', 'low', 'high', 'choices')
_COST_KEYS = ('percentile', 'chattering_weight_m_per_nm_per_s', 'lost_penalty_m')


def default_space_path() -> Path:
    """Return ``config/tuning/space.yaml`` of the package."""
    return config_dir() / 'tuning' / 'space.yaml'


@dataclass(frozen=True)
class Parameter:
    """One searched coordinate: a value set on ``axes`` of ``section.gain``.

    Continuous (``choices`` None): log-uniform scaling of [low, high] onto [0, SCALE].
    Discrete: ``choices`` split [0, SCALE] into equal bins.
    """

    name: str
    section: str
    gain: str
    axes: tuple[int, ...] | None        # None: a scalar gain
    low: float = math.nan
    high: float = math.nan
    choices: tuple[float, ...] | None = None

    def value(self, coordinate: float) -> float:
        """Return the gain value of a scaled coordinate (clipped into [0, SCALE])."""
        u = min(max(float(coordinate), 0.0), SCALE)
        if self.choices is not None:
            index = min(int(u / SCALE * len(self.choices)), len(self.choices) - 1)
            return float(self.choices[index])
        log_low, log_high = math.log(self.low), math.log(self.high)
        return float(math.exp(log_low + u / SCALE * (log_high - log_low)))

    def coordinate(self, value: float) -> float:
        """Return the scaled coordinate of a gain value (clipped into the range)."""
        if self.choices is not None:
            nearest = min(range(len(self.choices)), key=lambda i: abs(self.choices[i] - value))
            return (nearest + 0.5) * SCALE / len(self.choices)
        if not value > 0.0:
            return 0.0
        log_low, log_high = math.log(self.low), math.log(self.high)
        u = (math.log(value) - log_low) / (log_high - log_low) * SCALE
        return min(max(u, 0.0), SCALE)

    def read(self, gains: dict) -> float:
        """Return this parameter's value in ``gains``: the geometric mean over its axes."""
        current = gains[self.section][self.gain]
        if self.axes is None:
            return float(current)
        values = [float(current[i]) for i in self.axes]
        if self.choices is not None or any(v <= 0.0 for v in values):
            return values[0]
        return float(math.exp(np.mean(np.log(values))))

    def write(self, gains: dict, value: float) -> None:
        """Set ``value`` on this parameter's axes of ``gains`` (in place)."""
        section = gains[self.section]
        if self.axes is None:
            section[self.gain] = float(value)
            return
        values = list(section[self.gain])
        for i in self.axes:
            values[i] = float(value)
        section[self.gain] = values


@dataclass(frozen=True)
class CostSpec:
    """The cost's constants (config/tuning/space.yaml ``cost:``)."""

    percentile: float = 90.0
    chattering_weight_m_per_nm_per_s: float = 1e-4
    lost_penalty_m: float = 1.0


@dataclass(frozen=True)
class SearchSpace:
    """A loaded ``space.yaml``: CMA-ES's initial step, the cost, the parameters of each law."""

    source: str
    sigma0: float
    cost: CostSpec
    laws: dict


def load_space(path: str | Path | None = None) -> SearchSpace:
    """Read and check a search-space file (default :func:`default_space_path`).

    Raises
    ------
    ConfigError
        Naming the file and the key: an unknown key or law, a gain the law does not have,
        or bounds not 0 < low < high.
    """
    path = Path(path) if path is not None else default_space_path()
    source = str(path)
    data = load_yaml(path)
    for key in data:
        if key not in ('sigma0', 'cost', 'laws'):
            raise ConfigError(source, str(key), 'unknown key (expected sigma0, cost, laws)')
    sigma0 = data.get('sigma0', 2.0)
    if not isinstance(sigma0, (int, float)) or not 0.0 < sigma0 < SCALE:
        raise ConfigError(source, 'sigma0', f'must be a number in (0, {SCALE:g}), got {sigma0!r}')
    cost_data = data.get('cost', {}) or {}
    for key in cost_data:
        if key not in _COST_KEYS:
            raise ConfigError(source, f'cost.{key}', f'unknown key ({", ".join(_COST_KEYS)})')
    cost = CostSpec(**{k: float(v) for k, v in cost_data.items()})
    if not 0.0 <= cost.percentile <= 100.0:
        raise ConfigError(source, 'cost.percentile', 'must be within 0..100')
    if cost.chattering_weight_m_per_nm_per_s < 0.0 or cost.lost_penalty_m <= 0.0:
        raise ConfigError(source, 'cost', 'the weight must be >= 0 and the penalty > 0')
    # Each law's coordinates are declared with the law (registry.Law.search); the file may
    # replace a law's list.
    from anfitsmc_ros.core.controllers import registry
    laws_data = {name: registry.search_space(name) for name in registry.names()
                 if registry.get(name).search}
    file_laws = data.get('laws', {})
    if not isinstance(file_laws, dict):
        raise ConfigError(source, 'laws', 'must map laws to their lists of parameters')
    laws_data.update(file_laws)
    laws = {}
    for law, entries in laws_data.items():
        if law not in CONTROLLER_TYPES:
            raise ConfigError(source, f'laws.{law}',
                              f'unknown law ({", ".join(CONTROLLER_TYPES)})')
        if not isinstance(entries, list) or not entries:
            raise ConfigError(source, f'laws.{law}', 'must be a non-empty list of parameters')
        laws[law] = tuple(_parameter(entry, law, f'laws.{law}[{i}]', source)
                          for i, entry in enumerate(entries))
        names = [p.name for p in laws[law]]
        if len(set(names)) != len(names):
            raise ConfigError(source, f'laws.{law}', 'parameter names must be unique')
    return SearchSpace(source, float(sigma0), cost, laws)


def _parameter(entry, law: str, key: str, source: str) -> Parameter:
    from anfitsmc_ros.core.controllers import gain_rules
    if not isinstance(entry, dict):
        raise ConfigError(source, key, 'must be a mapping')
    for name in entry:
        if name not in _PARAMETER_KEYS:
            raise ConfigError(source, f'{key}.{name}',
                              f'unknown key ({", ".join(_PARAMETER_KEYS)})')
    section = entry.get('section', law)
    if section not in (law, ALLOCATION):
        raise ConfigError(source, f'{key}.section', f'must be {law} or {ALLOCATION}')
    rules = gain_rules(section)
    gain = entry.get('gain')
    if gain not in rules:
        raise ConfigError(source, f'{key}.gain', f'{gain!r} is not a gain of {section}')
    rule = rules[gain]
    axes = entry.get('axes')
    if (axes is None) != (rule.length is None):
        raise ConfigError(source, f'{key}.axes', 'a per-axis gain needs axes, a scalar none')
    if axes is not None:
        if (not isinstance(axes, list) or not axes
                or any(not isinstance(a, int) or not 0 <= a < rule.length for a in axes)):
            raise ConfigError(source, f'{key}.axes',
                              f'must list axis indices 0..{rule.length - 1}')
        axes = tuple(axes)
    name = entry.get('name')
    if not isinstance(name, str) or not name:
        raise ConfigError(source, f'{key}.name', 'must be a non-empty string')
    if 'choices' in entry:
        choices = entry['choices']
        if not isinstance(choices, list) or len(choices) < 2:
            raise ConfigError(source, f'{key}.choices', 'must list at least two values')
        return Parameter(name, section, gain, axes, choices=tuple(float(c) for c in choices))
    low, high = entry.get('low'), entry.get('high')
    if not all(isinstance(v, (int, float)) for v in (low, high)) or not 0.0 < low < high:
        raise ConfigError(source, key, f'needs 0 < low < high, got low={low!r}, high={high!r}')
    return Parameter(name, section, gain, axes, float(low), float(high))


def candidate_gains(start: dict, parameters, coordinates) -> dict:
    """Return a copy of ``start`` with each parameter set from its scaled coordinate."""
    gains = copy.deepcopy(start)
    for parameter, u in zip(parameters, coordinates):
        parameter.write(gains, parameter.value(u))
    return gains


def campaign_cost(rows: list[dict], success_bound_m: float, cost: CostSpec) -> dict:
    """Return the tuning cost of one candidate from its campaign rows (docs/CONTROLLERS.md).

    ``cost = P(r) + w * mean(c) + penalty * lost`` with, per sample, ``r`` = the position RMSE
    from the first disturbance on if the flight met the success rule, else the success bound;
    ``c`` = the torque chattering from the first disturbance on (N*m/s), averaged over the
    successful flights (0 if none); ``lost`` = the flights that diverged or passed the bound.

    Returns
    -------
    dict
        ``cost, rmse_percentile_m, chattering_torque_nm_per_s, lost`` (floats, lost an int).
    """
    succeeded = [bool(row['success']) for row in rows]
    rmse = [float(row['rmse_position_after_from_m']) if ok else success_bound_m
            for row, ok in zip(rows, succeeded)]
    chattering = [float(row['chattering_torque_after_from_nm_per_s'])
                  for row, ok in zip(rows, succeeded) if ok]
    chattering = [c for c in chattering if math.isfinite(c)]
    lost = len(rows) - sum(succeeded)
    rmse_p = float(np.percentile(rmse, cost.percentile)) if rmse else success_bound_m
    mean_chattering = float(np.mean(chattering)) if chattering else 0.0
    total = rmse_p + cost.chattering_weight_m_per_nm_per_s * mean_chattering \
        + cost.lost_penalty_m * lost
    return {'cost': total, 'rmse_percentile_m': rmse_p,
            'chattering_torque_nm_per_s': mean_chattering, 'lost': lost}


def invalid_cost(samples: int, success_bound_m: float, cost: CostSpec) -> float:
    """Return the cost of a candidate the gain rules refuse: above any flown candidate's.

    A flown candidate costs at most the bound plus its chattering term plus ``samples``
    penalties; a refused one costs the bound plus ``samples + 1`` penalties (the chattering of
    a lost flight is not counted, so every vehicle lost costs bound + samples penalties).
    """
    return success_bound_m + cost.lost_penalty_m * (samples + 1)


@dataclass
class LawResult:
    """What tuning one law gave: its best gains and cost, and every evaluation."""

    law: str
    gains: dict
    cost: dict
    trace: list[dict]


def drawn_searched_gains(campaign: Campaign, parameters: Sequence[Parameter]) -> list[str]:
    """Say which of the campaign's draws land on a searched gain (one text each; [] if none).

    A quantity at ``controller.<section>.<gain>`` (``[i]`` for one axis) hits a parameter that
    searches that gain of that section on that axis, or on any axis when no index is given.
    """
    hits = []
    for quantity in campaign.vary:
        for text in quantity.at:
            path = parse_path(text)
            if not is_controller_path(path) or len(path) < 3:
                continue
            section, gain = path[1], path[2]
            index = path[3] if len(path) > 3 and isinstance(path[3], int) else None
            for parameter in parameters:
                if (parameter.section, parameter.gain) != (section, gain):
                    continue
                if index is None or parameter.axes is None or index in parameter.axes:
                    hits.append(f'quantity {quantity.name!r} draws into {text}, which the '
                                f'search sets ({parameter.name})')
    return hits


def tune_law(law: str, space: SearchSpace, train: Campaign, start: dict, *, popsize: int,
             generations: int, seed: int, client=None,
             log: Callable[[str], object] = lambda text: None) -> LawResult:
    """Tune one law by CMA-ES on the training campaign (module docstring).

    Parameters
    ----------
    law : str
        One of the laws of ``space``.
    space : SearchSpace
    train : Campaign
        Flown with its ``samples`` and ``seed`` for every candidate.
    start : dict
        The start gains (all sections, as :func:`load_gains` returns them).
    popsize, generations : int
        The budget: ``popsize * generations`` evaluations.
    seed : int
        CMA-ES's seed (>= 1; cma takes 0 as "seed from the clock").
    client : distributed.Client, optional
        Flies each generation's cases on its cluster; None: in this process.
    """
    import cma
    if law not in space.laws:
        raise ValueError(f'{space.source}: no search space for {law}')
    if seed < 1:
        raise ValueError(f'the seed must be >= 1 (cma reads 0 as the clock), got {seed}')
    parameters = space.laws[law]
    overridden = drawn_searched_gains(train, parameters)
    if overridden:
        raise ValueError(f"{train.source}: {overridden[0]}; a draw replaces every candidate's "
                         f'value, so the search would not move what it flies')
    x0 = [p.coordinate(p.read(start)) for p in parameters]
    bound_m = train.success.position_error_below_m
    options = {'bounds': [0.0, SCALE], 'popsize': popsize, 'seed': seed, 'verbose': -9,
               'maxiter': generations, 'tolx': 0.0, 'tolfun': 0.0, 'tolfunhist': 0.0,
               'tolstagnation': generations + 1, 'tolflatfitness': generations + 1}
    if len(parameters) == 1:
        raise ValueError(f'{law}: CMA-ES needs at least two parameters')
    strategy = cma.CMAEvolutionStrategy(x0, space.sigma0, options)
    trace: list[dict] = []
    best: LawResult | None = None
    for generation in range(generations):
        coordinates = [np.clip(np.asarray(x, dtype=float), 0.0, SCALE) for x in strategy.ask()]
        candidates = [candidate_gains(start, parameters, x) for x in coordinates]
        refusals = []
        for gains in candidates:
            try:
                validate_gains(law, gains)
                refusals.append('')
            except GainError as err:
                refusals.append(str(err))
        cases = [(law, sample, gains) for gains, refused in zip(candidates, refusals)
                 if not refused for sample in range(train.samples)]
        rows = iter(_chunks(fly_cases(train, cases, client), train.samples))
        costs = []
        for x, gains, refused in zip(coordinates, candidates, refusals):
            if refused:
                result = {'cost': invalid_cost(train.samples, bound_m, space.cost),
                          'rmse_percentile_m': math.nan,
                          'chattering_torque_nm_per_s': math.nan, 'lost': train.samples}
            else:
                result = campaign_cost(next(rows), bound_m, space.cost)
            costs.append(result['cost'])
            entry = {'law': law, 'evaluation': len(trace), 'generation': generation,
                     **result, 'refused': refused}
            entry.update({p.name: p.value(u) for p, u in zip(parameters, x)})
            trace.append(entry)
            # Strictly lower only: on a tie the earlier evaluation stays the best.
            if best is None or result['cost'] < best.cost['cost']:
                best = LawResult(law, gains, result, trace)
        strategy.tell([list(x) for x in coordinates], costs)
        log(f'{law}: generation {generation + 1}/{generations}: best {min(costs):.4f}, '
            f'so far {best.cost["cost"]:.4f}')
    return best


def _chunks(rows: list[dict], size: int):
    for index in range(0, len(rows), size):
        yield rows[index:index + size]


def trace_columns(law: str, space: SearchSpace) -> list[str]:
    """Return the columns of ``trace_<law>.csv``: bookkeeping, cost terms, parameter values."""
    return ['law', 'evaluation', 'generation', 'cost', 'rmse_percentile_m',
            'chattering_torque_nm_per_s', 'lost', 'refused'] + [p.name for p in space.laws[law]]


def _shown(path: str | Path) -> str:
    """Return ``path`` relative to the repository when inside it (files name no local root)."""
    resolved = Path(path).resolve()
    try:
        return str(resolved.relative_to(PACKAGE_ROOT))
    except ValueError:
        return str(path)


def gain_file_text(law: str, gains: dict, header: list[str]) -> str:
    """Return a complete controller param file for ``gains``, flying ``law``, with a header.

    Floats are written in their shortest round-trip form (with a decimal point, so YAML and
    ROS read doubles): the file flies bit for bit the gains the tuner flew. Lines stay within
    99 columns.
    """
    params = copy.deepcopy(gains)
    params['controller_type'] = law
    lines = [f'# {line}'.rstrip() for line in header]
    lines += ['/**/controller:', '  ros__parameters:']
    for key, value in params.items():
        if isinstance(value, dict):
            lines.append(f'    {key}:')
            lines += [_yaml_entry(name, item, '      ') for name, item in value.items()]
        else:
            lines.append(_yaml_entry(key, value, '    '))
    return '\n'.join(lines) + '\n'


def _yaml_entry(key: str, value, indent: str) -> str:
    if isinstance(value, list):
        text = f'{indent}{key}: [' + ', '.join(_yaml_scalar(v) for v in value) + ']'
        return '\n'.join(textwrap.wrap(text, width=99, subsequent_indent=indent + '  ',
                                       break_long_words=False, break_on_hyphens=False))
    return f'{indent}{key}: {_yaml_scalar(value)}'


def _yaml_scalar(value) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return yaml.safe_dump(value, default_style=None).splitlines()[0]
    text = repr(float(value))
    mantissa, _, exponent = text.partition('e')
    if exponent and '.' not in mantissa:        # YAML 1.1 reads 1e-05 as a string
        text = f'{mantissa}.0e{exponent}'
    return text


def judge(heldout: Campaign, gains_by_law: dict, client=None,
          advance: Callable[[int], None] | None = None) -> list[dict]:
    """Fly every sample of the held-out campaign with each law's gains; rows in law order."""
    cases = [(law, sample, gains) for law, gains in gains_by_law.items()
             for sample in range(heldout.samples)]
    return fly_cases(heldout, cases, client, advance)


def run(laws: list[str], space: SearchSpace, train: Campaign, heldout: Campaign, start: dict,
        output: Path, *, popsize: int, generations: int, seed: int, workers: int | None = None,
        scheduler: str | None = None, log: Callable[[str], object] = print,
        start_source: str = 'config/controller.yaml', client=None) -> dict:
    """Tune ``laws``, judge them held out and write the output folder; return ``tuning.json``.

    The cases fly on ``client`` if given, else on a cluster of ``workers`` (0: in this
    process) or ``scheduler`` for the run's length. The same arguments give the same files.
    """
    output.mkdir(parents=True, exist_ok=True)
    import cma
    results: dict[str, LawResult] = {}
    if client is not None:
        context = contextlib.nullcontext(client)
    elif scheduler is None and workers == 0:
        context = contextlib.nullcontext()
    else:
        context = dask_client(workers, scheduler)
    with context as client:
        for law in laws:
            results[law] = tune_law(law, space, train, start, popsize=popsize,
                                    generations=generations, seed=seed, client=client, log=log)
        progress = Progress(len(laws) * heldout.samples, enabled=False)
        rows = judge(heldout, {law: r.gains for law, r in results.items()}, client,
                     progress.advance)
    folder = output / HELDOUT_DIR
    folder.mkdir(exist_ok=True)
    from anfitsmc_ros.campaign.outcome import table_columns
    write_table(folder / TABLE_NAME, table_columns(heldout), rows)
    from anfitsmc_ros.core.metrics import json_safe
    summary = summarize(heldout, laws, rows)
    (folder / SUMMARY_NAME).write_text(json.dumps(json_safe(summary), indent=1,
                                                  allow_nan=False) + '\n', encoding='utf-8')
    bound_m = heldout.success.position_error_below_m
    report: dict = {'optimizer': f'CMA-ES (cma {cma.__version__})', 'seed': seed,
                    'popsize': popsize, 'generations': generations,
                    'evaluations_per_law': popsize * generations,
                    'space': _shown(space.source), 'cost': dataclasses.asdict(space.cost),
                    'train': {'file': _shown(train.source), 'samples': train.samples,
                              'seed': train.seed},
                    'heldout': {'file': _shown(heldout.source), 'samples': heldout.samples,
                                'seed': heldout.seed}, 'laws': {}}
    for law, result in results.items():
        mine = [row for row in rows if row['controller'] == law]
        judged = campaign_cost(mine, bound_m, space.cost)
        report['laws'][law] = {'train': result.cost, 'heldout': judged}
        header = textwrap.wrap(
            f'Controller node parameters: {law} gains tuned by anfitsmc_ros.campaign.tune '
            '(docs/CONTROLLERS.md, "Robust tuning"). Only the parameters named here (the '
            f'{law} section and allocation) were searched; every other value is the start '
            f'file\'s ({start_source}). Optimizer: {report["optimizer"]}, '
            f'{len(space.laws[law])} parameters in log space ({_shown(space.source)}: '
            f'{", ".join(p.name for p in space.laws[law])}); budget popsize {popsize} x '
            f'{generations} generations = {popsize * generations} evaluations; seed {seed}. '
            f'Training campaign: {_shown(train.source)}, samples 0..{train.samples - 1}, seed '
            f'{train.seed}, the same cases for every candidate. Cost: '
            f'P{space.cost.percentile:g} of the position RMSE after the first disturbance '
            f'(a lost vehicle counts the {bound_m:g} m bound) + '
            f'{space.cost.chattering_weight_m_per_nm_per_s:g} m per N*m/s of mean torque '
            f'chattering + {space.cost.lost_penalty_m:g} m per lost vehicle. Training cost '
            f'{result.cost["cost"]:.4f} ({result.cost["lost"]} lost of {train.samples}); '
            f'held-out cost {judged["cost"]:.4f} ({judged["lost"]} lost of '
            f'{heldout.samples}; {_shown(heldout.source)}, seed {heldout.seed}). Reproduce: '
            'python -m anfitsmc_ros.campaign.tune with the same options.', width=96)
        (output / f'controller_{law}.yaml').write_text(gain_file_text(law, result.gains, header),
                                                       encoding='utf-8')
        write_table(output / f'trace_{law}.csv', trace_columns(law, space), result.trace)
    (output / 'tuning.json').write_text(json.dumps(json_safe(report), indent=1,
                                                   allow_nan=False) + '\n', encoding='utf-8')
    return report


def format_report(report: dict, summary: dict) -> str:
    """Return the held-out table: per law, cost and its terms, success and its interval."""
    header = (f'{"law":9} {"train cost":>10} {"held-out cost":>13} {"P90 RMSE (m)":>12} '
              f'{"chattering":>10} {"lost":>7} {"success":>8} {"95 % CI":>13}')
    lines = [header, '-' * len(header)]
    for law, entry in report['laws'].items():
        judged = entry['heldout']
        result = summary['controllers'][law]
        low, high = result['success_ci95']
        lines.append(f'{law:9} {entry["train"]["cost"]:>10.4f} {judged["cost"]:>13.4f} '
                     f'{judged["rmse_percentile_m"]:>12.4f} '
                     f'{judged["chattering_torque_nm_per_s"]:>10.1f} '
                     f'{judged["lost"]:>3}/{result["samples"]:<3} '
                     f'{100 * result["success_rate"]:>7.0f}% {f"[{low:.2f}, {high:.2f}]":>13}')
    return '\n'.join(lines)


def _parser() -> argparse.ArgumentParser:
    campaigns = config_dir() / 'campaigns'
    parser = argparse.ArgumentParser(prog='python -m anfitsmc_ros.campaign.tune',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('--controller', default='all', choices=(*CONTROLLER_TYPES, 'all'))
    parser.add_argument('--train', default=str(campaigns / 'train.yaml'),
                        help='training campaign file')
    parser.add_argument('--heldout', default=str(campaigns / 'heldout.yaml'),
                        help='held-out campaign file')
    parser.add_argument('--space', default=None, help='search space (config/tuning/space.yaml)')
    parser.add_argument('--gains', default=None,
                        help='start gains file (default config/controller.yaml)')
    parser.add_argument('--train-samples', type=int, default=None,
                        help="training samples per candidate (default the file's)")
    parser.add_argument('--heldout-samples', type=int, default=None,
                        help="held-out samples (default the file's)")
    parser.add_argument('--popsize', type=int, default=8, help='CMA-ES population (default 8)')
    parser.add_argument('--generations', type=int, default=10, help='default 10')
    parser.add_argument('--seed', type=int, default=1, help="CMA-ES's seed, >= 1 (default 1)")
    parser.add_argument('--workers', type=int, default=None,
                        help='embedded Dask workers (default one per core; 0: this process)')
    parser.add_argument('--scheduler', default=None, help='a running Dask scheduler')
    parser.add_argument('--output', required=True, metavar='DIR')
    parser.add_argument('--quiet', action='store_true', help='no per-generation lines')
    return parser


@command('tune')
def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status (2 for a bad file or option)."""
    parser = _parser()
    args = parser.parse_args(argv)
    for name, minimum in (('popsize', 2), ('generations', 1), ('seed', 1),
                          ('train_samples', 1), ('heldout_samples', 1)):
        value = getattr(args, name)
        if value is not None and value < minimum:
            parser.error(f'--{name.replace("_", "-")} must be >= {minimum}, got {value}')
    laws = list(CONTROLLER_TYPES) if args.controller == 'all' else [args.controller]
    # Bad files exit 2, a scheduler that does not answer 1 (the command wrapper says which).
    space = load_space(args.space)
    train = _with_samples(load_campaign(args.train), args.train_samples)
    heldout = _with_samples(load_campaign(args.heldout), args.heldout_samples)
    start = load_gains(args.gains)
    start_source = _shown(args.gains) if args.gains else 'config/controller.yaml'
    report = run(laws, space, train, heldout, start, Path(args.output),
                 popsize=args.popsize, generations=args.generations, seed=args.seed,
                 workers=args.workers, scheduler=args.scheduler,
                 log=(lambda text: None) if args.quiet else
                 (lambda text: print(text, file=sys.stderr, flush=True)),
                 start_source=start_source)
    summary = json.loads((Path(args.output) / HELDOUT_DIR / SUMMARY_NAME).read_text())
    print(f'held-out campaign {heldout.name}: {heldout.samples} samples, seed {heldout.seed}; '
          f'{args.popsize} x {args.generations} evaluations per law on {train.samples} '
          f'training samples')
    print(format_report(report, summary))
    return 0


def _with_samples(campaign: Campaign, samples: int | None) -> Campaign:
    if samples is None:
        return campaign
    return dataclasses.replace(campaign, samples=check_samples(samples, 'samples'))


if __name__ == '__main__':
    sys.exit(main())
