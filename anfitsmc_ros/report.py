# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Flight reports from bags: PNG figures and the per-phase metrics (Markdown + JSON).

    python -m anfitsmc_ros.report runs/paper/bag --output runs/paper/report

One bag, or several for a comparison; the files written: docs/REPORTS.md. The library entry
point is :func:`write_report`.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use('Agg')   # files only: no display on a companion computer or in CI
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from anfitsmc_ros.bag import BagError, Flight, read_flight  # noqa: E402
from anfitsmc_ros.core.controllers import fault  # noqa: E402
from anfitsmc_ros.core.entry import command  # noqa: E402
from anfitsmc_ros.core.metrics import FlightLog, compute_metrics, json_safe  # noqa: E402
from anfitsmc_ros.core.types import AXES  # noqa: E402

FIGURE_DPI = 110
INPUT_LABELS = ('U1 thrust (N)', 'U2 roll torque (N m)', 'U3 pitch torque (N m)',
                'U4 yaw torque (N m)')
ANGLE_LABELS = ('roll', 'pitch', 'yaw')
#: Shading of the fault observer's decisions in the rotor-fault figure.
DECISION_COLOURS = {fault.DEGRADED: 'tab:orange', fault.LOST: 'tab:red',
                    fault.STUCK: 'tab:purple'}
#: The rotor-fault figure's effectiveness axis stops here: a rotor stuck high reads far above 1.
EFFECTIVENESS_AXIS_MAX = 2.0
#: Columns of the comparison table: (metrics key, header, format).
TABLE_COLUMNS = (
    ('rmse_position_m', 'pos. RMSE (m)', '{:.4f}'),
    ('max_position_error_m', 'max pos. err. (m)', '{:.4f}'),
    ('rmse_attitude_rad', 'att. RMSE (rad)', '{:.4f}'),
    ('rmse_yaw_rad', 'yaw RMSE (rad)', '{:.4f}'),
    ('effort', 'effort U1..U4', '{:.3g}'),
    ('chattering_per_s', 'chattering U1..U4 (/s)', '{:.3g}'),
    ('saturation_share', 'saturated', '{:.1%}'),
)


# --- data -----------------------------------------------------------------------------------

def flight_phases(flight: Flight, log: FlightLog) -> list[tuple[float, float]]:
    """Return the flight's metric phases; one phase over the whole log when the bag names none."""
    phases = flight.info.get('phases_s')
    if phases:
        return [(float(a), float(b)) for a, b in phases]
    return [(float(log.stamp_s[0]), float(log.stamp_s[-1]))]


def _fmt(value, pattern: str) -> str:
    if isinstance(value, (list, tuple)):
        return ' / '.join(_fmt(v, pattern) for v in value)
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return 'n/a'
    return pattern.format(value)


