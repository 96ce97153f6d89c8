# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The campaign report: success rate against each drawn quantity and the RMSE spread, per law.

    python -m anfitsmc_ros.campaign.report --table runs/campaign/samples.csv [--output DIR]

The table it reads and the figures it writes: docs/CAMPAIGNS.md, "The report".
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use('Agg')   # files only: no display in CI or on a cluster's login node
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from anfitsmc_ros.campaign.columns import PHASE_PREFIX, phase_column  # noqa: E402
from anfitsmc_ros.campaign.runner import Progress  # noqa: E402
from anfitsmc_ros.campaign.summary import (MIN_BIN_SAMPLES, SUMMARY_NAME,  # noqa: E402
                                           TOLERATED_SUCCESS, binned_success,
                                           paired_comparison, quantity_bins, sample_values,
                                           tolerated_faults, wilson_interval)
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES  # noqa: E402
from anfitsmc_ros.core.entry import command  # noqa: E402

REPORT_NAME = 'campaign_report.md'
RMSE_FIGURE = 'rmse_position.png'
FIGURE_DPI = 110
#: One colour per law: matplotlib's default cycle in CONTROLLER_TYPES order, the colours the
#: flight report's comparison gives the laws when ``fly --controller all`` flies them in order.
CONTROLLER_COLORS = {name: f'C{index}' for index, name in enumerate(CONTROLLER_TYPES)}
#: Columns every table must have (the varied quantities sit between ``sample`` and ``success``).
REQUIRED_COLUMNS = ('controller', 'sample', 'success', 'diverged')
_BOOLEANS = {'True': True, 'False': False}
_RMSE_SUFFIX = 'rmse_position_m'


class TableError(ValueError):
    """A campaign table that cannot be reported: the message names the file and the column."""


# --- reading ----------------------------------------------------------------------------------

def read_table(path: str | Path) -> tuple[list[str], list[dict]]:
    """Read a campaign table: return its header and its rows (numbers as floats).

    ``controller`` stays a string, ``sample`` becomes an int, ``success`` and ``diverged``
    booleans, every other column a float (``nan`` included).

    Raises
    ------
    TableError
        The file is empty, a required column (:data:`REQUIRED_COLUMNS`, at least one
        ``phase{i}_rmse_position_m``) is missing, a row has the wrong number of cells, or a
        value is not what its column holds; the message names the file, the line and the
        column.
    """
    path = Path(path)
    try:
        with path.open(encoding='utf-8', newline='') as stream:
            lines = list(csv.reader(stream))
    except OSError as err:
        raise TableError(f'{path}: cannot read the table ({err.strerror})') from err
    except (UnicodeDecodeError, csv.Error) as err:   # a binary file named as the table
        raise TableError(f'{path}: not a CSV text table ({err})') from err
    if not lines:
        raise TableError(f'{path}: empty file, expected a header line')
    header = lines[0]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise TableError(f'{path}: missing column {", ".join(missing)}')
    if header.index('sample') > header.index('success'):
        raise TableError(f'{path}: column sample must come before success')
    if not phase_columns(header):
        raise TableError(f'{path}: missing column {phase_column(0, _RMSE_SUFFIX)} '
                         '(no per-phase position RMSE)')
    varied = varied_columns(header)
    rows = []
    for number, cells in enumerate(lines[1:], start=2):
        if not cells:
            continue
        if len(cells) != len(header):
            raise TableError(f'{path}: line {number}: {len(cells)} values for '
                             f'{len(header)} columns')
        row = {column: _cell(path, number, column, text)
               for column, text in zip(header, cells)}
        for column in varied:
            if not math.isfinite(row[column]):
                raise TableError(f'{path}: line {number}: column {column}: a drawn value '
                                 f'must be finite, got {row[column]!r}')
        rows.append(row)
    if not rows:
        raise TableError(f'{path}: no rows')
    return header, rows


