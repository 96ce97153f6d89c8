# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Robust adaptation and anti-windup options of ANFITSMC (docs/CONTROL_LAW.md#robust-adaptation).

Leakage against its closed form, the dead zone, the per-channel anti-windup, and the motor-loss
weakness of Table 2 that the robust gain file removes (docs/CONTROLLERS.md#robust-law).
"""
from __future__ import annotations

import copy
import math

import numpy as np
from numpy.testing import assert_allclose

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import config_dir, load_yaml
from anfitsmc_ros.core.controllers import load_gains, make_controller
from anfitsmc_ros.core.frames import body_rates_from_euler_rates, euler_to_quat
from anfitsmc_ros.core.scenario import scenario_from_dict
from anfitsmc_ros.core.types import ReferenceSample, VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle

VEHICLE = load_vehicle()
DT_S = 0.004
TABLE2 = load_gains(config_dir() / 'controller_table2.yaml')
ROBUST = load_gains(config_dir() / 'controller_robust.yaml')
HOVER = ReferenceSample(np.array([0.0, 0.0, 2.0]), np.zeros(3), np.zeros(3), 0.0)


def make_state(position, velocity=(0, 0, 0), euler=(0, 0, 0), euler_rates=(0, 0, 0)):
    euler = np.asarray(euler, dtype=float)
    return VehicleState(np.asarray(position, float), np.asarray(velocity, float),
                        euler_to_quat(*euler),
                        body_rates_from_euler_rates(euler, np.asarray(euler_rates, float)))


def with_anfitsmc(**changes) -> dict:
    gains = copy.deepcopy(TABLE2)
    gains['anfitsmc'].update(changes)
    return gains


def test_leakage_decays_the_estimates_toward_their_initial_values_as_the_exponential():
    sigma_rest, k_rest = 0.5, [0.1, 0.2, 0.3, 0.01, 0.02, 0.03]
    sigma_leak = [0.7, 0.7, 1.5, 0.2, 0.2, 3.0]
    k_leak = [0.3, 0.3, 0.3, 2.0, 2.0, 2.0]
    gains = with_anfitsmc(sigma_leakage=sigma_leak, k_leakage=k_leak,
                          sigma_hat_initial=[sigma_rest] * 6, k_hat_initial=k_rest)
    ctrl = make_controller('anfitsmc', VEHICLE, gains, DT_S)
    sigma_0, k_0 = [5.0, 4.0, 3.0, 2.0, 1.0, 7.0], [0.9, 0.8, 0.7, 0.09, 0.08, 0.07]
    ctrl.sigma_hat[:], ctrl.k_hat[:] = sigma_0, k_0
    state = make_state([0.0, 0.0, 2.0])        # on the reference at rest: s = 0 on every axis
    steps = 500
    for k in range(steps):
        command = ctrl.update(k * DT_S, state, HOVER)
        assert command.internals['surface'] == (0.0,) * 6
    t_s = steps * DT_S
    assert_allclose(ctrl.sigma_hat, [sigma_rest + (s0 - sigma_rest) * math.exp(-rate * t_s)
                                     for s0, rate in zip(sigma_0, sigma_leak)], rtol=1e-12)
    assert_allclose(ctrl.k_hat, [rest + (k - rest) * math.exp(-rate * t_s)
                                 for k, rest, rate in zip(k_0, k_rest, k_leak)], rtol=1e-12)
    # Without leakage (Table 2) the same flight leaves the estimates where they were.
    ctrl = make_controller('anfitsmc', VEHICLE, TABLE2, DT_S)
    ctrl.sigma_hat[:], ctrl.k_hat[:] = sigma_0, [min(k, 0.1) for k in k_0]
    for k in range(50):
        ctrl.update(k * DT_S, state, HOVER)
    assert ctrl.sigma_hat == sigma_0


def test_dead_zone_freezes_adaptation_and_leakage_while_the_surface_is_inside():
    state = make_state([0.003, -0.002, 2.001], [0.01, -0.01, 0.005], [0.002, -0.001, 0.001],
                       [0.01, -0.02, 0.01])
    start = {'sigma_hat_initial': [0.2] * 6, 'k_hat_initial': [0.05] * 6,
             'sigma_leakage': [0.5] * 6, 'k_leakage': [0.5] * 6}
    inside = make_controller('anfitsmc', VEHICLE,
                             with_anfitsmc(adaptation_deadzone=[0.5] * 6, **start), DT_S)
    outside = make_controller('anfitsmc', VEHICLE,
                              with_anfitsmc(adaptation_deadzone=[1e-6] * 6, **start), DT_S)
    for ctrl in (inside, outside):
        ctrl.sigma_hat[:] = [0.4] * 6
    for k in range(20):
        command = inside.update(k * DT_S, state, HOVER)
        surfaces = np.abs(command.internals['surface'])
        assert np.all(surfaces < 0.5) and np.all(surfaces > 1e-6), surfaces
        outside.update(k * DT_S, state, HOVER)
    assert inside.sigma_hat == [0.4] * 6 and inside.k_hat == [0.05] * 6
    # The same surfaces outside the dead zone adapt (and leak) on every axis.
    assert all(s != 0.4 for s in outside.sigma_hat) and all(k != 0.05 for k in outside.k_hat)
    # The integral is not part of the adaptation: it integrates in the dead zone too.
    assert all(v != 0.0 for v in inside.integral)


def test_per_channel_anti_windup_keeps_integrating_z_while_only_the_tilt_clamps():
    # 40 m behind in x (the tilt clamps) and 0.5 m low (z error, thrust within its limits).
    state = make_state([-40.0, 0.0, 1.5])
    results = {}
    for mode in (0.0, 1.0):
        gains = copy.deepcopy(TABLE2)
        gains['allocation']['anti_windup_per_channel'] = mode
        ctrl = make_controller('anfitsmc', VEHICLE, gains, DT_S)
        command = ctrl.update(0.0, state, HOVER)
        flags = command.internals['saturated']
        assert flags[0] == 0.0 and flags[1] == 1.0       # thrust free, tilt clamped
        results[mode] = ctrl.integral[:3]
    assert results[0.0] == [0.0, 0.0, 0.0]               # the paper: x, y, z hold together
    assert results[1.0][:2] == [0.0, 0.0]                # x, y hold on the tilt ...
    assert results[1.0][2] == DT_S * 0.5                 # ... z integrates its error
    # A thrust saturation (u_z + g at its floor: far above the reference) holds z as well.
    gains = copy.deepcopy(TABLE2)
    gains['allocation']['anti_windup_per_channel'] = 1.0
    ctrl = make_controller('anfitsmc', VEHICLE, gains, DT_S)
    command = ctrl.update(0.0, make_state([0.0, 0.0, 30.0]), HOVER)
    assert command.internals['saturated'][0] == 1.0
    assert ctrl.integral[2] == 0.0


def motor_loss(loss: float):
    data = load_yaml(config_dir() / 'scenarios' / 'motor_loss.yaml')
    data['motor_faults'] = [{'start_s': 5.0, 'motor': 1, 'effectiveness': 1.0 - loss}]
    return scenario_from_dict(data)


def worst_error_after(log, start_s: float) -> float:
    return float(np.max(log.position_error_m()[log.stamp_s >= start_s]))


def test_table2_loses_the_vehicle_at_a_motor_loss_the_robust_file_keeps():
    # Measured (docs/CONTROLLERS.md#robust-law-attitude-stiffness-leakage-dead-zone): Table 2
    # tracks below 10 % loss of motor 1 and diverges above 14 %; the robust file, whose
    # attitude surface is stiff (eta_att = 200), tracks to about 55 %. 30 % sits well inside
    # both margins: the soft attitude surface, not the loss itself, loses the vehicle.
    scenario = motor_loss(0.30)
    _, diverged = run_closed_loop(scenario, 'anfitsmc', gains=TABLE2)
    assert diverged, 'Table 2 now survives 30 % motor loss: re-measure docs/CONTROLLERS.md'
    log, diverged = run_closed_loop(scenario, 'anfitsmc', gains=ROBUST)
    assert not diverged
    assert worst_error_after(log, 5.0) < 0.5
    # The same flight with only eta_att back at Table 2's 3 is lost: eta is the mechanism.
    soft = copy.deepcopy(ROBUST)
    soft['anfitsmc']['eta'] = TABLE2['anfitsmc']['eta']
    _, diverged = run_closed_loop(scenario, 'anfitsmc', gains=soft)
    assert diverged


def test_robust_file_differs_from_table2_only_where_its_header_says():
    for section, values in TABLE2.items():
        if section not in ('anfitsmc', 'allocation'):
            assert ROBUST[section] == values, section
    changed = {key for key, values in TABLE2['anfitsmc'].items()
               if ROBUST['anfitsmc'][key] != values}
    assert changed == {'eta', 'sigma_leakage', 'adaptation_deadzone'}
    assert ROBUST['anfitsmc']['eta'][:3] == TABLE2['anfitsmc']['eta'][:3]
    assert {key for key, value in TABLE2['allocation'].items()
            if ROBUST['allocation'][key] != value} == {'anti_windup_per_channel'}
    # Table 2's file holds the paper's Table 2; the shipped file holds the tuned gains.
    assert TABLE2['anfitsmc']['eta'] == [1.5, 1.5, 1.5, 3.0, 3.0, 3.0]
    assert TABLE2['anfitsmc']['h'] == [5.0, 5.0, 5.0, 7.0, 7.0, 7.0]
    assert load_gains()['anfitsmc'] != TABLE2['anfitsmc']


def test_the_shipped_gains_keep_the_vehicle_through_the_stiff_attitude_surface():
    # The robust tuning found what the measurements pointed at: a stiff attitude surface
    # (eta_att about 100, Table 2: 3). With it the shipped ANFITSMC keeps the vehicle at 30 %
    # loss of a motor; with eta_att alone put back at Table 2's, the same flight is lost.
    shipped = load_gains()
    assert min(shipped['anfitsmc']['eta'][3:]) > 30.0
    scenario = motor_loss(0.30)
    log, diverged = run_closed_loop(scenario, 'anfitsmc', gains=shipped)
    assert not diverged and worst_error_after(log, 5.0) < 0.5
    soft = copy.deepcopy(shipped)
    soft['anfitsmc']['eta'] = soft['anfitsmc']['eta'][:3] + TABLE2['anfitsmc']['eta'][3:]
    _, diverged = run_closed_loop(scenario, 'anfitsmc', gains=soft)
    assert diverged
