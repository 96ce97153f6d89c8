# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Metrics against hand computations on synthetic logs; divergence detection."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.core.frames import euler_to_quat
from anfitsmc_ros.core.internals import INTERNALS_LAYOUT, INTERNALS_SIZE
from anfitsmc_ros.core.metrics import FlightLog, compute_metrics, is_diverged, state_diverged
from anfitsmc_ros.core.types import ReferenceSample, VehicleState


def _stack(fields: dict[str, np.ndarray], n: int) -> np.ndarray:
    """Build an (n, INTERNALS_SIZE) stack with the given fields, others zero (independently)."""
    stack = np.zeros((n, INTERNALS_SIZE))
    offset = 0
    for name, size in INTERNALS_LAYOUT:
        if name in fields:
            stack[:, offset:offset + size] = np.asarray(fields[name]).reshape(n, size)
        offset += size
    return stack


@pytest.fixture
def synthetic():
    """Eleven samples at 0.1 s over [0, 1] with known errors, inputs and flags."""
    rng = np.random.default_rng(3)
    n = 11
    t = np.round(np.arange(n) * 0.1, 12)
    desired = rng.normal(size=(n, 3))
    position = desired + rng.normal(scale=0.2, size=(n, 3))
    euler_desired = rng.uniform(-0.3, 0.3, size=(n, 3))
    euler = euler_desired + rng.normal(scale=0.05, size=(n, 3))
    euler_desired[4, 2], euler[4, 2] = 3.1, -3.1         # yaw error across the wrap: -0.0832
    inputs = rng.normal(size=(n, 4)) + [20.0, 0, 0, 0]
    saturated = np.zeros((n, 5))
    saturated[[2, 6, 7], [0, 1, 4]] = 1.0
    k_hat = np.arange(n * 6, dtype=float).reshape(n, 6)
    sigma_hat = -k_hat
    fields = {'stamp_s': t, 'position_desired_m': desired, 'position_m': position,
              'euler_desired_rad': euler_desired, 'euler_rad': euler, 'inputs': inputs,
              'saturated': saturated, 'k_hat': k_hat, 'sigma_hat': sigma_hat}
    return fields, FlightLog.from_internals(_stack(fields, n))


def _hand_metrics(fields, index, dt):
    """Plain loops over the chosen sample indices."""
    squares, largest, att, yaw = [], 0.0, [], []
    for i in index:
        error = math.dist(fields['position_desired_m'][i], fields['position_m'][i])
        squares.append(error ** 2)
        largest = max(largest, error)
        angles = []
        for j in range(3):
            e = fields['euler_desired_rad'][i][j] - fields['euler_rad'][i][j]
            while e >= math.pi:
                e -= 2 * math.pi
            while e < -math.pi:
                e += 2 * math.pi
            angles.append(e)
        att.append(sum(a * a for a in angles))
        yaw.append(angles[2] ** 2)
    inputs = fields['inputs']
    effort = [sum(abs(inputs[i][j]) for i in index) * dt for j in range(4)]
    span = fields['stamp_s'][index[-1]] - fields['stamp_s'][index[0]]
    chatter = [sum(abs(inputs[b][j] - inputs[a][j]) for a, b in zip(index, index[1:])) / span
               for j in range(4)]
    share = sum(1 for i in index if fields['saturated'][i].any()) / len(index)
    return {'rmse_position_m': math.sqrt(sum(squares) / len(squares)),
            'max_position_error_m': largest,
            'rmse_attitude_rad': math.sqrt(sum(att) / len(att)),
            'rmse_yaw_rad': math.sqrt(sum(yaw) / len(yaw)),
            'effort': effort, 'chattering_per_s': chatter, 'saturation_share': share,
            'k_hat_final': list(fields['k_hat'][index[-1]]),
            'sigma_hat_final': list(fields['sigma_hat'][index[-1]])}


def test_metrics_match_hand_computation(synthetic):
    fields, log = synthetic
    assert len(log) == 11
    phases = [(0.0, 0.5), (0.5, 1.0)]
    rows = compute_metrics(log, phases)
    # [0, 0.5) holds samples 0..4; the last phase is closed: [0.5, 1.0] holds 5..10.
    for row, index in zip(rows, ([0, 1, 2, 3, 4], [5, 6, 7, 8, 9, 10])):
        expected = _hand_metrics(fields, index, 0.1)
        assert row['samples'] == len(index)
        for key, value in expected.items():
            assert_allclose(row[key], value, rtol=1e-12, atol=1e-12, err_msg=key)
    assert (rows[0]['start_s'], rows[0]['end_s']) == (0.0, 0.5)