def fault_summary(flight: Flight, log: FlightLog) -> dict | None:
    """Summarise a flight's rotor fault and what the fault observer made of it (or None).

    None when the plant's truth (``plant/motor_faults``) shows no faulty motor and the
    observer's estimate and decision never left nominal (the observer off, or nothing to see).
    Otherwise ``{'onset_s', 'faulty_motor', 'truth', 'declared_at_s', 'declared',
    'declared_motor', 'isolation_s', 'right_motor', 'final_s', 'final_decision',
    'final_motor', 'final_estimate', 'final_truth'}``: the onset is the first step at which a
    motor is faulty in the truth (None without a truth or a fault), the declaration the
    observer's first decision other than nominal (as the campaign table's
    ``fault_declared_at_s``), ``isolation_s`` the time from the onset to it and
    ``right_motor`` whether it names the faulty motor (None where a term is missing).
    """
    truth = flight.motor_faults
    faulty = truth.faulty() if truth is not None else np.zeros((0, 4), bool)
    decision = log.fault_decision[:, 0].astype(int) if len(log) else np.zeros(0, int)
    declared = np.flatnonzero(decision != fault.NOMINAL)
    estimated = bool(len(log)) and bool(np.any(log.rotor_effectiveness != 1.0))
    if not (faulty.any() or declared.size or estimated):
        return None
    out: dict = dict.fromkeys(('onset_s', 'faulty_motor', 'truth', 'declared_at_s', 'declared',
                               'declared_motor', 'isolation_s', 'right_motor', 'final_s',
                               'final_decision', 'final_motor', 'final_estimate',
                               'final_truth'))
    if faulty.any():
        row = int(np.flatnonzero(faulty.any(axis=1))[0])
        motor = int(np.flatnonzero(faulty[row])[0])
        out['onset_s'] = float(truth.t_s[row])
        out['faulty_motor'] = motor + 1
        stuck = truth.stuck_speed_radps[row, motor]
        out['truth'] = (f'stuck at {stuck:g} rad/s' if np.isfinite(stuck)
                        else f'effectiveness {truth.effectiveness[row, motor]:g}')
    if declared.size:
        first = int(declared[0])
        out['declared_at_s'] = float(log.stamp_s[first])
        out['declared'] = fault.DECISIONS[decision[first]]
        out['declared_motor'] = int(log.fault_motor[first, 0])
        if out['onset_s'] is not None:
            out['isolation_s'] = out['declared_at_s'] - out['onset_s']
            out['right_motor'] = out['declared_motor'] == out['faulty_motor']
    if len(log):
        out['final_s'] = float(log.stamp_s[-1])
        out['final_decision'] = fault.DECISIONS[decision[-1]]
        out['final_motor'] = int(log.fault_motor[-1, 0])
        out['final_estimate'] = [float(v) for v in log.rotor_effectiveness[-1]]
        if truth is not None and truth.t_s.size:
            # The truth's last row at or before the last step (the first if none is).
            at = max(int(np.searchsorted(truth.t_s, log.stamp_s[-1], side='right')) - 1, 0)
            out['final_truth'] = [float(v) for v in truth.effectiveness[at]]
    return out


def fault_markdown(summary: dict) -> str:
    """Write the report's rotor-fault lines (:func:`fault_summary`)."""
    lines = ['## Rotor faults', '']
    if summary['onset_s'] is not None:
        lines.append(f"Plant: motor {summary['faulty_motor']} at {summary['truth']} from "
                     f"{summary['onset_s']:g} s (the onset).")
    else:
        lines.append('Plant: no rotor fault recorded (no `plant/motor_faults` in the bag, or '
                     'every motor healthy).')
    if summary['declared_at_s'] is None:
        lines.append('Observer: no decision other than nominal.')
    else:
        text = (f"Observer: first decision **{summary['declared']}, motor "
                f"{summary['declared_motor']}** at {summary['declared_at_s']:.3f} s")
        if summary['isolation_s'] is not None:
            which = 'the faulty motor' if summary['right_motor'] else 'NOT the faulty motor'
            text += f"; isolation time {summary['isolation_s']:.3f} s, {which}"
        lines.append(text + '.')
    if summary['final_s'] is not None:
        estimate = ' / '.join(f'{v:.3f}' for v in summary['final_estimate'])
        text = (f"At the end ({summary['final_s']:.3f} s): {summary['final_decision']}"
                + (f", motor {summary['final_motor']}" if summary['final_motor'] else '')
                + f'; estimated effectiveness of motors 1-4 {estimate}')
        if summary['final_truth'] is not None:
            text += ' (plant: ' + ' / '.join(f'{v:g}' for v in summary['final_truth']) + ')'
        lines.append(text + '.')
    return '\n'.join(lines) + '\n'


# --- figures --------------------------------------------------------------------------------