def _cell(path: Path, number: int, column: str, text: str):
    if column == 'controller':
        if not text:
            raise TableError(f'{path}: line {number}: column controller is empty')
        return text
    if column in ('success', 'diverged'):
        if text not in _BOOLEANS:
            raise TableError(f'{path}: line {number}: column {column}: {text!r} is not True '
                             'or False')
        return _BOOLEANS[text]
    try:
        value = int(text) if column == 'sample' else float(text)
    except ValueError:
        kind = 'an integer' if column == 'sample' else 'a number'
        raise TableError(f'{path}: line {number}: column {column}: {text!r} is not '
                         f'{kind}') from None
    return value


def varied_columns(header: list[str]) -> list[str]:
    """Return the drawn quantities of a table header: the columns between sample and success."""
    return header[header.index('sample') + 1:header.index('success')]


def phase_columns(header: list[str]) -> list[str]:
    """Return the ``phase{i}_rmse_position_m`` columns of a header, in phase order."""
    columns = []
    while phase_column(len(columns), _RMSE_SUFFIX) in header:
        columns.append(phase_column(len(columns), _RMSE_SUFFIX))
    return columns


def read_summary(table_path: Path) -> dict | None:
    """Return the ``summary.json`` beside the table, or None when there is none."""
    path = table_path.parent / SUMMARY_NAME
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding='utf-8'))
    except json.JSONDecodeError as err:
        raise TableError(f'{path}: not JSON ({err})') from err


# --- numbers ----------------------------------------------------------------------------------

def report_numbers(header: list[str], rows: list[dict], summary: dict | None = None) -> dict:
    """Return every number the report draws, from the table's rows.

    Returns
    -------
    dict
        ``{'controllers': [names, table order], 'overall': {name: {samples, successes,
        success_rate, success_ci95, lost}}, 'quantities': [{name, unit, fault, bins:
        [(low, high)], binned: {controller: binned_success(...)}}], 'faults': {quantity:
        'increasing' or 'decreasing'} (from the summary), 'tolerated':
        {controller: {quantity: {value, every_bin_passed}}}, 'phases': [{column, start_s,
        end_s, last, per: {controller: {flights, lost, min, p25, p50, p75, max}}}]}``. A quantity
        that takes one value only (``fixed``) has no bins and no figure.
    """
    controllers = list(dict.fromkeys(row['controller'] for row in rows))
    varied = {v['name']: v for v in (summary or {}).get('campaign', {}).get('varied', [])}
    by_controller = {name: [row for row in rows if row['controller'] == name]
                     for name in controllers}
    overall = {}
    for name, mine in by_controller.items():
        successes = sum(1 for row in mine if row['success'])
        overall[name] = {'samples': len(mine), 'successes': successes,
                         'success_rate': successes / len(mine),
                         'success_ci95': list(wilson_interval(successes, len(mine))),
                         'lost': sum(1 for row in mine if row['diverged'])}
    quantities = []
    faults = {}
    for column in varied_columns(header):
        values = sample_values(rows, column)
        meta = varied.get(column, {})
        if meta.get('fault') is not None:
            faults[column] = meta['fault']
        if np.unique(values).size < 2:
            continue
        bins = quantity_bins(values)
        quantities.append({'name': column, 'unit': meta.get('unit', ''),
                           'fault': meta.get('fault'), 'bins': bins,
                           'binned': {name: binned_success(mine, column, bins)
                                      for name, mine in by_controller.items()}})
    phase_times = _phase_times(summary)
    phases = []
    columns = phase_columns(header)
    for index, column in enumerate(columns):
        per = {}
        for name, mine in by_controller.items():
            # The summary's percentiles are over the flights that did not diverge; the same
            # flights here, the lost ones counted apart instead of drawn as infinite errors.
            values = np.array([row[column] for row in mine if not row['diverged']], dtype=float)
            per[name] = {'flights': int(values.size), 'lost': overall[name]['lost'],
                         **_box_stats(values)}
        start_s, end_s = phase_times[index] if index < len(phase_times) else (None, None)
        phases.append({'column': column, 'start_s': start_s, 'end_s': end_s,
                       'last': index == len(columns) - 1, 'per': per})
    return {'controllers': controllers, 'overall': overall, 'quantities': quantities,
            'faults': faults, 'tolerated': tolerated_faults(rows, controllers, faults),
            'phases': phases, 'paired': paired_comparison(rows, controllers)}


