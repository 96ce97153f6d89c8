# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""What the robust tuner writes: the tuned controller param files, the trace, its table.

The folder's files are described in docs/CONTROLLERS.md, "Robust tuning".
"""
from __future__ import annotations

import copy
import textwrap
from pathlib import Path

import yaml

from anfitsmc_ros.campaign.runner import PACKAGE_ROOT
from anfitsmc_ros.campaign.tuning_space import SearchSpace


def trace_columns(law: str, space: SearchSpace) -> list[str]:
    """Return the columns of ``trace_<law>.csv``: bookkeeping, cost terms, parameter values."""
    return ['law', 'evaluation', 'generation', 'cost', 'rmse_percentile_m',
            'chattering_torque_nm_per_s', 'lost', 'refused'] + [p.name for p in space.laws[law]]


def shown_path(path: str | Path) -> str:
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
