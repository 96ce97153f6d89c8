# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The rotor fault observer and the re-allocation (core.controllers.fault, docs/FAULTS.md).

Flights of the batch loop against the plant: the observer isolates and estimates a known loss,
the allocation scales only the faulty rotor, a recovered rotor returns the vehicle to the law,
nominal flights of every shipped scenario raise no alarm and fly bit for bit as without it.
"""
from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import config_dir, load_yaml
from anfitsmc_ros.core.controllers import fault, load_gains, make_controller, spin
from anfitsmc_ros.core.controllers.gains import gain_rules
from anfitsmc_ros.core.mixer import (inputs_to_motor_speeds_sq, mixing_matrix,
                                     motor_speeds_sq_to_inputs)
from anfitsmc_ros.core.scenario import load_scenario, scenario_from_dict
from anfitsmc_ros.core.types import STATE_RECORD
from anfitsmc_ros.core.vehicle import load_vehicle

LAW = 'anfitsmc'
CONFIG = config_dir()


def _gains(**allocation) -> dict:
    gains = load_gains()
    gains['allocation'].update({'fault_tolerance': True, 'motor_time_constant_s': 0.0,
                                **allocation})
    return gains


def _hover(faults: list, layout: str = 'plus', duration_s: float = 4.0):
    data = {'name': 'hover_fault', 'duration_s': duration_s, 'physics_dt_s': 0.001,
            'control_rate_hz': 250.0, 'model': 'rigid_body',
            'initial_state': {'position_m': [0.0, 0.0, 2.0]},
            'reference': {'type': 'hover', 'position_m': [0.0, 0.0, 2.0], 'yaw_rad': 0.3},
            'vehicle': {'rotor_layout': layout}, 'motor_faults': faults}
    return scenario_from_dict(data)


def _hovering_state() -> np.void:
    states = np.zeros(1, STATE_RECORD)
    states[0]['position_m'] = [0.0, 0.0, 2.0]
    states[0]['quaternion_wxyz'] = [1.0, 0.0, 0.0, 0.0]
    return states[0]


def _first(log, condition) -> float:
    index = np.flatnonzero(condition)
    return float(log.stamp_s[index[0]]) if index.size else np.inf


@pytest.mark.parametrize('layout, motor, effectiveness', [('plus', 2, 0.5), ('x', 3, 0.65)])
def test_a_known_loss_is_isolated_within_0_3_s_and_its_effectiveness_estimated(
        layout, motor, effectiveness):
    scenario = _hover([{'start_s': 1.0, 'motor': motor, 'effectiveness': effectiveness}],
                      layout)
    log, diverged = run_closed_loop(scenario, LAW, gains=_gains())
    assert not diverged
    decision, motors = log.fault_decision[:, 0], log.fault_motor[:, 0]
    before = log.stamp_s < 1.0
    assert np.all(decision[before] == fault.NOMINAL)
    found = _first(log, decision == fault.DEGRADED)
    assert 1.0 < found < 1.3
    settled = log.stamp_s > 2.0
    assert np.all(decision[settled] == fault.DEGRADED) and np.all(motors[settled] == motor)
    estimate = log.rotor_effectiveness[settled, motor - 1]
    assert abs(np.median(estimate) - effectiveness) < 0.05
    others = np.delete(log.rotor_effectiveness[settled], motor - 1, axis=1)
    assert np.all(others == 1.0)


def test_the_degraded_allocation_scales_the_faulty_rotor_alone_and_nominal_is_untouched():
    vehicle = load_vehicle()
    controller = make_controller(LAW, vehicle, _gains(), 0.004)
    f = controller.kernel_args().fault[0]
    inputs = np.array([20.0, 0.05, -0.08, 0.01])
    state = _hovering_state()
    accel = np.zeros(3)
    nominal = inputs.copy()
    fault.reallocate(f, state, accel, nominal)
    assert nominal.tobytes() == inputs.tobytes()
    f['decision'], f['motor'] = fault.DEGRADED, 2
    f['effectiveness'] = [1.0, 1.0, 0.5, 1.0]
    scaled = inputs.copy()
    fault.reallocate(f, state, accel, scaled)
    before = inputs_to_motor_speeds_sq(inputs, vehicle)
    after = inputs_to_motor_speeds_sq(scaled, vehicle)
    np.testing.assert_allclose(after[[0, 1, 3]], before[[0, 1, 3]], rtol=1e-12)
    np.testing.assert_allclose(after[2], 2.0 * before[2], rtol=1e-12)
    # What the rotors then produce is what the law asked for.
    produced = after * np.array([1.0, 1.0, 0.5, 1.0])
    np.testing.assert_allclose(produced, before, rtol=1e-12)


def test_a_lost_rotor_gets_its_command_scaled_at_the_floor_and_the_others_keep_theirs():
    vehicle = load_vehicle()
    controller = make_controller(LAW, vehicle, _gains(fault_three_rotor_flight=False), 0.004)
    f = controller.kernel_args().fault[0]
    f['decision'], f['motor'] = fault.LOST, 1
    f['effectiveness'] = [1.0, 0.05, 1.0, 1.0]
    inputs = np.array([20.0, 0.05, -0.08, 0.01])
    flown = inputs.copy()
    fault.reallocate(f, _hovering_state(), np.zeros(3), flown)
    before = inputs_to_motor_speeds_sq(inputs, vehicle)
    after = inputs_to_motor_speeds_sq(flown, vehicle)
    np.testing.assert_allclose(after[[0, 2, 3]], before[[0, 2, 3]], rtol=1e-12)
    # Scaled by the inverse of the floor, not of the estimate (which would ask 20 times more).
    np.testing.assert_allclose(after[1], before[1] / f['lost_effectiveness'], rtol=1e-12)


def test_a_rotor_that_recovers_returns_the_vehicle_to_the_nominal_allocation():
    scenario = _hover([{'start_s': 1.0, 'end_s': 2.0, 'motor': 1, 'effectiveness': 0.5}],
                      duration_s=4.0)
    log, diverged = run_closed_loop(scenario, LAW, gains=_gains())
    assert not diverged
    decision = log.fault_decision[:, 0]
    assert np.any(decision[(log.stamp_s > 1.0) & (log.stamp_s < 2.0)] == fault.DEGRADED)
    back = _first(log, (log.stamp_s > 2.0) & (decision == fault.NOMINAL))
    # The recovery holds for fault.RECOVER_S before the decision is withdrawn.
    assert 2.0 + fault.RECOVER_S <= back < 2.0 + fault.RECOVER_S + 0.3
    assert np.all(decision[log.stamp_s > back] == fault.NOMINAL)


def test_a_complete_loss_is_declared_lost_naming_the_motor():
    scenario = _hover([{'start_s': 1.0, 'motor': 4, 'effectiveness': 0.0}], duration_s=1.5)
    log, _ = run_closed_loop(scenario, LAW, gains=_gains())
    lost = _first(log, log.fault_decision[:, 0] == fault.LOST)
    assert 1.0 < lost < 1.3
    assert log.fault_motor[log.stamp_s >= lost, 0][0] == 4


def _shipped_nominal() -> list:
    out = []
    for path in sorted((CONFIG / 'scenarios').glob('*.yaml')):
        data = load_yaml(path)
        if data.get('motor_faults') or data.get('actuator_faults'):
            continue
        out.append(path)
    return out


@pytest.mark.parametrize('path', _shipped_nominal(), ids=lambda p: p.stem)
def test_no_false_alarm_on_a_shipped_scenario_and_the_flight_is_bit_for_bit(path):
    scenario = load_scenario(path)
    gains = load_gains()
    on = copy.deepcopy(gains)
    on['allocation']['fault_tolerance'] = True
    flown, diverged = run_closed_loop(scenario, LAW, gains=on)
    plain, plain_diverged = run_closed_loop(scenario, LAW, gains=gains)
    assert diverged == plain_diverged
    assert np.all(flown.fault_decision == fault.NOMINAL)
    assert flown.inputs.tobytes() == plain.inputs.tobytes()
    assert flown.position_m.tobytes() == plain.position_m.tobytes()


def test_the_paper_gains_leave_the_observer_off():
    gains = load_gains(CONFIG / 'controller_table2.yaml')
    assert gains['allocation']['fault_tolerance'] is False
    scenario = _hover([{'start_s': 1.0, 'motor': 2, 'effectiveness': 0.4}], duration_s=1.5)
    log, _ = run_closed_loop(scenario, LAW, gains=gains)
    assert np.all(log.fault_decision == 0) and np.all(log.rotor_effectiveness == 1.0)


def test_the_decision_reads_as_a_diagnostics_level_and_text():
    assert fault.describe(fault.NOMINAL, 0, 1.0) == (0, 'rotors nominal')
    assert fault.describe(fault.DEGRADED, 3, 0.512) == (
        1, 'motor 3 degraded: estimated effectiveness 0.51')
    assert fault.describe(fault.LOST, 1, 0.0)[0] == 2
    assert 'motor 2 stuck' in fault.describe(fault.STUCK, 2, 0.7)[1]


# The flight on three rotors (core.controllers.spin).

def _three_rotor_gains(**allocation) -> dict:
    return _gains(fault_three_rotor_flight=True, motor_time_constant_s=0.01, **allocation)


@pytest.mark.parametrize('layout, motor', [('plus', 0), ('plus', 3), ('x', 0), ('x', 2)])
def test_the_relaxed_hover_balances_the_torques_and_carries_the_weight(layout, motor):
    vehicle = dataclasses.replace(load_vehicle(), rotor_layout=layout)
    hover = spin.relaxed_hover(vehicle, motor, -30.0)
    thrusts = np.zeros(4)
    thrusts[hover.opposite] = hover.opposite_thrust_n
    low, high = hover.pair
    pair_n = hover.total_thrust_n - hover.opposite_thrust_n
    thrusts[low] = thrusts[high] = 0.5 * pair_n
    # The torques the mixer makes of those speeds, against Euler's equations at constant rates.
    inputs = motor_speeds_sq_to_inputs(thrusts / vehicle.thrust_coeff_n_s2, vehicle)
    np.testing.assert_allclose(inputs[0], hover.total_thrust_n, rtol=1e-12)
    w = hover.rates_radps
    inertia = np.array(vehicle.inertia_kgm2)
    damping = np.array(vehicle.drag_angular_nm_s_per_rad)
    np.testing.assert_allclose(inputs[1:], np.cross(w, inertia * w) + damping * w, atol=1e-9)
    assert w[2] == -30.0 and thrusts[motor] == 0.0 and np.all(thrusts >= 0.0)
    # The spin axis is world up: the thrust along it is the weight.
    np.testing.assert_allclose(hover.axis, w / np.linalg.norm(w) * np.sign(w[2]), rtol=1e-12)
    np.testing.assert_allclose(hover.total_thrust_n * hover.axis[2],
                               vehicle.mass_kg * vehicle.gravity_mps2, rtol=1e-12)


def _discretised(a: np.ndarray, b: np.ndarray, period_s: float) -> tuple:
    # Zero-order hold by integrating the augmented system (independent of matrix_exponential).
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    phi, steps = np.eye(n + m), 400
    h = period_s / steps
    for _ in range(steps):
        k1 = block @ phi
        k2 = block @ (phi + 0.5 * h * k1)
        k3 = block @ (phi + 0.5 * h * k2)
        k4 = block @ (phi + h * k3)
        phi = phi + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return phi[:n, :n], phi[:n, n:]


@pytest.mark.parametrize('layout', ['plus', 'x'])
def test_the_lqr_closes_every_point_of_the_spin_up_schedule_stably(layout):
    vehicle = dataclasses.replace(load_vehicle(), rotor_layout=layout)
    design = spin.design(vehicle, 1, 30.0, 0.01, 0.004)
    for k in range(spin.SCHEDULE_POINTS):
        a_d, b_d = _discretised(design.continuous_a[k], design.continuous_b[k], 0.004)
        radius = np.max(np.abs(np.linalg.eigvals(a_d - b_d @ design.gains[k])))
        assert radius < 1.0
    # At the set rate the open loop is not asymptotically stable (the nutation is undamped but
    # for the body's damping, and the direction drifts); the closed loop settles in < 1 s.
    open_radius = np.max(np.abs(np.linalg.eigvals(_discretised(
        design.continuous_a[-1], design.continuous_b[-1], 0.004)[0])))
    assert open_radius > 0.999
    assert design.closed_loop_radius[-1] ** 250 < 0.05


def test_the_doubling_algorithm_solves_the_discrete_riccati_equation():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(4, 4))
    b = rng.normal(size=(4, 2))
    q, r = np.diag([1.0, 2.0, 0.5, 1.0]), np.diag([0.3, 0.7])
    gain = spin.discrete_lqr(a, b, q, r)
    # The plain Riccati iteration, slow but obvious, to the same gain.
    p = q.copy()
    for _ in range(5000):
        p = q + a.T @ p @ a - a.T @ p @ b @ np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    np.testing.assert_allclose(gain, np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a), rtol=1e-8)


def test_a_spin_rate_without_a_relaxed_hover_in_the_rotors_limits_is_refused():
    with pytest.raises(ValueError, match='fault_spin_rate_radps = 20'):
        spin.design(load_vehicle(), 0, 20.0, 0.01, 0.004)
    assert gain_rules('allocation')['fault_spin_rate_radps'].lower == 25.0
    spin.design(load_vehicle(), 0, 25.0, 0.01, 0.004)


def test_a_stuck_rotor_keeps_the_scaled_allocation_with_the_three_rotor_flight_on():
    controller = make_controller(LAW, load_vehicle(), _three_rotor_gains(), 0.004)
    f = controller.kernel_args().fault[0]
    f['decision'], f['motor'] = fault.STUCK, 1
    assert not fault.spinning(f)
    f['decision'] = fault.LOST
    assert fault.spinning(f)


@pytest.mark.parametrize('layout, motor', [('plus', 1), ('x', 3)])
def test_a_complete_loss_is_flown_on_three_rotors_along_the_helix(layout, motor):
    data = load_yaml(CONFIG / 'scenarios' / 'motor_loss.yaml')
    data.update(duration_s=12.0, phases=[[0.0, 5.0], [5.0, 12.0]],
                motor_faults=[{'start_s': 5.0, 'motor': motor, 'effectiveness': 0.0}],
                vehicle={'rotor_layout': layout})
    log, diverged = run_closed_loop(scenario_from_dict(data), LAW, gains=_three_rotor_gains())
    assert not diverged
    t = log.stamp_s
    lost = _first(log, log.fault_decision[:, 0] == fault.LOST)
    assert 5.0 < lost < 5.1
    after = t >= lost
    assert np.all(log.fault_decision[after, 0] == fault.LOST)
    error = log.position_error_m()
    assert np.max(error[after]) < 1.0
    assert np.sqrt(np.mean(error[t >= 7.0] ** 2)) < 0.2
    # The lost rotor is asked for nothing: the three others carry the vehicle.
    unmixing = np.linalg.inv(mixing_matrix(_vehicle(layout)))
    speeds = log.inputs[t >= lost + 0.1] @ unmixing.T
    assert np.all(np.abs(speeds[:, motor - 1]) < 1e-6 * speeds.max())


def _vehicle(layout: str):
    return dataclasses.replace(load_vehicle(), rotor_layout=layout)