def _mark(axes, info: dict) -> None:
    """Phase boundaries (grey, dotted) and disturbance/fault onsets (red, dashed)."""
    phases = info.get('phases_s') or []
    events = info.get('events') or []
    boundaries = sorted({float(b) for phase in phases for b in phase})[1:-1]
    for ax in np.atleast_1d(axes).ravel():
        for t in boundaries:
            ax.axvline(t, color='0.5', linestyle=':', linewidth=1.0)
        for event in events:
            ax.axvline(float(event['t_s']), color='tab:red', linestyle='--', linewidth=0.9,
                       alpha=0.7)
    if events:
        top = np.atleast_1d(axes).ravel()[0]
        for event in {float(e['t_s']): e for e in events}.values():
            top.annotate(str(event['label']), xy=(float(event['t_s']), 1.0),
                         xycoords=('data', 'axes fraction'), xytext=(2, 2),
                         textcoords='offset points', fontsize=7, color='tab:red')


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)
    return path


def _time_figure(rows: int, title: str, cols: int = 1, width: float = 9.0):
    fig, axes = plt.subplots(rows, cols, sharex=True, figsize=(width, 1.9 * rows + 0.8),
                             squeeze=False, layout='constrained')
    fig.suptitle(title)
    for ax in axes[-1]:
        ax.set_xlabel('t (s)')
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    return fig, axes


def _trajectory_3d(curves, path: Path, title: str) -> Path:
    """``curves``: [(label, (N, 3) positions, style)]."""
    fig = plt.figure(figsize=(7.5, 6.5), layout='constrained')
    ax = fig.add_subplot(projection='3d')
    for label, points, style in curves:
        ax.plot(points[:, 0], points[:, 1], points[:, 2], style, label=label, linewidth=1.2)
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.set_zlabel('z (m)')
    ax.set_title(title)
    ax.legend(loc='upper left', fontsize=8)
    return _save(fig, path)


def flight_figures(flight: Flight, log: FlightLog, out_dir: Path) -> list[Path]:
    """Draw the one-flight figures into ``out_dir``; return their paths."""
    t = log.stamp_s
    info = flight.info
    name = flight.name
    figures = [_trajectory_3d([('desired', log.position_desired_m, 'k--'),
                               ('flown', log.position_m, 'tab:blue')],
                              out_dir / 'trajectory_3d.png', f'{name}: 3D trajectory')]

    fig, axes = _time_figure(4, f'{name}: position error (desired - flown)')
    error = log.position_desired_m - log.position_m
    for i, axis in enumerate('xyz'):
        axes[i, 0].plot(t, error[:, i], linewidth=0.9)
        axes[i, 0].set_ylabel(f'e_{axis} (m)')
    axes[3, 0].plot(t, log.position_error_m(), color='k', linewidth=0.9)
    axes[3, 0].set_ylabel('|e| (m)')
    _mark(axes, info)
    figures.append(_save(fig, out_dir / 'position_error.png'))

    fig, axes = _time_figure(3, f'{name}: attitude, desired vs flown')
    for i, angle in enumerate(ANGLE_LABELS):
        axes[i, 0].plot(t, log.euler_desired_rad[:, i], 'k--', linewidth=0.9, label='desired')
        axes[i, 0].plot(t, log.euler_rad[:, i], linewidth=0.9, label='flown')
        axes[i, 0].set_ylabel(f'{angle} (rad)')
    axes[0, 0].legend(fontsize=8, loc='lower right')
    _mark(axes, info)
    figures.append(_save(fig, out_dir / 'attitude.png'))

    fig, axes = _time_figure(4, f'{name}: control inputs')
    for i, label in enumerate(INPUT_LABELS):
        axes[i, 0].plot(t, log.inputs[:, i], linewidth=0.7)
        axes[i, 0].set_ylabel(label, fontsize=8)
    _mark(axes, info)
    figures.append(_save(fig, out_dir / 'inputs.png'))

    fig, axes = _time_figure(2, f'{name}: adaptive estimates')
    for i, axis in enumerate(AXES):
        axes[0, 0].plot(t, log.k_hat[:, i], linewidth=0.9, label=axis)
        axes[1, 0].plot(t, log.sigma_hat[:, i], linewidth=0.9, label=axis)
    axes[0, 0].set_ylabel('k_hat')
    axes[1, 0].set_ylabel('sigma_hat')
    axes[0, 0].legend(fontsize=7, ncol=6, loc='upper left')
    _mark(axes, info)
    figures.append(_save(fig, out_dir / 'estimates.png'))

    if flight.disturbance is not None:
        td, d = flight.disturbance
        fig, axes = _time_figure(2, f'{name}: lumped disturbance (plant)')
        for i, axis in enumerate(AXES):
            row = 0 if i < 3 else 1
            axes[row, 0].plot(td, d[:, i], linewidth=0.7, label=axis)
        axes[0, 0].set_ylabel('linear (m/s^2)')
        axes[1, 0].set_ylabel('angular (rad/s^2)')
        for ax in axes[:, 0]:
            ax.legend(fontsize=7, ncol=3, loc='upper left')
        _mark(axes, info)
        figures.append(_save(fig, out_dir / 'disturbance.png'))
    return figures


