# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Reports from bags: metrics against independent computations, figures, the comparison."""
from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from anfitsmc_ros import bag, report
from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.metrics import compute_metrics
from anfitsmc_ros.core.scenario import load_scenario

from flight_publisher import PHASES_S, synthetic_fields, synthetic_internals
from test_recorder import FLIGHT_INFO, publisher_counts, start_publisher, start_recorder, stop

REPO = Path(__file__).resolve().parents[1]
FLIGHT_FIGURES = ('trajectory_3d.png', 'position_error.png', 'attitude.png', 'inputs.png',
                  'estimates.png')
COMPARISON_FIGURES = ('compare_trajectory_3d.png', 'compare_position_error.png',
                      'compare_attitude_error.png', 'compare_inputs.png', 'compare_estimates.png')


def expected_metrics(times: np.ndarray, fields: dict, phases) -> list[dict]:
    """docs/CONTROL_LAW.md#metrics-and-phases written again with numpy, apart from core.metrics."""
    out = []
    dt = times[1] - times[0]
    for i, (start, end) in enumerate(phases):
        last = i == len(phases) - 1
        m = (times >= start) & ((times <= end) if last else (times < end))
        e = fields['position_desired_m'][m] - fields['position_m'][m]
        dist = np.sqrt((e ** 2).sum(axis=1))
        att = fields['euler_desired_rad'][m] - fields['euler_rad'][m]
        att = np.arctan2(np.sin(att), np.cos(att))
        u = fields['inputs'][m]
        span = times[m][-1] - times[m][0]
        out.append({
            'samples': int(m.sum()),
            'rmse_position_m': np.sqrt(np.mean(dist ** 2)),
            'max_position_error_m': dist.max(),
            'rmse_attitude_rad': np.sqrt(np.mean((att ** 2).sum(axis=1))),
            'rmse_yaw_rad': np.sqrt(np.mean(att[:, 2] ** 2)),
            'effort': np.abs(u).sum(axis=0) * dt,
            'chattering_per_s': np.abs(np.diff(u, axis=0)).sum(axis=0) / span,
            'saturation_share': np.mean(fields['saturated'][m].max(axis=1) > 0.5),
            'k_hat_final': fields['k_hat'][m][-1],
            'sigma_hat_final': fields['sigma_hat'][m][-1],
        })
    return out


def check_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n', path
    width, height = struct.unpack('>II', data[16:24])
    assert width >= 500 and height >= 400, (path, width, height)
    assert len(data) > 20_000, (path, len(data))
    pixels = matplotlib.image.imread(path)[..., :3]
    # Something was drawn: a fair share of non-white pixels, and colour (the curves).
    assert np.mean(pixels.min(axis=-1) < 0.9) > 0.02, path
    assert np.mean(pixels.max(axis=-1) - pixels.min(axis=-1) > 0.2) > 0.002, path


def assert_metrics_close(got: list[dict], want: list[dict]) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want):
        for key, value in w.items():
            assert_allclose(np.asarray(g[key], dtype=float), np.asarray(value, dtype=float),
                            rtol=1e-9, atol=1e-12, err_msg=key)


def test_report_of_a_recorded_flight_matches_an_independent_computation(ros_env, tmp_path):
    bag_dir = tmp_path / 'flight'
    recorder = start_recorder(ros_env, bag_dir)
    publisher_counts(start_publisher(ros_env, 500))
    stop(recorder)
    assert recorder.returncode == 0

    result = report.write_report([bag_dir], tmp_path / 'report')
    (entry,) = result['flights']
    assert result['comparison'] is None
    times = np.arange(500) * 0.004
    want = expected_metrics(times, synthetic_fields(times), PHASES_S)
    assert_metrics_close(entry['metrics'], want)
    on_disk = json.loads((tmp_path / 'report' / 'metrics.json').read_text())
    assert_metrics_close(on_disk['metrics'], want)
    assert on_disk['info'] == FLIGHT_INFO
    assert on_disk['topic_counts']['/controller/internals'] == 500
    assert on_disk['lost_messages'] == {}

    names = sorted(Path(p).name for p in entry['figures'])
    # The publisher's plant has motor 3 at 0.6 from 1 s, which its observer declares then.
    assert names == sorted(FLIGHT_FIGURES + ('disturbance.png', 'rotor_faults.png'))
    for path in entry['figures']:
        check_png(Path(path))
    assert on_disk['faults'] == {
        'onset_s': 1.0, 'faulty_motor': 3, 'truth': 'effectiveness 0.6',
        'declared_at_s': 1.0, 'declared': 'degraded', 'declared_motor': 3, 'isolation_s': 0.0,
        'right_motor': True, 'final_s': times[-1], 'final_decision': 'degraded',
        'final_motor': 3, 'final_estimate': [1.0, 1.0, 0.6, 1.0],
        'final_truth': [1.0, 1.0, 0.6, 1.0]}
    markdown = (tmp_path / 'report' / 'metrics.md').read_text()
    assert '| pos. RMSE (m) | ' + ' | '.join(f"{m['rmse_position_m']:.4f}" for m in want) \
        in markdown
    assert 'disturbance at 0.8 s' in markdown
    assert 'Plant: motor 3 at effectiveness 0.6 from 1 s (the onset).' in markdown
    assert ('first decision **degraded, motor 3** at 1.000 s; isolation time 0.000 s, the '
            'faulty motor') in markdown