def _phase_times(summary: dict | None) -> list[tuple[float, float]]:
    for result in (summary or {}).get('controllers', {}).values():
        return [(p['start_s'], p['end_s']) for p in result.get('phases', [])]
    return []


def _box_stats(values: np.ndarray) -> dict:
    """Min, quartiles and max (numpy's linear percentiles): what the box plot draws."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return {'min': None, 'p25': None, 'p50': None, 'p75': None, 'max': None}
    p25, p50, p75 = np.percentile(finite, [25.0, 50.0, 75.0])
    return {'min': float(finite.min()), 'p25': float(p25), 'p50': float(p50),
            'p75': float(p75), 'max': float(finite.max())}


# --- figures ----------------------------------------------------------------------------------

def controller_color(name: str, controllers: list[str]) -> str:
    """Return the colour of a law: its :data:`CONTROLLER_COLORS` entry, else a free one."""
    if name in CONTROLLER_COLORS:
        return CONTROLLER_COLORS[name]
    others = [c for c in controllers if c not in CONTROLLER_COLORS]
    return f'C{len(CONTROLLER_COLORS) + others.index(name)}'


def _label(quantity: dict) -> str:
    return f'{quantity["name"]} ({quantity["unit"]})' if quantity['unit'] else quantity['name']


def success_figure(quantity: dict, numbers: dict, path: Path) -> Path:
    """Draw the success rate against one quantity's bins, per law, with Wilson 95 % bars."""
    controllers = numbers['controllers']
    bins = quantity['bins']
    fig, ax = plt.subplots(figsize=(8.0, 4.8), layout='constrained')
    widths = [high - low for low, high in bins if high > low]
    # Laws side by side inside a bin, so that their error bars do not hide each other.
    dodge = 0.12 * (min(widths) if widths else _spacing(bins)) / max(len(controllers), 1)
    for index, (low, high) in enumerate(bins):
        if high > low and index % 2:    # every other bin shaded: where a bin starts and ends
            ax.axvspan(low, high, color='0.5', alpha=0.08, linewidth=0)
    discrete = all(low == high for low, high in bins)
    for k, name in enumerate(controllers):
        binned = quantity['binned'][name]
        offset = (k - (len(controllers) - 1) / 2.0) * dodge
        x = np.array([(b['low'] + b['high']) / 2.0 for b in binned]) + offset
        # NaN where a bin is not drawn: the line breaks there instead of bridging the gap.
        rate = np.array([b['success_rate'] if b['drawn'] else math.nan for b in binned],
                        dtype=float)
        low = np.array([b['success_ci95'][0] for b in binned])
        high = np.array([b['success_ci95'][1] for b in binned])
        drawn = np.isfinite(rate)
        # Clipped at 0: at 0 % or 100 % the interval's closed form meets the rate only to
        # within a rounding error, on either side.
        errors = np.maximum(0.0, np.vstack([rate - low, high - rate])[:, drawn])
        color = controller_color(name, controllers)
        label = name
        tolerated = numbers['tolerated'].get(name, {}).get(quantity['name'])
        if tolerated is not None:
            label += f': tolerated {_tolerated_text(tolerated, quantity["fault"])}'
            if tolerated['value'] is not None:
                ax.axvline(tolerated['value'], color=color, linestyle='--', linewidth=1.0)
        if not discrete:    # a line between the bins of a continuous quantity only
            ax.plot(x, rate, '-', color=color, linewidth=1.0, alpha=0.7)
        ax.errorbar(x[drawn], rate[drawn], yerr=errors, fmt='o', color=color, capsize=3,
                    markersize=4, label=label)
    if discrete:
        ax.set_xticks([low for low, _ in bins])
    ax.axhline(TOLERATED_SUCCESS, color='0.4', linestyle=':', linewidth=1.0)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel(_label(quantity))
    ax.set_ylabel('success rate')
    ax.grid(True, alpha=0.3)
    ax.set_title(f'Success rate against {quantity["name"]}: Wilson 95 % intervals; bins with '
                 f'< {MIN_BIN_SAMPLES} samples not drawn', fontsize=9)
    ax.legend(fontsize=8, loc='best')
    return _save(fig, path)


