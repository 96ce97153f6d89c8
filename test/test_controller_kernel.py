# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The compiled controller kernel (core.controllers.step) called as a compiled loop calls it."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.core.config import config_dir
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES, load_gains, make_controller
from anfitsmc_ros.core.controllers import step as kernel_step
from anfitsmc_ros.core.controllers.layout import KEPT_FIELDS
from anfitsmc_ros.core.frames import euler_to_quat
from anfitsmc_ros.core.internals import INTERNALS_SIZE, pack, unpack
from anfitsmc_ros.core.jit import kernel
from anfitsmc_ros.core.types import (REFERENCE_RECORD, STATE_RECORD, ReferenceSample,
                                     VehicleState, as_floats, state_of_record)
from anfitsmc_ros.core.vehicle import load_vehicle

VEHICLE = load_vehicle()
GAINS = load_gains()
# The paper's law as the numpy reference writes it (no leakage, no dead zone): Table 2's file.
TABLE2 = load_gains(config_dir() / 'controller_table2.yaml')
DT_S = 0.004


def state_array(position, velocity=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.0),
                rates=(0.0, 0.0, 0.0)) -> np.void:
    records = np.zeros(1, STATE_RECORD)
    as_floats(records)[0] = np.concatenate((position, velocity, euler_to_quat(*euler), rates))
    return records[0]


def reference_array(position, velocity=(0.0, 0.0, 0.0), acceleration=(0.0, 0.0, 0.0),
                    yaw=(0.0, 0.0, 0.0)) -> np.void:
    records = np.zeros(1, REFERENCE_RECORD)
    as_floats(records)[0] = np.concatenate((position, velocity, acceleration, yaw))
    return records[0]


def as_objects(x: np.void, r: np.void) -> tuple[VehicleState, ReferenceSample]:
    return (state_of_record(x),
            ReferenceSample(r['position_m'].copy(), r['velocity_mps'].copy(),
                            r['acceleration_mps2'].copy(), float(r['yaw_rad']),
                            float(r['yaw_rate_radps']), float(r['yaw_acceleration_radps2'])))


def call(controller, t_s, x, r, step_s):
    row, quat = np.zeros(INTERNALS_SIZE), np.zeros(4)
    status = kernel_step.controller_step(controller.kernel_args(), t_s, x, r, step_s, row, quat)
    return status, row, quat


def test_anfitsmc_channel_against_the_law_written_with_numpy():
    ctrl = make_controller('anfitsmc', VEHICLE, TABLE2, DT_S)
    states = ctrl.kernel_args().states
    states[0]['integral'], states[0]['k_hat'], states[0]['sigma_hat'] = 0.012, 0.05, 0.2
    g = TABLE2['anfitsmc']
    x = state_array([0.93, 0.0, 2.0], [0.38, 0.0, 0.0])
    r = reference_array([1.0, 0.0, 2.0], [0.5, 0.0, 0.0], [0.3, 0.0, 0.0])
    status, row, _ = call(ctrl, 0.0, x, r, DT_S)
    assert status == kernel_step.OK
    e, de, v, m = 1.0 - 0.93, 0.5 - 0.38, 0.38, VEHICLE.mass_kg
    eta, mu, p, n = g['eta'][0], g['mu'][0], g['p'][0], g['n'][0]
    s = 0.012 + e + eta * np.sign(e) * np.abs(e) ** p + mu * np.sign(de) * np.abs(de) ** n
    a = (0.3 + (e + de) * max(abs(de), g['epsilon']) ** (1.0 - n) / (mu * n)
         + eta * p / (mu * n) * abs(e) ** (p - 1.0) * np.sign(de) * abs(de) ** (2.0 - n)
         + 0.05 / m * v + 0.2 * np.tanh(s / g['b'][0]) + g['h'][0] * s)
    fields = unpack(row)
    assert not fields['saturated'][:2].any()
    assert_allclose(fields['surface'][0], s, rtol=1e-12)
    assert_allclose(fields['virtual_accel_mps2'][0], a, rtol=1e-12)
    # The states after the update: explicit Euler of the integral and of both adaptation laws.
    assert_allclose(ctrl.integral[0], 0.012 + DT_S * e, rtol=1e-12)
    assert_allclose(ctrl.k_hat[0], 0.05 + DT_S * g['gamma'][0] / m * v * s, rtol=1e-12)
    assert_allclose(ctrl.sigma_hat[0],
                    0.2 + DT_S * g['lambda'][0] * s * np.tanh(s / g['b'][0]), rtol=1e-12)
    assert_allclose(fields['k_hat'][0], ctrl.k_hat[0], rtol=0.0)