def test_bag_of_a_batch_flight_reports_the_batch_simulator_metrics(tmp_path):
    scenario = load_scenario(REPO / 'config' / 'scenarios' / 'paper.yaml')
    log, diverged = run_closed_loop(scenario, 'anfitsmc')
    assert not diverged
    bag_dir = bag.write_internals_bag(tmp_path / 'batch', log,
                                      bag.flight_info(scenario, 'anfitsmc'))
    from_bag = bag.read_flight_log(bag_dir)
    assert_allclose(from_bag.position_m, log.position_m, rtol=0, atol=0)
    result = report.write_report([bag_dir], tmp_path / 'report')
    assert_metrics_close(result['flights'][0]['metrics'],
                         [{k: v for k, v in m.items() if k not in ('start_s', 'end_s')}
                          for m in compute_metrics(log, scenario.phases)])
    assert [m['start_s'] for m in result['flights'][0]['metrics']] == [0.0, 5.0, 10.0]


def test_comparison_of_several_bags_gives_one_figure_per_quantity_and_one_table(tmp_path):
    times = np.arange(400) * 0.004
    base = synthetic_internals(times)
    bags = []
    for index, name in enumerate(('anfitsmc', 'pid', 'pid')):
        stack = base.copy()
        # position_m: the same error, scaled up flight by flight.
        stack[:, 7:10] = base[:, 1:4] - (1 + index) * (base[:, 1:4] - base[:, 7:10])
        info = {'controller': name, 'phases_s': [[0.0, 0.8], [0.8, 1.596]],
                'events': [{'t_s': 0.8, 'label': 'fault'}]}
        bags.append(bag.write_internals_bag(tmp_path / f'bag{index}', stack, info))
    # The third recording says DDS lost three odometry messages on the way.
    meta_path = bags[2] / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    meta['rosbag2_bagfile_information']['custom_data'][bag.LOST_KEY] = '/odom: 3\n'
    meta_path.write_text(yaml.safe_dump(meta))
    out = tmp_path / 'compare'
    result = report.write_report(bags, out)
    assert [f['lost_messages'] for f in result['flights']] == [None, None, {'/odom': 3}]
    assert 'Incomplete recording' in (out / 'pid_2' / 'metrics.md').read_text()
    assert 'Incomplete recording' not in (out / 'pid' / 'metrics.md').read_text()
    assert "- pid: incomplete recording, DDS reported lost messages {'/odom': 3}" in \
        (out / 'comparison.md').read_text()
    assert [Path(p).name for p in result['comparison']['figures']] == list(COMPARISON_FIGURES)
    for path in result['comparison']['figures']:
        check_png(out / Path(path).name)
    # Two flights of one controller: the second report goes in pid_2.
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ['anfitsmc', 'pid', 'pid_2']
    table = json.loads((out / 'comparison.json').read_text())
    assert [row['name'] for row in table] == ['anfitsmc', 'pid', 'pid']
    for row, folder in zip(table, ('anfitsmc', 'pid', 'pid_2')):
        assert row['metrics'] == json.loads((out / folder / 'metrics.json').read_text())['metrics']
    rmse = [row['metrics'][0]['rmse_position_m'] for row in table]
    assert rmse[0] < rmse[1] < rmse[2]
    lines = [line for line in (out / 'comparison.md').read_text().splitlines()
             if line.startswith('| ')]
    assert len(lines) == 1 + 3 * 2
    assert lines[1].startswith('| anfitsmc | 0-0.8 | ')