def fault_figure(flight: Flight, log: FlightLog, summary: dict, out_dir: Path) -> Path:
    """Per rotor: the observer's estimated effectiveness against the plant's, the decisions."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    t = log.stamp_s
    truth = None if flight.motor_faults is None else flight.motor_faults.held_at(t)
    decision = log.fault_decision[:, 0].astype(int)
    motor = log.fault_motor[:, 0].astype(int)
    fig, axes = _time_figure(4, f"{flight.name}: rotor effectiveness, the fault observer's "
                                'estimate against the plant')
    shown = set()
    top = max(1.15, min(EFFECTIVENESS_AXIS_MAX, float(np.nanmax(log.rotor_effectiveness,
                                                                initial=1.0)) + 0.1))
    for i in range(4):
        ax = axes[i, 0]
        for code, colour in DECISION_COLOURS.items():
            on = (decision == code) & (motor == i + 1)
            if on.any():
                ax.fill_between(t, 0.0, 1.0, where=on, step='post', color=colour, alpha=0.2,
                                transform=ax.get_xaxis_transform(), linewidth=0)
                shown.add(code)
        if truth is not None:
            # Over the estimate: once it has converged the two coincide.
            ax.step(truth.t_s, truth.effectiveness[:, i], where='post', color='k',
                    linestyle='--', linewidth=1.1, zorder=3)
            stuck = np.isfinite(truth.stuck_speed_radps[:, i])
            if stuck.any():
                first = int(np.flatnonzero(stuck)[0])
                ax.annotate(f'stuck at {truth.stuck_speed_radps[first, i]:g} rad/s',
                            xy=(float(truth.t_s[first]), 0.05),
                            xycoords=('data', 'axes fraction'), fontsize=7)
        ax.plot(t, np.minimum(log.rotor_effectiveness[:, i], EFFECTIVENESS_AXIS_MAX),
                color='tab:blue', linewidth=0.9)
        ax.set_ylim(-0.05, top)
        ax.set_ylabel(f'motor {i + 1}')
    if summary['declared_at_s'] is not None and 1 <= summary['declared_motor'] <= 4:
        ax = axes[summary['declared_motor'] - 1, 0]
        ax.axvline(summary['declared_at_s'], color='k', linewidth=0.8)
        ax.annotate(f"{summary['declared']} at {summary['declared_at_s']:.3f} s",
                    xy=(summary['declared_at_s'], 0.5), xycoords=('data', 'axes fraction'),
                    xytext=(3, 0), textcoords='offset points', fontsize=8)
    _mark(axes, flight.info)
    if summary['onset_s'] is not None and not any(
            float(e['t_s']) == summary['onset_s'] for e in flight.info.get('events') or []):
        for ax in axes[:, 0]:
            ax.axvline(summary['onset_s'], color='tab:red', linestyle='--', linewidth=0.9)
    handles = [Line2D([], [], color='tab:blue', label='estimate (observer)')]
    if truth is not None:
        handles.append(Line2D([], [], color='k', linestyle='--', label='truth (plant)'))
    handles.append(Line2D([], [], color='tab:red', linestyle='--', label='onset'))
    handles += [Patch(color=DECISION_COLOURS[code], alpha=0.3, label=fault.DECISIONS[code])
                for code in sorted(shown)]
    axes[0, 0].legend(handles=handles, fontsize=7, ncol=len(handles), loc='lower left')
    return _save(fig, out_dir / 'rotor_faults.png')


def comparison_figures(runs: list[tuple[Flight, FlightLog]], out_dir: Path) -> list[Path]:
    """One figure per quantity with every flight in it; returns the paths."""
    info = runs[0][0].info
    reference = runs[0][1]
    curves = [('desired', reference.position_desired_m, 'k--')]
    curves += [(flight.name, log.position_m, '-') for flight, log in runs]
    figures = [_trajectory_3d(curves, out_dir / 'compare_trajectory_3d.png',
                              '3D trajectory, desired vs flown')]

    fig, axes = _time_figure(4, 'Position error (desired - flown)')
    for flight, log in runs:
        error = log.position_desired_m - log.position_m
        for i in range(3):
            axes[i, 0].plot(log.stamp_s, error[:, i], linewidth=0.8, label=flight.name)
        axes[3, 0].plot(log.stamp_s, log.position_error_m(), linewidth=0.8, label=flight.name)
    for i, label in enumerate(('e_x (m)', 'e_y (m)', 'e_z (m)', '|e| (m)')):
        axes[i, 0].set_ylabel(label)
    axes[0, 0].legend(fontsize=8, ncol=len(runs), loc='upper left')
    _mark(axes, info)
    figures.append(_save(fig, out_dir / 'compare_position_error.png'))

    fig, axes = _time_figure(3, 'Attitude error (desired - flown)')
    for flight, log in runs:
        error = log.attitude_error_rad()
        for i in range(3):
            axes[i, 0].plot(log.stamp_s, error[:, i], linewidth=0.8, label=flight.name)
    for i, angle in enumerate(ANGLE_LABELS):
        axes[i, 0].set_ylabel(f'e_{angle} (rad)')
    axes[0, 0].legend(fontsize=8, ncol=len(runs), loc='upper left')
    _mark(axes, info)
    figures.append(_save(fig, out_dir / 'compare_attitude_error.png'))

    fig, axes = _time_figure(4, 'Control inputs')
    for flight, log in runs:
        for i in range(4):
            axes[i, 0].plot(log.stamp_s, log.inputs[:, i], linewidth=0.6, label=flight.name)
    for i, label in enumerate(INPUT_LABELS):
        axes[i, 0].set_ylabel(label, fontsize=8)
    axes[0, 0].legend(fontsize=8, ncol=len(runs), loc='upper left')
    _mark(axes, info)
    figures.append(_save(fig, out_dir / 'compare_inputs.png'))

    fig, axes = _time_figure(6, 'Adaptive estimates (zero for non-adaptive laws)', cols=2,
                             width=11.0)
    for flight, log in runs:
        for i in range(6):
            axes[i, 0].plot(log.stamp_s, log.k_hat[:, i], linewidth=0.8, label=flight.name)
            axes[i, 1].plot(log.stamp_s, log.sigma_hat[:, i], linewidth=0.8, label=flight.name)
    for i, axis in enumerate(AXES):
        axes[i, 0].set_ylabel(f'k_hat {axis}', fontsize=8)
        axes[i, 1].set_ylabel(f'sigma_hat {axis}', fontsize=8)
    axes[0, 0].legend(fontsize=7, ncol=len(runs), loc='upper left')
    _mark(axes, info)
    figures.append(_save(fig, out_dir / 'compare_estimates.png'))
    return figures


# --- tables ---------------------------------------------------------------------------------

def metrics_markdown(name: str, metrics: list[dict], info: dict) -> str:
    """One flight's metrics: one column per phase."""
    header = '| metric | ' + ' | '.join(f"{m['start_s']:g}-{m['end_s']:g} s" for m in metrics)
    lines = [f'# Flight metrics: {name}', '']
    if info.get('scenario'):
        lines += [f"Scenario `{info['scenario']}`, controller `{info.get('controller', '?')}`.",
                  '']
    events = info.get('events') or []
    if events:
        lines += ['Onsets: ' + ', '.join(f"{e['label']} at {float(e['t_s']):g} s"
                                         for e in events) + '.', '']
    lines += [header + ' |', '|---' * (len(metrics) + 1) + '|']
    rows = [('samples', 'samples', '{:d}')] + list(TABLE_COLUMNS) + [
        ('k_hat_final', 'k_hat final (x y z roll pitch yaw)', '{:.3g}'),
        ('sigma_hat_final', 'sigma_hat final', '{:.3g}')]
    for key, title, pattern in rows:
        lines.append(f'| {title} | ' + ' | '.join(_fmt(m[key], pattern) for m in metrics) + ' |')
    return '\n'.join(lines) + '\n'


