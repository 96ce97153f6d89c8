# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The controller's prediction over the odometry's latency (allocation.odometry_delay_s).

The prediction (prediction.predict_state) is checked against an independent integration of the
rigid body; its bias observer (prediction.observe_bias) against a disturbance of known size; the
mechanism against a flight that late odometry loses and the prediction keeps; and the contracts
(refusals change nothing, reset forgets, the rule bounds the delay).
"""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.controllers import (GainError, InputRefused, load_gains, make_controller,
                                           validate_gains)
from anfitsmc_ros.core.controllers import prediction
from anfitsmc_ros.core.scenario import scenario_from_dict
from anfitsmc_ros.core.types import STATE_RECORD, ReferenceSample, VehicleState, as_floats
from anfitsmc_ros.core.vehicle import load_vehicle

PERIOD_S = 0.004


def _gains(delay_s: float) -> dict:
    gains = load_gains()
    gains['allocation']['odometry_delay_s'] = delay_s
    return gains


def _controller(delay_s: float, law: str = 'anfitsmc'):
    return make_controller(law, load_vehicle(), _gains(delay_s), PERIOD_S)


def _rigid_body_rk4(x: np.ndarray, inputs: np.ndarray, h: float, constants: np.ndarray,
                    drag: np.ndarray, substeps: int = 400) -> np.ndarray:
    """Integrate the rigid body (13-state, world velocity, body rates) with RK4, inputs held.

    Written from the equations, not from the kernel: q' = q (x) (0, w) / 2, Euler's equations
    J w' = tau - w x J w - J D w, m v' = U1 R(q) e3 - m g e3 - m D v.
    """
    c = constants[0]
    mass, g = c['mass_kg'], c['gravity_mps2']
    inertia = np.array([c['scale_roll'], c['scale_pitch'], c['scale_yaw']])

    def derivative(s):
        v, q, w = s[3:6], s[6:10], s[10:13]
        qw, qx, qy, qz = q
        rotation = np.array([
            [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
            [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
            [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)]])
        accel = inputs[0] / mass * rotation[:, 2] - np.array([0, 0, g]) - drag[:3] * v
        omega = np.array([0.0, *w])
        dq = 0.5 * np.array([
            qw * omega[0] - qx * omega[1] - qy * omega[2] - qz * omega[3],
            qw * omega[1] + qx * omega[0] + qy * omega[3] - qz * omega[2],
            qw * omega[2] - qx * omega[3] + qy * omega[0] + qz * omega[1],
            qw * omega[3] + qx * omega[2] - qy * omega[1] + qz * omega[0]])
        dw = (inputs[1:4] - np.cross(w, inertia * w)) / inertia - drag[3:] * w
        return np.concatenate([v, accel, dq, dw])

    dt = h / substeps
    s = x.copy()
    for _ in range(substeps):
        k1 = derivative(s)
        k2 = derivative(s + 0.5 * dt * k1)
        k3 = derivative(s + 0.5 * dt * k2)
        k4 = derivative(s + dt * k3)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        s[6:10] /= np.linalg.norm(s[6:10])
    return s


def test_prediction_flies_the_inputs_sent_since_the_odometry_through_the_rigid_body():
    """A fractional delay: the n-th newest input for the fraction, the newer ones a period."""
    delay_s = 0.0175            # 4 full periods and 1.5 ms of the 5th newest input
    ctrl = _controller(delay_s)
    memory = ctrl.kernel_args()
    gains, constants, counters, history = (memory.gains, memory.constants, memory.counters,
                                           memory.history)
    vehicle = load_vehicle()
    hover_n = vehicle.mass_kg * vehicle.gravity_mps2
    # Six inputs sent, oldest first: only the five newest act over the delay.
    sent = np.array([[0.0, 9.0, 9.0, 9.0],
                     [hover_n * 1.3, 0.02, -0.01, 0.004],
                     [hover_n * 1.1, -0.03, 0.02, 0.0],
                     [hover_n * 0.9, 0.01, 0.03, -0.003],
                     [hover_n * 1.2, 0.0, -0.02, 0.002],
                     [hover_n * 1.0, 0.025, 0.01, 0.001]])
    history[:len(sent)] = sent
    counters['stored'] = len(sent)
    counters['next'] = len(sent) % history.shape[0]
    records = np.zeros(2, STATE_RECORD)
    odometry, predicted = as_floats(records)
    odometry[:] = [1.0, -2.0, 3.0, 0.5, -0.3, 0.2, 0.98, 0.1, -0.12, 0.1, 0.8, -0.6, 0.4]
    records[0]['quaternion_wxyz'] /= np.linalg.norm(records[0]['quaternion_wxyz'])
    prediction.predict_state(memory, np.zeros(6), records[0], records[1])

    drag = gains['drag']
    expected = _rigid_body_rk4(odometry, sent[1], 0.0015, constants, drag)
    for inputs in sent[2:]:
        expected = _rigid_body_rk4(expected, inputs, PERIOD_S, constants, drag)
    # The kernel steps the rates, then rotates by them, then moves: first order in the
    # period, so over 17.5 ms its error is ~1e-4 of the motion.
    assert_allclose(predicted[0:3], expected[0:3], atol=2e-5)
    assert_allclose(predicted[3:6], expected[3:6], atol=1e-3)
    assert_allclose(predicted[6:10], expected[6:10], atol=2e-4)
    assert_allclose(predicted[10:13], expected[10:13], atol=2e-3)
    # And it moved: the odometry itself is far from the vehicle 17.5 ms later.
    assert np.max(np.abs(predicted[10:13] - odometry[10:13])) > 0.03
    assert np.max(np.abs(predicted[3:6] - odometry[3:6])) > 0.01


def test_no_delay_is_no_prediction_bit_for_bit():
    """odometry_delay_s 0 (every shipped gain file) flies exactly as a controller without it."""
    scenario = scenario_from_dict(_delayed_lossy_scenario(0.0), 'test')
    without, _ = run_closed_loop(scenario, 'anfitsmc', gains=load_gains())
    zero, _ = run_closed_loop(scenario, 'anfitsmc', gains=_gains(0.0))
    assert_allclose(zero.inputs, without.inputs, rtol=0, atol=0)


def _delayed_lossy_scenario(delay_s: float) -> dict:
    """Return a held-out case: 20 ms late noisy odometry, 21 ms lag, motor 4 at 55 %, a push."""
    return {
        'name': 'late_and_lossy', 'duration_s': 8.0, 'physics_dt_s': 0.001,
        'control_rate_hz': 250.0, 'model': 'rigid_body',
        'initial_state': {'position_m': [3.0, 0.0, 1.72], 'euler_rad': [0.0, 0.0, 0.0]},
        'reference': {'type': 'helix', 'radius_m': 3.0, 'angular_rate_radps': 1.0,
                      'start_altitude_m': 2.0, 'climb_rate_mps': 0.5, 'yaw_rad': 0.5},
        'phases': [[0.0, 2.5], [2.5, 8.0]],
        'disturbances': [
            {'start_s': 2.69, 'axes': ['x', 'y', 'z'], 'kind': 'sin', 'amplitude': 1.56,
             'frequency_hz': 1.5},
            {'start_s': 2.69, 'axes': ['roll', 'pitch', 'yaw'], 'kind': 'constant',
             'amplitude': 0.99}],
        'motor_faults': [{'start_s': 3.87, 'motor': 4, 'effectiveness': 0.546}],
        'plant_vehicle': {'scale': {'mass_kg': 0.94, 'inertia_kgm2': [0.91, 0.75, 1.14]}},
        'plant': {'motor_time_constant_s': 0.021, 'rotor_drag_n_s_per_m': 0.65},
        'sensing': {'delay_s': delay_s, 'seed': 1272},
    }


def test_prediction_keeps_the_vehicle_that_late_odometry_loses():
    """The mechanism: 20 ms late odometry loses this vehicle; told the delay, it flies.

    The shipped gains both times; told, they keep it within 1 m of the reference.
    """
    scenario = scenario_from_dict(_delayed_lossy_scenario(0.02), 'test')
    blind, blind_diverged = run_closed_loop(scenario, 'anfitsmc', gains=_gains(0.0))
    told, told_diverged = run_closed_loop(scenario, 'anfitsmc', gains=_gains(0.02))
    assert blind_diverged or np.max(blind.position_error_m()[blind.stamp_s >= 2.69]) > 1.0
    assert not told_diverged
    assert np.max(told.position_error_m()[told.stamp_s >= 2.69]) < 1.0


def test_bias_observer_measures_what_the_model_does_not_have():
    """A constant body-torque disturbance of 0.5 rad/s^2 per axis shows up in the estimate."""
    data = _delayed_lossy_scenario(0.008)
    data.update(sensing={'delay_s': 0.008, 'seed': 1, 'noise': {
        'position_m': 0.0, 'velocity_mps': 0.0, 'attitude_rad': 0.0, 'body_rates_radps': 0.0}},
        disturbances=[{'start_s': 1.0, 'axes': ['roll', 'pitch', 'yaw'], 'kind': 'constant',
                       'amplitude': 0.5}],
        motor_faults=[], plant={'motor_time_constant_s': 0.0, 'rotor_drag_n_s_per_m': 0.0},
        plant_vehicle={'scale': {'mass_kg': 1.0, 'inertia_kgm2': [1.0, 1.0, 1.0]}},
        reference={'type': 'hover', 'position_m': [3.0, 0.0, 2.0], 'yaw_rad': 0.0},
        initial_state={'position_m': [3.0, 0.0, 2.0], 'euler_rad': [0.0, 0.0, 0.0]},
        duration_s=3.0, phases=[[0.0, 3.0]])
    scenario = scenario_from_dict(data, 'test')
    ctrl = _controller(0.008)
    _, diverged = run_closed_loop(scenario, 'anfitsmc', controller=ctrl)
    assert not diverged
    bias = ctrl.prediction_bias
    assert_allclose(bias, ctrl.kernel_args().observer[0], rtol=0, atol=0)
    assert_allclose(bias[:3], [0.5, 0.5, 0.5], atol=0.05)
    assert_allclose(bias[3:], [0.0, 0.0, 0.0], atol=0.05)


def _hover_inputs():
    state = VehicleState(position_m=np.array([0.0, 0.0, 1.0]), velocity_mps=np.zeros(3),
                         quaternion_wxyz=np.array([1.0, 0.0, 0.0, 0.0]),
                         body_rates_radps=np.array([0.1, -0.2, 0.05]))
    reference = ReferenceSample(position_m=np.array([0.2, 0.0, 1.0]), velocity_mps=np.zeros(3),
                                acceleration_mps2=np.zeros(3), yaw_rad=0.0, yaw_rate_radps=0.0,
                                yaw_acceleration_radps2=0.0)
    return state, reference


def _prediction_states(ctrl) -> list[np.ndarray]:
    memory = ctrl.kernel_args()
    return [getattr(memory, name).copy() for name in ('counters', 'history', 'observer')]


def test_a_refused_input_leaves_the_prediction_as_it_was_and_reset_forgets_it():
    state, reference = _hover_inputs()
    ctrl = _controller(0.012)
    for k in range(6):
        ctrl.update(k * PERIOD_S, state, reference)
    before = _prediction_states(ctrl)
    assert before[0][0]['stored'] == 4 and before[0][0]['observed'] == 1
    bad = copy.deepcopy(state)
    bad.body_rates_radps = np.array([math.nan, 0.0, 0.0])
    with pytest.raises(InputRefused):
        ctrl.update(6 * PERIOD_S, bad, reference)
    huge = copy.deepcopy(state)
    huge.body_rates_radps = np.array([1e200, 1e200, 0.0])
    with pytest.raises(InputRefused):
        ctrl.update(6 * PERIOD_S, huge, reference)
    for got, want in zip(_prediction_states(ctrl), before):
        assert got.tobytes() == want.tobytes()
    ctrl.reset()
    counters, history, observer = _prediction_states(ctrl)
    assert counters[0]['stored'] == counters[0]['next'] == counters[0]['observed'] == 0
    assert not history.any() and not observer.any()


def test_the_first_updates_predict_over_the_inputs_sent_so_far():
    """Right after start (or reset) the prediction flies the fewer inputs sent so far.

    An update without any answers the odometry as it came.
    """
    state, reference = _hover_inputs()
    told = _controller(0.02)
    blind = _controller(0.0)
    first_told = told.update(0.0, state, reference)
    first_blind = blind.update(0.0, state, reference)
    assert_allclose(first_told.inputs(), first_blind.inputs(), rtol=0, atol=0)
    second_told = told.update(PERIOD_S, state, reference)
    second_blind = blind.update(PERIOD_S, state, reference)
    assert not np.array_equal(second_told.inputs(), second_blind.inputs())


def test_the_logged_position_is_the_odometry_as_it_came():
    state, reference = _hover_inputs()
    ctrl = _controller(0.02)
    for k in range(8):
        command = ctrl.update(k * PERIOD_S, state, reference)
    assert command.internals['position_m'] == tuple(state.position_m)
    assert_allclose(command.internals['euler_rad'], [0.0, 0.0, 0.0], atol=0)


@pytest.mark.parametrize('value', [-0.001, 0.1001, math.nan])
def test_the_delay_rule_refuses_what_cannot_be_predicted(value):
    gains = _gains(0.0)
    gains['allocation']['odometry_delay_s'] = value
    with pytest.raises(GainError, match='allocation.odometry_delay_s'):
        validate_gains('anfitsmc', gains)


@pytest.mark.parametrize('law', ['tsmc', 'ftsmc', 'pid'])
def test_every_law_flies_the_prediction(law):
    """One prediction for all four laws: the comparison between them stays fair."""
    state, reference = _hover_inputs()
    told, blind = _controller(0.012, law), _controller(0.0, law)
    for k in range(5):
        a = told.update(k * PERIOD_S, state, reference)
        b = blind.update(k * PERIOD_S, state, reference)
    assert not np.array_equal(a.inputs(), b.inputs())


def test_a_believed_motor_lag_enters_the_history_as_the_lags_mean_response():
    """History rows are the mean over each period of a first-order lag's response.

    Integrated here numerically from the commands the controller answered with.
    """
    tau_s = 0.02
    gains = _gains(0.012)
    gains['allocation']['motor_time_constant_s'] = tau_s
    ctrl = make_controller('anfitsmc', load_vehicle(), gains, PERIOD_S)
    state, reference = _hover_inputs()
    commands = []
    for k in range(3):
        state = copy.deepcopy(state)
        state.body_rates_radps = state.body_rates_radps * (1.0 + k)
        commands.append(ctrl.update(k * PERIOD_S, state, reference).inputs())
    history = ctrl.kernel_args().history
    t = np.linspace(0.0, PERIOD_S, 20001)
    lag_output = commands[0]            # the lag starts at the first command
    for k, command in enumerate(commands):
        response = command[:, None] + (lag_output - command)[:, None] * np.exp(-t / tau_s)
        mean = np.trapezoid(response, t, axis=1) / PERIOD_S
        assert_allclose(history[k], mean, rtol=1e-8, atol=1e-9)
        lag_output = response[:, -1]
    assert not np.allclose(history[1], commands[1])     # the lag acted


def test_a_sample_that_is_not_one_period_late_holds_the_bias():
    """A late sample (1.5 periods) or a gap would divide the change by the wrong time."""
    state, reference = _hover_inputs()
    ctrl = _controller(0.008)
    for k in range(6):
        moved = copy.deepcopy(state)
        moved.body_rates_radps = state.body_rates_radps * (1.0 + 0.1 * k)
        ctrl.update(k * PERIOD_S, moved, reference)
    observer = ctrl.kernel_args().observer
    before = observer[0].copy()
    assert before.any()
    late = copy.deepcopy(state)
    late.body_rates_radps = state.body_rates_radps * 3.0
    ctrl.update(6.5 * PERIOD_S, late, reference, 1.5 * PERIOD_S)
    assert_allclose(observer[0], before, rtol=0, atol=0)
    ctrl.update(7.5 * PERIOD_S, late, reference, PERIOD_S)
    assert not np.array_equal(observer[0], before)