def _spacing(bins: list[tuple[float, float]]) -> float:
    centres = sorted({low for low, _ in bins})
    gaps = np.diff(centres)
    return float(gaps.min()) if gaps.size else 1.0


def rmse_figure(numbers: dict, rows: list[dict], path: Path) -> Path:
    """Box plots of the per-phase position RMSE per law (min, quartiles, max); lost apart."""
    controllers = numbers['controllers']
    phases = numbers['phases']
    fig, axes = plt.subplots(1, len(phases), figsize=(3.2 * len(phases) + 1.5, 4.6),
                             squeeze=False, layout='constrained')
    for ax, phase in zip(axes[0], phases):
        data, labels = [], []
        for name in controllers:
            values = np.array([row[phase['column']] for row in rows
                               if row['controller'] == name and not row['diverged']], float)
            data.append(values[np.isfinite(values)])
            labels.append(f'{name}\n{phase["per"][name]["lost"]} lost')
        drawn = [i for i, values in enumerate(data) if values.size]
        boxes = ax.boxplot([data[i] for i in drawn], positions=[i + 1 for i in drawn],
                           whis=(0.0, 100.0), patch_artist=True, widths=0.6,
                           medianprops={'color': 'k'})
        for box, i in zip(boxes['boxes'], drawn):
            box.set_facecolor(controller_color(controllers[i], controllers))
            box.set_alpha(0.6)
        ax.set_xticks(range(1, len(controllers) + 1), labels, fontsize=8)
        ax.set_xlim(0.4, len(controllers) + 0.6)
        ax.set_title(_phase_text(phase), fontsize=9)
        ax.grid(True, axis='y', alpha=0.3)
    axes[0, 0].set_ylabel('position RMSE (m)')
    fig.suptitle('Position RMSE per phase over the flights not lost (box: quartiles, '
                 'whiskers: min and max)\nlost vehicles counted under each law', fontsize=9)
    return _save(fig, path)


def _phase_text(phase: dict) -> str:
    if phase['start_s'] is None:
        return phase['column'].split('_', 1)[0].replace(PHASE_PREFIX, 'phase ')
    # Phases are [start, end) except the last, which is closed (core.metrics).
    closing = ']' if phase['last'] else ')'
    return f'[{phase["start_s"]:g}, {phase["end_s"]:g}{closing} s'


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)
    return path


# --- the Markdown -----------------------------------------------------------------------------

def _num(value, pattern: str = '{:.6g}') -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return 'n/a'
    return pattern.format(value)


def _rate(value) -> str:
    """Format a share in [0, 1] with four decimals (drops the Wilson bounds' 1e-17 noise)."""
    return _num(value, '{:.4f}')


def _tolerated_text(tolerated: dict, fault: str) -> str:
    if tolerated['value'] is None:
        return f'none (the first bin is below {TOLERATED_SUCCESS:.0%})'
    text = f'{"up to" if fault == "increasing" else "down to"} {_num(tolerated["value"])}'
    return text + (' (every bin passed)' if tolerated['every_bin_passed'] else '')