@pytest.mark.parametrize('name', CONTROLLER_TYPES)
def test_the_row_is_the_packed_command_of_update(name):
    flown = make_controller(name, VEHICLE, GAINS, DT_S)
    called = make_controller(name, VEHICLE, GAINS, DT_S)
    x = state_array([2.9, 0.1, 1.8], [0.2, -0.1, 0.3], (0.05, -0.03, 0.2), (0.1, -0.2, 0.05))
    r = reference_array([3.0, 0.0, 2.0], [0.0, 3.0, 0.0], [-0.5, 0.0, 0.0], (0.1, 0.5, 0.0))
    for k in range(3):
        t_s = k * DT_S
        state, reference = as_objects(x, r)
        command = flown.update(t_s, state, reference)
        status, row, quat = call(called, t_s, x, r, DT_S)
        assert status == kernel_step.OK
        assert np.array_equal(row, pack(t_s, reference, command))
        assert np.array_equal(quat, command.attitude_wxyz)
    assert called.integral == flown.integral


def _law_arrays(controller) -> dict[str, np.ndarray]:
    memory = controller.kernel_args()
    return {name: np.array(getattr(memory, name), copy=True) for name in KEPT_FIELDS}


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    if a.dtype.names:           # a record: field by field
        return all(_same(a[name], b[name]) for name in a.dtype.names)
    return np.array_equal(a, b, equal_nan=True)


def _changed(a: np.ndarray) -> bool:
    if a.dtype.names:
        return any(_changed(a[name]) for name in a.dtype.names)
    return bool(np.any(a != 0))


REFUSED = [
    ('state NaN', state_array([math.nan, 0.0, 2.0]), None, DT_S, kernel_step.STATE_NONFINITE),
    ('reference Inf', None, reference_array([0.0, math.inf, 2.0]), DT_S,
     kernel_step.REFERENCE_NONFINITE),
    ('errors beyond the largest float', state_array([1.7e308, 0.0, 2.0]),
     reference_array([-1.7e308, 0.0, 2.0]), DT_S, None),
    ('step 0', None, None, 0.0, kernel_step.STEP_INVALID),
    ('step NaN', None, None, math.nan, kernel_step.STEP_INVALID),
    ('step -1 s', None, None, -1.0, kernel_step.STEP_INVALID),
    ('step without coefficients', None, None, 0.9 * DT_S, kernel_step.FILTER_STEP_UNKNOWN),
]


