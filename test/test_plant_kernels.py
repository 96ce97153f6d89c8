# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The compiled plant kernels against independent computations, and as a compiled loop calls them.

The rigid-body right-hand side against a rotation-matrix formulation in numpy, the schedule
kernel against sums of ``ScheduleTerm.value`` (left limits included), ``advance_plant`` called
from a numba loop against ``Plant.step``, and the odometry kernel's pre-drawn noise stream
against ``OdometryModel.measure``.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.core.config import config_dir
from anfitsmc_ros.core.dynamics import (MODEL_RIGID_BODY, model_params,
                                        rigid_body_rhs_kernel)
from anfitsmc_ros.core.frames import quat_to_rotation_matrix
from anfitsmc_ros.core.jit import kernel
from anfitsmc_ros.core.mixer import mixing_matrix
from anfitsmc_ros.core.plant import advance_plant, make_plant, plant_state_kernel
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.core.schedules import Schedule, ScheduleTerm, schedule_at_kernel
from anfitsmc_ros.core.sensing import OdometryModel, measure_odometry, sensing_from_dict
from anfitsmc_ros.core.types import STATE_RECORD, as_floats, state_of_record
from anfitsmc_ros.core.vehicle import load_vehicle

VEHICLE = load_vehicle()
SCENARIOS = config_dir() / 'scenarios'


def _rigid_body_numpy(vehicle, x, speeds, effectiveness, disturbance, rotor_k, quad_c):
    """dx/dt of the rigid body from R(q), the mixing matrix and I w' = tau - w x I w - k w."""
    m = vehicle.mass_kg
    inertia = np.diag(vehicle.inertia_kgm2)
    low, high = vehicle.motor_speed_min_radps, vehicle.motor_speed_max_radps
    w_sq = effectiveness * np.clip(speeds, low, high) ** 2
    thrust, *torque = mixing_matrix(vehicle) @ w_sq
    rotation = quat_to_rotation_matrix(x[6:10])
    v, omega = x[3:6], x[10:13]
    b3 = rotation[:, 2]
    force = (thrust * b3 - np.array(vehicle.drag_linear_n_s_per_m) * v
             - rotor_k * (v - (b3 @ v) * b3) - quad_c * np.linalg.norm(v) * v)
    accel = force / m - [0.0, 0.0, vehicle.gravity_mps2] + disturbance[:3]
    qw, qv = x[6], x[7:10]
    q_dot = 0.5 * np.concatenate(([-qv @ omega], qw * omega + np.cross(qv, omega)))
    omega_dot = np.linalg.solve(inertia, torque - np.cross(omega, inertia @ omega)
                                - np.array(vehicle.drag_angular_nm_s_per_rad) * omega)
    return np.concatenate((v, accel, q_dot, omega_dot + disturbance[3:]))


@pytest.mark.parametrize('layout', ['plus', 'x'])
def test_rigid_body_kernel_is_the_rotation_matrix_formulation(layout):
    vehicle = dataclasses.replace(VEHICLE, rotor_layout=layout)
    rotor_k, quad_c = 0.3, 0.02
    params = model_params(MODEL_RIGID_BODY, vehicle, 0.0, rotor_k, quad_c)
    rng = np.random.default_rng(5)
    for _ in range(200):
        q = rng.standard_normal(4)
        x = np.concatenate((rng.standard_normal(6), q / np.linalg.norm(q),
                            rng.standard_normal(3)))
        speeds = rng.uniform(-50.0, 800.0, 4)            # beyond both limits too
        effectiveness = rng.uniform(0.3, 1.0, 4)
        disturbance = rng.standard_normal(6)
        out = np.empty(13)
        failed = rigid_body_rhs_kernel(x, np.concatenate((speeds, effectiveness, disturbance)),
                                       params, out)
        assert not failed
        assert_allclose(out, _rigid_body_numpy(vehicle, x, speeds, effectiveness, disturbance,
                                               rotor_k, quad_c), rtol=1e-10, atol=1e-10)


def test_rigid_body_kernel_motor_lag_follows_the_clipped_command():
    params = model_params(MODEL_RIGID_BODY, VEHICLE, 0.02)
    x = np.concatenate(([0.0] * 6, [1.0, 0.0, 0.0, 0.0], [0.0] * 3, [400.0, 410.0, 420.0, 430.0]))
    command = np.array([500.0, 900.0, -5.0, 430.0])
    out = np.empty(17)
    rigid_body_rhs_kernel(x, np.concatenate((command, [1.0] * 4, [0.0] * 6)), params, out)
    clipped = np.clip(command, VEHICLE.motor_speed_min_radps, VEHICLE.motor_speed_max_radps)
    assert_allclose(out[13:], (clipped - x[13:]) / 0.02, rtol=1e-12)
    # The thrust comes from the rotors' own speeds, not the command.
    thrust = VEHICLE.thrust_coeff_n_s2 * np.sum(x[13:] ** 2)
    assert_allclose(out[5], thrust / VEHICLE.mass_kg - VEHICLE.gravity_mps2, rtol=1e-12)