def report_markdown(numbers: dict, figures: list[Path], table_path: Path,
                    summary: dict | None) -> str:
    """Return ``campaign_report.md``: the figures and every number they show."""
    meta = (summary or {}).get('campaign', {})
    title = meta.get('name', table_path.stem)
    lines = [f'# Campaign report: {title}', '',
             f'Table `{table_path}`: {len(numbers["controllers"])} controllers, '
             f'{max(o["samples"] for o in numbers["overall"].values())} samples each.']
    rule = meta.get('success')
    if rule:
        start = rule['from_s'] if isinstance(rule['from_s'], str) else f'{rule["from_s"]:g} s'
        lines.append(f'Success: no divergence and position error below '
                     f'{rule["position_error_below_m"]:g} m from {start}.')
    lines += ['', '## Figures', '']
    described = {q['name']: q for q in numbers['quantities']}
    for path in figures:
        if path.name == RMSE_FIGURE:
            text = ('position RMSE per phase, one box per law (quartiles, whiskers at min and '
                    'max) over the flights not lost; the lost vehicles are counted under '
                    'each box')
        else:
            quantity = described[path.stem.removeprefix('success_')]
            text = (f'success rate against {_label(quantity)}, per law, binned, with the '
                    'Wilson 95 % interval; dotted: 90 %; dashed: the tolerated fault')
        lines.append(f'- `{path.name}`: {text}.')
    lines += ['', '## Success per controller', '',
              '| controller | flights | successes | success rate | Wilson 95 % low | '
              'Wilson 95 % high | lost |', '|---|---|---|---|---|---|---|']
    for name, o in numbers['overall'].items():
        low, high = o['success_ci95']
        lines.append(f'| {name} | {o["samples"]} | {o["successes"]} | '
                     f'{_rate(o["success_rate"])} | {_rate(low)} | {_rate(high)} | '
                     f'{o["lost"]} |')
    lines += ['', '## Paired: the same cases', '',
              'Every law flies the same drawn cases: per two laws, the vehicles only one of '
              'them kept, and the exact two-sided McNemar p-value of that split.', '',
              '| first | second | cases | kept only by the first | kept only by the second | '
              'p-value |', '|---|---|---|---|---|---|']
    for pair in numbers['paired']:
        lines.append(f'| {pair["first"]} | {pair["second"]} | {pair["cases"]} | '
                     f'{pair["only_first"]} | {pair["only_second"]} | {pair["p_value"]:.3g} |')
    lines += ['', '## Tolerated fault at 90 % success', '',
              f'Rule: the bins of the fault size are walked from the healthy end (the lowest '
              f'for a fault that grows with the value, the highest for one that grows as it '
              f'falls); the walk stops at the first bin with fewer than {MIN_BIN_SAMPLES} '
              f'samples or a success rate below {TOLERATED_SUCCESS:.0%}; the tolerated size '
              'is the far edge of the last bin passed ("n/a": the first bin failed).', '']
    if numbers['faults']:
        lines += ['| controller | quantity | the fault grows as the value | tolerated | '
                  'every bin passed |', '|---|---|---|---|---|']
        for name, mine in numbers['tolerated'].items():
            for quantity, tolerated in mine.items():
                grows = 'rises' if numbers['faults'][quantity] == 'increasing' else 'falls'
                lines.append(f'| {name} | {quantity} | {grows} | {_num(tolerated["value"])} | '
                             f'{"yes" if tolerated["every_bin_passed"] else "no"} |')
    else:
        lines.append('No drawn quantity is marked as a fault size (`fault:` in the campaign '
                     'file).')
    lines += ['', '## Success rate against each drawn quantity', '',
              f'Bins: one per value for a quantity of at most 10 values with {MIN_BIN_SAMPLES} '
              f'samples a value on average, else up to 10 of equal counts between quantiles '
              f'(`[low, high)`, the last closed); a bin with fewer than {MIN_BIN_SAMPLES} '
              'samples is listed but not drawn.']
    for quantity in numbers['quantities']:
        lines += ['', f'### {_label(quantity)}', '',
                  '| bin | low | high | controller | flights | successes | success rate | '
                  'Wilson 95 % low | Wilson 95 % high | drawn |',
                  '|---|---|---|---|---|---|---|---|---|---|']
        for name, binned in quantity['binned'].items():
            for index, b in enumerate(binned):
                lines.append(f'| {index} | {_num(b["low"])} | {_num(b["high"])} | {name} | '
                             f'{b["samples"]} | {b["successes"]} | {_rate(b["success_rate"])} | '
                             f'{_rate(b["success_ci95"][0])} | {_rate(b["success_ci95"][1])} | '
                             f'{"yes" if b["drawn"] else "no"} |')
    lines += ['', '## Position RMSE per phase (m)', '',
              'Over the flights not lost (did not diverge); `lost` counts the others.', '',
              '| column | phase | controller | flights | lost | min | p25 | median | p75 | max |',
              '|---|---|---|---|---|---|---|---|---|---|']
    for phase in numbers['phases']:
        for name, s in phase['per'].items():
            lines.append(f'| {phase["column"]} | {_phase_text(phase)} | {name} | '
                         f'{s["flights"]} | {s["lost"]} | '
                         + ' | '.join(_num(s[k]) for k in ('min', 'p25', 'p50', 'p75', 'max'))
                         + ' |')
    return '\n'.join(lines) + '\n'