def comparison_markdown(entries: list[dict]) -> str:
    """Build the comparison table: one row per flight and phase."""
    lines = ['# Controller comparison', '',
             '| controller | phase (s) | ' + ' | '.join(h for _, h, _ in TABLE_COLUMNS) + ' |',
             '|---' * (len(TABLE_COLUMNS) + 2) + '|']
    for entry in entries:
        for m in entry['metrics']:
            cells = ' | '.join(_fmt(m[key], pattern) for key, _, pattern in TABLE_COLUMNS)
            lines.append(f"| {entry['name']} | {m['start_s']:g}-{m['end_s']:g} | {cells} |")
    incomplete = [e for e in entries if e.get('lost_messages')]
    if incomplete:
        lines.append('')
        lines += [f"- {e['name']}: incomplete recording, DDS reported lost messages "
                  f"{e['lost_messages']}" for e in incomplete]
    return '\n'.join(lines) + '\n'


# --- entry points ---------------------------------------------------------------------------

def _report_one(flight: Flight, log: FlightLog, out_dir: Path) -> dict:
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics = json_safe(compute_metrics(log, flight_phases(flight, log)))
    figures = flight_figures(flight, log, out_dir)
    faults = fault_summary(flight, log)
    if faults is not None and len(log):
        figures.append(fault_figure(flight, log, faults, out_dir))
    entry = {'bag': str(flight.bag_dir), 'name': flight.name, 'info': flight.info,
             'samples': len(log), 'topic_counts': flight.counts, 'lost_messages': flight.lost,
             'metrics': metrics, 'faults': faults, 'figures': [str(p) for p in figures]}
    markdown = metrics_markdown(flight.name, metrics, flight.info)
    if faults is not None:
        markdown += '\n' + fault_markdown(faults)
    if flight.lost:
        markdown += (f'\n**Incomplete recording**: DDS reported messages lost before they '
                     f'reached the recorder: {flight.lost}.\n')
    (out_dir / 'metrics.md').write_text(markdown, encoding='utf-8')
    (out_dir / 'metrics.json').write_text(json.dumps(entry, indent=2) + '\n', encoding='utf-8')
    entry['tables'] = [str(out_dir / 'metrics.md'), str(out_dir / 'metrics.json')]
    return entry