def _term_sum(terms, size, t_s, left):
    """Sum the terms at t_s; the left limit as the value just below t_s."""
    probe = math.nextafter(t_s, -math.inf) if left else t_s
    out = np.zeros(size)
    for term in terms:
        for i in term.channels:
            out[i] += term.value(probe)
    return out


def test_schedule_kernel_is_the_sum_of_its_terms_left_limits_included():
    terms = [ScheduleTerm(0.5, 2.0, (0, 2), 'sin', 1.5, 2.0, 0.3),
             ScheduleTerm(1.0, math.inf, (0,), 'cos', -0.7, 2.0, 0.3),     # shares the wave
             ScheduleTerm(1.0, 3.0, (1, 2), 'constant', 0.25),
             ScheduleTerm(2.0, math.inf, (3,), 'sin', 0.4, 0.5)]
    schedule = Schedule(terms, 4)
    compiled = schedule.compiled()
    out = np.empty(4)
    times = [0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 1e-9, 2.0 + 1e-12]
    for t_s in times:
        for left in (False, True):
            assert not schedule_at_kernel(compiled, t_s, left, out)
            expected = np.zeros(4) if left and t_s == 0.0 else _term_sum(terms, 4, t_s, left)
            assert_allclose(out, expected, rtol=1e-12, atol=1e-12), (t_s, left)
            assert out.tolist() == schedule.at(t_s, left)
    # At a switching time the two limits differ: the constant is on from 1 s, off from 3 s.
    schedule_at_kernel(compiled, 1.0, True, out)
    assert out[1] == 0.0
    schedule_at_kernel(compiled, 3.0, True, out)
    assert out[1] == 0.25
    schedule_at_kernel(compiled, 3.0, False, out)
    assert out[1] == 0.0
    assert schedule.at(-1.0) == [0.0] * 4


@kernel
def _fly_held(plant, x, t_ns, period_ns, steps, inputs, states):
    """Fly held inputs as a compiled closed loop calls the plant: advance, then the state."""
    for k in range(steps):
        t_ns = advance_plant(plant, x, t_ns, period_ns, inputs[k])
        plant_state_kernel(plant.params[0].model, x, states[k])
    return t_ns


@pytest.mark.parametrize('name', ['paper', 'motor_loss', 'stuck_motor', 'realistic'])
def test_advance_plant_from_a_numba_loop_equals_plant_step(name):
    scenario = load_scenario(SCENARIOS / f'{name}.yaml')
    stepped, compiled = make_plant(scenario, VEHICLE), make_plant(scenario, VEHICLE)
    period_ns, steps = scenario.control_period_ns, 1500
    rng = np.random.default_rng(2)
    weight = VEHICLE.mass_kg * VEHICLE.gravity_mps2
    inputs = np.column_stack((weight * (1.0 + 0.05 * rng.standard_normal(steps)),
                              1e-3 * rng.standard_normal((steps, 3))))
    expected = []
    for k in range(steps):
        stepped.step(inputs[k], period_ns)
        state = stepped.state()
        expected.append(np.concatenate((state.position_m, state.velocity_mps,
                                        state.quaternion_wxyz, state.body_rates_radps)))
    states = np.zeros(steps, STATE_RECORD)
    t_ns = _fly_held(compiled.kernel_data(), compiled.kernel_state(), 0, period_ns, steps, inputs,
                     states)
    assert t_ns == stepped.t_ns == steps * period_ns
    assert np.array_equal(compiled.raw_state(), stepped.raw_state())
    assert np.array_equal(as_floats(states), np.array(expected))


def test_advance_plant_overflow_makes_the_state_nan_and_advances_time():
    scenario = load_scenario(SCENARIOS / 'paper.yaml')
    plant = make_plant(scenario, VEHICLE)
    # The roll rate and then the roll angle overflow to inf within the interval.
    plant.step([0.0, 1e307, 0.0, 0.0], scenario.control_period_ns * 50)
    assert plant.t_ns == scenario.control_period_ns * 50
    assert np.all(np.isnan(plant.raw_state()))
    assert not plant.state().is_finite()


def test_odometry_kernel_with_pre_drawn_noise_equals_measure():
    spec = sensing_from_dict({'delay_s': 0.008, 'seed': 9}, 4_000_000, 'test')
    # One (steps, 12) draw is the same stream as steps draws of 12 normals.
    rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
    assert np.array_equal(rng_a.standard_normal((300, 12)),
                          np.array([rng_b.standard_normal(12) for _ in range(300)]))
    by_call, by_kernel = OdometryModel(spec), OdometryModel(spec)
    ring, count, sigmas, normals = by_kernel.kernel_data(300)
    rng = np.random.default_rng(4)
    records = np.zeros(2, STATE_RECORD)
    truth, out = as_floats(records)
    for k in range(300):
        q = rng.standard_normal(4)
        truth[:] = np.concatenate((rng.standard_normal(6), q / np.linalg.norm(q),
                                   rng.standard_normal(3)))
        sample = by_call.measure(state_of_record(records[0]))
        measure_odometry(ring, count, sigmas, records[0], normals[k], records[1])
        assert np.array_equal(out, np.concatenate((sample.position_m, sample.velocity_mps,
                                                   sample.quaternion_wxyz,
                                                   sample.body_rates_radps))), k
    assert count[0] == 300