# --- entry points -----------------------------------------------------------------------------

def write_campaign_report(table_path: str | Path, out_dir: str | Path | None = None, *,
                          progress: bool = True) -> dict:
    """Draw the campaign report of a table; return its numbers and files.

    Parameters
    ----------
    table_path : path
        The campaign table (``samples.csv``); a ``summary.json`` beside it is read too.
    out_dir : path, optional
        Created if missing; default the table's folder.
    progress : bool
        A progress bar on stderr, one step per figure.

    Returns
    -------
    dict
        ``{'numbers': report_numbers(...), 'figures': [paths], 'report': path of the md}``.

    Raises
    ------
    TableError
        The table cannot be reported (the message names the file, line and column).
    """
    table_path = Path(table_path)
    out_dir = table_path.parent if out_dir is None else Path(out_dir)
    header, rows = read_table(table_path)
    summary = read_summary(table_path)
    numbers = report_numbers(header, rows, summary)
    out_dir.mkdir(parents=True, exist_ok=True)
    bar = Progress(len(numbers['quantities']) + 1, enabled=progress, label='report',
                   unit='figures')
    figures = []
    for quantity in numbers['quantities']:
        figures.append(success_figure(quantity, numbers,
                                      out_dir / f'success_{quantity["name"]}.png'))
        bar.advance()
    figures.append(rmse_figure(numbers, rows, out_dir / RMSE_FIGURE))
    bar.advance()
    report = out_dir / REPORT_NAME
    report.write_text(report_markdown(numbers, figures, table_path, summary), encoding='utf-8')
    return {'numbers': numbers, 'figures': figures, 'report': report}


@command('campaign.report')
def main(argv: Sequence[str] | None = None) -> int:
    """``python -m anfitsmc_ros.campaign.report --table FILE [--output DIR]``."""
    parser = argparse.ArgumentParser(
        prog='campaign.report', description='Figures and numbers of a campaign table: success '
                                            'against each drawn quantity, RMSE per phase.')
    parser.add_argument('--table', required=True, type=Path,
                        help='the campaign table (OUTPUT/samples.csv of a campaign run)')
    parser.add_argument('--output', type=Path, default=None, metavar='DIR',
                        help="output folder (default: the table's)")
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    args = parser.parse_args(argv)
    # TableError names the file, line and column (exit 2, by the command wrapper).
    result = write_campaign_report(args.table, args.output, progress=not args.quiet)
    print(f'report: {result["report"]} ({len(result["figures"])} figures)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