def test_command_line_writes_the_report_and_names_an_unfinished_bag(ros_env, tmp_path):
    bag_dir = bag.write_internals_bag(tmp_path / 'one',
                                      synthetic_internals(np.arange(100) * 0.004))
    done = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.report', str(bag_dir)],
                          env=ros_env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    metrics = json.loads((tmp_path / 'report' / 'metrics.json').read_text())['metrics']
    # No phases in the bag: one phase over the whole log.
    assert len(metrics) == 1 and metrics[0]['samples'] == 100
    assert metrics[0]['end_s'] == pytest.approx(0.396)

    # A cut .mcap beside its metadata.yaml (a copy that stopped half-way): the file is named,
    # and the fix, with exit status 2 and no traceback.
    mcap_path = bag_dir / 'one.mcap'
    whole = mcap_path.read_bytes()
    mcap_path.write_bytes(whole[:len(whole) // 2])
    failed = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.report', str(bag_dir),
                             '--output', str(tmp_path / 'cut')], env=ros_env,
                            capture_output=True, text=True, timeout=120)
    assert failed.returncode == 2, failed.stderr
    assert str(mcap_path) in failed.stderr and 'Traceback' not in failed.stderr
    assert f'python -m anfitsmc_ros.bag --reindex {bag_dir}' in failed.stderr

    (bag_dir / 'metadata.yaml').unlink()
    failed = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.report', str(bag_dir),
                             '--output', str(tmp_path / 'again')], env=ros_env,
                            capture_output=True, text=True, timeout=120)
    assert failed.returncode == 2
    assert '--reindex' in failed.stderr and str(bag_dir) in failed.stderr


def test_command_line_drops_ros_arguments_and_keeps_its_own_after_them(ros_env, tmp_path):
    """``--ros-args ... --`` ends the ROS arguments: an option after it is the report's."""
    bag_dir = bag.write_internals_bag(tmp_path / 'one', synthetic_internals(np.arange(50) * 0.004))
    out = tmp_path / 'chosen'
    done = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.report', str(bag_dir),
                           '--ros-args', '-p', 'use_sim_time:=true', '-r', '__node:=report',
                           '--', '--output', str(out)],
                          env=ros_env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert json.loads((out / 'metrics.json').read_text())['metrics'][0]['samples'] == 50
    assert not (tmp_path / 'report').exists()


def test_report_of_a_lockstep_flight_through_ros_has_the_batch_simulator_metrics(
        ros_env, ros_domain_id, tmp_path):
    from test_lockstep import short_paper_scenario
    scenario_file = short_paper_scenario(tmp_path / 'short.yaml')
    out = tmp_path / 'flights'
    run = subprocess.run(
        [sys.executable, '-m', 'anfitsmc_ros.fly', '--scenario', str(scenario_file),
         '--domain-id', str(ros_domain_id), '--output', str(out), '--quiet'],
        env=ros_env, cwd=REPO, capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stdout + run.stderr

    scenario = load_scenario(scenario_file)
    batch_log, diverged = run_closed_loop(scenario, 'anfitsmc')
    assert not diverged
    written = json.loads((out / 'report' / 'metrics.json').read_text())
    assert written['info']['phases_s'] == [[0.0, 1.5], [1.5, 3.0], [3.0, 4.0]]
    assert [e['t_s'] for e in written['info']['events']] == [1.5, 3.0]
    assert written['samples'] == len(batch_log) == 1001
    expected = compute_metrics(batch_log, scenario.phases)
    for got, want in zip(written['metrics'], expected, strict=True):
        assert (got['start_s'], got['end_s'], got['samples']) == \
            (want['start_s'], want['end_s'], want['samples'])
        # Equal up to the round-off the odometry's body-frame velocity brings (see
        # test_lockstep): positions agree to 1e-9 m, inputs to 1e-6.
        for key in ('rmse_position_m', 'max_position_error_m', 'rmse_attitude_rad',
                    'rmse_yaw_rad'):
            assert_allclose(got[key], want[key], rtol=0, atol=1e-8, err_msg=key)
        for key in ('effort', 'chattering_per_s', 'k_hat_final', 'sigma_hat_final'):
            assert_allclose(got[key], want[key], rtol=1e-6, atol=1e-8, err_msg=key)
        assert got['saturation_share'] == want['saturation_share']
    # No rotor fault and the observer off: no rotor-fault figure, no fault lines.
    assert written['faults'] is None
    assert sorted(Path(p).name for p in written['figures']) == \
        sorted(FLIGHT_FIGURES + ('disturbance.png',))
    assert 'Rotor faults' not in (out / 'report' / 'metrics.md').read_text()
    for path in written['figures']:
        check_png(Path(path))