def test_wrapped_yaw_error_counts_as_small(synthetic):
    fields, log = synthetic
    row = compute_metrics(log, [(0.4, 0.45)])[0]            # sample 4 alone
    assert row['samples'] == 1
    assert_allclose(row['rmse_yaw_rad'], 2 * math.pi - 6.2, atol=1e-12)
    assert math.isnan(row['chattering_per_s'][0])          # one sample spans no time


def test_empty_phase_gives_nan(synthetic):
    _, log = synthetic
    row = compute_metrics(log, [(5.0, 6.0)])[0]
    assert row['samples'] == 0
    assert math.isnan(row['rmse_position_m']) and math.isnan(row['k_hat_final'][0])


def test_log_from_a_bag_layout_in_another_order(synthetic):
    fields, log = synthetic
    labels = list(reversed(INTERNALS_LAYOUT))
    parts = []
    stack = _stack(fields, 11)
    offsets, offset = {}, 0
    for name, size in INTERNALS_LAYOUT:
        offsets[name] = (offset, size)
        offset += size
    for name, size in labels:
        start, _ = offsets[name]
        parts.append(stack[:, start:start + size])
    reordered = FlightLog.from_internals(np.hstack(parts), labels)
    assert_allclose(reordered.position_m, log.position_m)
    assert_allclose(reordered.stamp_s, log.stamp_s)
    with pytest.raises(ValueError, match='no field'):
        FlightLog.from_internals(np.zeros((3, 4)), [('stamp_s', 1), ('inputs', 3)])


def test_divergence_of_logs(synthetic):
    fields, log = synthetic
    assert not is_diverged(log)
    for name, row, value in (('position_m', 3, [np.nan, 0, 0]),
                             ('position_m', 8, fields['position_desired_m'][8] + [0, 0, 50.5]),
                             ('euler_rad', 5, [2.0, 0.0, 0.0]),          # 115 deg roll
                             ('inputs', 1, [np.inf, 0, 0, 0])):
        changed = {k: np.array(v, copy=True) for k, v in fields.items()}
        changed[name][row] = value
        assert is_diverged(FlightLog.from_internals(_stack(changed, 11))), name
    assert not is_diverged(FlightLog.from_internals(np.zeros((0, INTERNALS_SIZE))))


def test_divergence_of_states():
    reference = ReferenceSample(np.zeros(3), np.zeros(3), np.zeros(3), 0.0)

    def state(position=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.0)):
        return VehicleState(np.array(position), np.zeros(3), euler_to_quat(*euler), np.zeros(3))

    assert not state_diverged(state(position=(30.0, 30.0, 0.0)), reference)     # 42 m
    assert state_diverged(state(position=(40.0, 40.0, 0.0)), reference)         # 57 m
    assert not state_diverged(state(euler=(1.5, 0.0, 0.0)), reference)          # 86 deg
    assert not state_diverged(state(euler=(1.2, 1.2, 0.0)), reference)          # 82 deg tilt
    assert state_diverged(state(euler=(2.0, 0.3, 0.0)), reference)              # 113 deg
    assert state_diverged(state(position=(np.nan, 0.0, 0.0)), reference)


def test_worst_position_error_counts_from_the_given_time_only():
    from anfitsmc_ros.core.batch import run_closed_loop
    from anfitsmc_ros.core.metrics import worst_position_error
    from anfitsmc_ros.core.scenario import disturbance_onset_s, load_scenario, scenario_path
    scenario = load_scenario(scenario_path('hover'))     # starts 1 m below, push from 5 s
    assert disturbance_onset_s(scenario) == 5.0
    log, _ = run_closed_loop(scenario, 'anfitsmc')
    error_m = log.position_error_m()
    whole_m, whole_at_s = worst_position_error(log)
    assert (whole_m, whole_at_s) == (float(error_m.max()), float(log.stamp_s[error_m.argmax()]))
    assert whole_at_s == 0.0 and whole_m == pytest.approx(1.0)
    after_m, after_at_s = worst_position_error(log, 5.0)
    assert after_at_s >= 5.0 and after_m == float(error_m[log.stamp_s >= 5.0].max())
    assert after_m < 0.5 * whole_m
    assert all(math.isnan(v) for v in worst_position_error(log, 1e9))
