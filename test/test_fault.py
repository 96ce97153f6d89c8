# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The rotor fault observer and the re-allocation (core.controllers.fault, docs/FAULTS.md).

Flights of the batch loop against the plant: the observer isolates and estimates a known loss,
the allocation scales only the faulty rotor, a recovered rotor returns the vehicle to the law,
nominal flights of every shipped scenario raise no alarm and fly bit for bit as without it.
"""
from __future__ import annotations

import copy

import numpy as np
import pytest

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import config_dir, load_yaml
from anfitsmc_ros.core.controllers import fault, load_gains, make_controller
from anfitsmc_ros.core.mixer import inputs_to_motor_speeds_sq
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
    controller = make_controller(LAW, vehicle, _gains(), 0.004)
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