def write_report(bag_dirs: Sequence[str | Path], out_dir: str | Path) -> dict:
    """Figures and metrics of one bag, or of several plus their comparison.

    Parameters
    ----------
    bag_dirs : sequence of path
        rosbag2 bag directories written by the ``recorder``.
    out_dir : path
        Created if missing. One bag: its files go straight in. Several: each flight in
        ``out_dir/<controller>/`` and the comparison (``compare_*.png``, ``comparison.md``,
        ``comparison.json``) in ``out_dir``.

    Returns
    -------
    dict
        ``{'flights': [{'bag', 'name', 'info', 'samples', 'topic_counts', 'lost_messages'
        (bag.lost_messages), 'metrics' (the compute_metrics list, NaN as None), 'faults'
        (:func:`fault_summary`: None without a rotor fault or a fault decision; else also
        ``rotor_faults.png`` among the figures), 'figures', 'tables'}], 'comparison': None or
        {'figures', 'tables'}}``.

    Raises
    ------
    anfitsmc_ros.bag.BagError
        A bag is missing, unfinished (see ``python -m anfitsmc_ros.bag --reindex``) or has no
        controller internals.
    """
    bag_dirs = [Path(b) for b in bag_dirs]
    if not bag_dirs:
        raise BagError('no bag given')
    out_dir = Path(out_dir)
    runs = []
    for bag_dir in bag_dirs:
        flight = read_flight(bag_dir)
        runs.append((flight, FlightLog.from_internals(flight.internals)))
    # Only once every bag has been read: a bag that cannot be leaves no empty output behind.
    out_dir.mkdir(parents=True, exist_ok=True)
    if len(runs) == 1:
        return {'flights': [_report_one(*runs[0], out_dir)], 'comparison': None}

    used: set[str] = set()
    entries = []
    for flight, log in runs:
        folder = flight.name
        suffix = 2
        while folder in used:
            folder = f'{flight.name}_{suffix}'
            suffix += 1
        used.add(folder)
        entries.append(_report_one(flight, log, out_dir / folder))
    figures = comparison_figures(runs, out_dir)
    (out_dir / 'comparison.md').write_text(comparison_markdown(entries), encoding='utf-8')
    table = [{'name': e['name'], 'bag': e['bag'], 'metrics': e['metrics']} for e in entries]
    (out_dir / 'comparison.json').write_text(json.dumps(table, indent=2) + '\n',
                                             encoding='utf-8')
    comparison = {'figures': [str(p) for p in figures],
                  'tables': [str(out_dir / 'comparison.md'), str(out_dir / 'comparison.json')]}
    return {'flights': entries, 'comparison': comparison}