@pytest.mark.parametrize('delay_s', [0.0, 0.012], ids=['odometry_now', 'predicted'])
@pytest.mark.parametrize('name', CONTROLLER_TYPES)
@pytest.mark.parametrize('what, x, r, step_s, expected', REFUSED, ids=[c[0] for c in REFUSED])
def test_a_refusal_leaves_every_state_array_and_the_output_unchanged(name, what, x, r, step_s,
                                                                     expected, delay_s):
    gains = copy.deepcopy(GAINS)
    gains['allocation']['odometry_delay_s'] = delay_s
    ctrl = make_controller(name, VEHICLE, gains, DT_S)
    good_x = state_array([2.9, 0.1, 1.8], [0.2, -0.1, 0.3], (0.05, -0.03, 0.2))
    good_r = reference_array([3.0, 0.0, 2.0], [0.0, 3.0, 0.0])
    for k in range(5):
        assert call(ctrl, k * DT_S, good_x, good_r, DT_S)[0] == kernel_step.OK
    before = _law_arrays(ctrl)
    # states that can change; a law with no states and its own attitude stage (no command
    # filter) keeps nothing between updates unless it predicts.
    keeps_nothing = not ctrl.law.states and ctrl.law.attitude is not None and delay_s == 0.0
    assert keeps_nothing or any(_changed(before[name]) for name in (
        'states', 'filters', 'counters', 'history', 'observer'))
    row, quat = np.full(INTERNALS_SIZE, 7.0), np.full(4, 7.0)
    status = kernel_step.controller_step(ctrl.kernel_args(), 5 * DT_S,
                                         good_x if x is None else x,
                                         good_r if r is None else r, step_s, row, quat)
    if expected is None:        # overflow: which code depends on the law's arithmetic
        assert status in (kernel_step.LAW_NONFINITE, kernel_step.POWER_OVERFLOW,
                          kernel_step.STATES_OVERFLOW)
    else:
        assert status == expected
    after = _law_arrays(ctrl)
    for name in KEPT_FIELDS:
        assert _same(before[name], after[name]), name
    assert np.all(row == 7.0) and np.all(quat == 7.0)


def test_a_held_step_answers_counts_and_changes_no_state():
    ctrl = make_controller('anfitsmc', VEHICLE, GAINS, DT_S)
    x = state_array([2.9, 0.1, 1.8], [0.2, -0.1, 0.3])
    r = reference_array([3.0, 0.0, 2.0], [0.0, 3.0, 0.0])
    for k in range(5):
        call(ctrl, k * DT_S, x, r, DT_S)
    before = _law_arrays(ctrl)
    status, row, _ = call(ctrl, 1.0, x, r, 3.5 * DT_S)
    assert status == kernel_step.OK and np.all(np.isfinite(row))
    after = _law_arrays(ctrl)
    assert after['counters'][0]['held'] == before['counters'][0]['held'] + 1 \
        == ctrl.steps_held
    for name in KEPT_FIELDS:
        assert name == 'counters' or _same(before[name], after[name]), name


@kernel
def _compiled_flight(controller_args, x, r, step_s, steps, rows, quats):
    for k in range(steps):
        status = kernel_step.controller_step(controller_args, k * step_s, x, r, step_s,
                                             rows[k], quats[k])
        if status != 0:
            return status
    return 0


@pytest.mark.parametrize('name', CONTROLLER_TYPES)
def test_a_compiled_loop_leaves_the_object_where_update_would(name):
    x = state_array([2.9, 0.1, 1.8], [0.2, -0.1, 0.3], (0.05, -0.03, 0.2), (0.1, -0.2, 0.05))
    r = reference_array([3.0, 0.0, 2.0], [0.0, 3.0, 0.0], [-0.5, 0.0, 0.0], (0.1, 0.5, 0.0))
    steps = 40
    compiled = make_controller(name, VEHICLE, GAINS, DT_S)
    rows, quats = np.zeros((steps, INTERNALS_SIZE)), np.zeros((steps, 4))
    assert _compiled_flight(compiled.kernel_args(), x, r, DT_S, steps, rows, quats) == 0
    python = make_controller(name, VEHICLE, GAINS, DT_S)
    state, reference = as_objects(x, r)
    for k in range(steps):
        command = python.update(k * DT_S, state, reference)
    assert np.array_equal(rows[-1], pack((steps - 1) * DT_S, reference, command))
    assert compiled.integral == python.integral
    assert [(f.value, f.rate, f.acceleration, f.started)
            for f in (compiled.roll_filter, compiled.pitch_filter)] == \
        [(f.value, f.rate, f.acceleration, f.started)
         for f in (python.roll_filter, python.pitch_filter)]
    if name == 'anfitsmc':
        assert compiled.k_hat == python.k_hat and compiled.sigma_hat == python.sigma_hat