@command('report')
def main(argv: Sequence[str] | None = None) -> int:
    """``python -m anfitsmc_ros.report BAG... [--output DIR]``."""
    if argv is None:
        # Under ``ros2 run`` the command line may hold ROS arguments (``--ros-args ... [--]``),
        # which are not ours; rclpy knows their syntax. Imported here, not at module level:
        # the report is a command-line tool and needs rclpy for nothing else.
        from rclpy.utilities import remove_ros_args
        argv = remove_ros_args(sys.argv)[1:]
    parser = argparse.ArgumentParser(
        prog='report', description='Figures and metrics (Markdown + JSON) from flight bags; '
                                   'several bags also give a comparison.')
    parser.add_argument('bags', nargs='+', type=Path, help='rosbag2 bag directories')
    parser.add_argument('--output', '-o', type=Path, default=None,
                        help="output folder (default: 'report' beside the first bag)")
    options = parser.parse_args(argv)
    out_dir = options.output or options.bags[0].resolve().parent / 'report'
    # A bag that cannot be read (TornBagError names the fix), an output that cannot be
    # written: the command wrapper prints the one line and exits 2.
    result = write_report(options.bags, out_dir)
    for entry in result['flights']:
        first = entry['metrics'][0] if entry['metrics'] else {}
        print(f"{entry['name']}: {entry['samples']} samples, position RMSE "
              f"{_fmt(first.get('rmse_position_m'), '{:.4f}')} m in the first phase")
    print(f'report written to {out_dir}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
