# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The paper model, the rigid body, RK4 and the plant against independent computations."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.core import mixer
from anfitsmc_ros.core.dynamics import (paper_model_rhs, rigid_body_rhs, rk4_step,
                                        rk4_step_stages)
from anfitsmc_ros.core.frames import (euler_rates_from_body_rates, euler_to_quat,
                                      quat_to_euler, quat_to_rotation_matrix)
from anfitsmc_ros.core.plant import Plant
from anfitsmc_ros.core.schedules import MotorFault, Schedule, ScheduleTerm
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle


@pytest.fixture(scope='module')
def vehicle():
    return load_vehicle()


def _state(position=(0.0, 0.0, 2.0), velocity=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.0),
           rates=(0.0, 0.0, 0.0)) -> VehicleState:
    return VehicleState(np.array(position, float), np.array(velocity, float),
                        euler_to_quat(*euler), np.array(rates, float))


def test_paper_model_against_a_hand_computation(vehicle):
    m, g = vehicle.mass_kg, vehicle.gravity_mps2
    inertia = np.array(vehicle.inertia_kgm2)
    drag = np.array(vehicle.drag_linear_n_s_per_m)
    damping = np.array(vehicle.drag_angular_nm_s_per_rad)
    x = np.array([1.0, -2.0, 3.0, 0.4, -0.3, 0.2, 0.1, -0.2, 0.7, 0.5, -0.4, 0.3])
    u = np.array([23.0, 0.05, -0.04, 0.01, 0.3, -0.2, 0.1, 1.5, -2.5, 0.7])
    # Translation: thrust along body z rotated into the world by the ZYX rotation matrix.
    euler = x[6:9]
    rotation = quat_to_rotation_matrix(euler_to_quat(*euler))
    accel = rotation @ np.array([0.0, 0.0, u[0]]) / m - [0.0, 0.0, g] - drag / m * x[3:6] + u[4:7]
    # Attitude: the paper's decoupled Euler-angle equations written out axis by axis.
    ixx, iyy, izz = inertia
    rates = x[9:12]
    angular = np.array([
        (iyy - izz) / ixx * rates[1] * rates[2] + u[1] / ixx - damping[0] / ixx * rates[0],
        (izz - ixx) / iyy * rates[0] * rates[2] + u[2] / iyy - damping[1] / iyy * rates[1],
        (ixx - iyy) / izz * rates[0] * rates[1] + u[3] / izz - damping[2] / izz * rates[2],
    ]) + u[7:10]
    expected = np.concatenate([x[3:6], accel, rates, angular])
    assert_allclose(paper_model_rhs(0.0, x, u, vehicle), expected, rtol=1e-12, atol=1e-12)
    # Without disturbance entries the disturbance is zero.
    assert_allclose(paper_model_rhs(0.0, x, u[:4], vehicle),
                    expected - np.concatenate([np.zeros(3), u[4:7], np.zeros(3), u[7:10]]),
                    rtol=1e-12, atol=1e-12)


def _falling_body(params, z0, v0, thrust, t):
    """z(t), v(t) of z'' = (T/m) - g - (k/m) z' (exact)."""
    m, k, g = params.mass_kg, params.drag_linear_n_s_per_m[2], params.gravity_mps2
    a = thrust / m - g
    rate = k / m
    v_inf = a / rate
    v = v_inf + (v0 - v_inf) * math.exp(-rate * t)
    z = z0 + v_inf * t + (v0 - v_inf) / rate * (1.0 - math.exp(-rate * t))
    return z, v


def _integrate(params, h_s, t_end_s, x0, u):
    x = list(x0)
    for i in range(int(round(t_end_s / h_s))):
        x = rk4_step(paper_model_rhs, i * h_s, x, u, h_s, params)
    return np.array(x)


def test_rk4_against_a_falling_body_with_drag(vehicle):
    # Strong drag: a visible exponential.
    params = dataclasses.replace(vehicle, drag_linear_n_s_per_m=(0.5, 0.5, 1.5))
    x0 = [0.0, 0.0, 10.0, 0.0, 0.0, 3.0] + [0.0] * 6
    thrust = 4.0
    z, v = _falling_body(params, 10.0, 3.0, thrust, 2.0)
    x = _integrate(params, 1e-3, 2.0, x0, [thrust, 0.0, 0.0, 0.0])
    assert_allclose(x[2], z, rtol=0, atol=1e-10)
    assert_allclose(x[5], v, rtol=0, atol=1e-10)
    # Fourth order: halving the step divides the error by about 16.
    coarse = abs(_integrate(params, 0.2, 2.0, x0, [thrust, 0, 0, 0])[2] - z)
    fine = abs(_integrate(params, 0.1, 2.0, x0, [thrust, 0, 0, 0])[2] - z)
    assert 12.0 < coarse / fine < 20.0


def test_rk4_with_time_varying_input_evaluates_it_at_the_stage_times(vehicle):
    x = [0.0] * 12
    times = []

    def u_of_t(t):
        times.append(t)
        return [vehicle.mass_kg * vehicle.gravity_mps2 + t, 0.0, 0.0, 0.0]

    stepped = rk4_step(paper_model_rhs, 0.3, x, u_of_t, 0.01, vehicle)
    assert_allclose(times, [0.3, 0.305, 0.31])
    staged = rk4_step_stages(lambda t, state, u: paper_model_rhs(t, state, u, vehicle), 0.3, x,
                             [u_of_t(t) for t in (0.3, 0.305, 0.31)], 0.01)
    assert stepped == staged


def _hover_plant(vehicle, model, **kwargs):
    return Plant(model, vehicle, _state(**kwargs.pop('state', {})), 1_000_000, **kwargs)


def test_rigid_body_hovers_at_the_mixer_trim(vehicle):
    weight = vehicle.mass_kg * vehicle.gravity_mps2
    hover_speed = mixer.hover_motor_speed_radps(vehicle)
    state = [0.0, 0.0, 2.0, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0]
    assert_allclose(rigid_body_rhs(0.0, state, [hover_speed] * 4, vehicle), np.zeros(13),
                    atol=1e-12)
    plant = _hover_plant(vehicle, 'rigid_body')
    for _ in range(250 * 5):                             # 5 s at 250 Hz
        plant.step([weight, 0.0, 0.0, 0.0], 4_000_000)
    assert plant.t_ns == 5 * 10 ** 9
    assert_allclose(plant.motor_speeds_radps(), [hover_speed] * 4, rtol=1e-12)
    final = plant.state()
    assert_allclose(final.position_m, [0.0, 0.0, 2.0], atol=1e-9)
    assert_allclose(final.velocity_mps, np.zeros(3), atol=1e-9)
    assert_allclose(final.quaternion_wxyz, [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    # A little more thrust and it climbs at the acceleration the mixer predicts.
    plant.step([weight + 2.0, 0.0, 0.0, 0.0], 1_000_000)
    assert plant.state().velocity_mps[2] > 0.0


def test_rigid_body_and_paper_model_agree_for_small_motions(vehicle):
    weight = vehicle.mass_kg * vehicle.gravity_mps2
    inputs = [weight * 1.01, 2e-4, -1.5e-4, 1e-4]
    start = {'euler': (0.01, -0.02, 0.4), 'rates': (0.01, 0.0, -0.01)}
    paper = _hover_plant(vehicle, 'paper', state=dict(start))
    rigid = _hover_plant(vehicle, 'rigid_body', state=dict(start))
    for _ in range(100):                                  # 0.4 s
        paper.step(inputs, 4_000_000)
        rigid.step(inputs, 4_000_000)
    a, b = paper.state(), rigid.state()
    moved = np.linalg.norm(a.position_m - [0.0, 0.0, 2.0])
    assert moved > 0.01
    assert np.linalg.norm(a.position_m - b.position_m) < 1e-3 * moved
    euler_a, euler_b = quat_to_euler(a.quaternion_wxyz), quat_to_euler(b.quaternion_wxyz)
    turned = np.linalg.norm(euler_a - np.array(start['euler']))
    assert turned > 1e-3
    assert np.linalg.norm(euler_a - euler_b) < 1e-2 * turned
    # Body rates differ from Euler rates at first order in the tilt (a few hundredths here).
    spin = np.max(np.abs(a.body_rates_radps))
    assert np.max(np.abs(a.body_rates_radps - b.body_rates_radps)) < 0.05 * spin


def test_motor_loss_reduces_thrust_and_tilts_toward_the_weak_motor(vehicle):
    c, d, k = vehicle.thrust_coeff_n_s2, vehicle.arm_length_m, vehicle.torque_coeff_nm_s2
    m, g = vehicle.mass_kg, vehicle.gravity_mps2
    iyy, izz = vehicle.inertia_kgm2[1:]
    w = mixer.hover_motor_speed_radps(vehicle)
    state = [0.0, 0.0, 2.0, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0]
    healthy = rigid_body_rhs(0.0, state, [w] * 4 + [1.0] * 4, vehicle)
    weak = rigid_body_rhs(0.0, state, [w] * 4 + [0.7, 1.0, 1.0, 1.0], vehicle)
    assert_allclose(healthy[5], 0.0, atol=1e-12)
    assert_allclose(weak[5], 3.7 * c * w * w / m - g, rtol=1e-12)
    assert weak[5] < healthy[5]
    # Motor 1 (front) weaker: net pitch torque d*c*0.3*w^2 about +y, yaw torque -0.3*k*w^2.
    assert_allclose(weak[11], d * c * 0.3 * w * w / iyy, rtol=1e-12)
    assert_allclose(weak[12], -0.3 * k * w * w / izz, rtol=1e-12)


def test_motor_fault_switches_on_at_its_time_in_the_plant(vehicle):
    weight = vehicle.mass_kg * vehicle.gravity_mps2
    plant = _hover_plant(vehicle, 'rigid_body', motor_faults=[MotorFault(1.0, math.inf, 2, 0.7)])
    for _ in range(250):
        plant.step([weight, 0.0, 0.0, 0.0], 4_000_000)
    assert_allclose(plant.state().position_m, [0.0, 0.0, 2.0], atol=1e-9)
    plant.step([weight, 0.0, 0.0, 0.0], 4_000_000 * 25)   # 0.1 s with motor 2 weak
    after = plant.state()
    assert after.velocity_mps[2] < -1e-3
    # Motor 2 is on the right (-y): the right side drops, a positive roll about body x.
    assert after.body_rates_radps[0] > 1e-3
    assert plant.motor_speeds_radps()[1] == pytest.approx(mixer.hover_motor_speed_radps(vehicle))


def test_quaternion_stays_unit_while_rotating(vehicle):
    weight = vehicle.mass_kg * vehicle.gravity_mps2
    plant = _hover_plant(vehicle, 'rigid_body', state={'rates': (3.0, -2.0, 5.0)})
    for _ in range(500):
        plant.step([weight, 0.01, -0.02, 0.005], 4_000_000)
    assert abs(np.linalg.norm(plant.state().quaternion_wxyz) - 1.0) < 1e-12


def test_plant_applies_a_sine_disturbance_at_the_stage_times(vehicle):
    """Check x'' = A sin(w t) on a drag-free vehicle: x(t) = A/w (t - sin(w t)/w)."""
    params = dataclasses.replace(vehicle, drag_linear_n_s_per_m=(0.0, 0.0, 0.0))
    amplitude, frequency = 2.0, 1.5
    schedule = Schedule([ScheduleTerm(0.0, math.inf, (0,), 'sin', amplitude, frequency)], 6)
    weight = params.mass_kg * params.gravity_mps2
    plant = Plant('paper', params, _state(), 1_000_000, disturbances=schedule)
    for _ in range(500):
        plant.step([weight, 0.0, 0.0, 0.0], 4_000_000)
    w = 2 * math.pi * frequency
    t = 2.0
    assert_allclose(plant.state().position_m[0], amplitude / w * (t - math.sin(w * t) / w),
                    atol=1e-10)
    assert_allclose(plant.state().velocity_mps[0], amplitude / w * (1 - math.cos(w * t)),
                    atol=1e-10)
    assert_allclose(plant.disturbance(), [amplitude * math.sin(w * t), 0, 0, 0, 0, 0], atol=1e-12)


def test_plant_adds_actuator_faults_to_the_commanded_inputs(vehicle):
    """U_r = U_ra + f_r: a -m g/2 thrust fault from 0.5 s halves the net thrust."""
    params = dataclasses.replace(vehicle, drag_linear_n_s_per_m=(0.0, 0.0, 0.0))
    weight = params.mass_kg * params.gravity_mps2
    faults = Schedule([ScheduleTerm(0.5, math.inf, (0,), 'constant', -weight / 2)], 4)
    plant = Plant('paper', params, _state(), 1_000_000, actuator_faults=faults)
    for _ in range(250):                                   # 1 s, fault for the last 0.5 s
        plant.step([weight, 0.0, 0.0, 0.0], 4_000_000)
    g = params.gravity_mps2
    assert_allclose(plant.state().position_m[2], 2.0 - 0.5 * (g / 2) * 0.5 ** 2, atol=1e-10)
    assert_allclose(plant.applied_inputs(), [weight / 2, 0, 0, 0])


def test_paper_plant_reports_body_rates_and_quaternion(vehicle):
    euler = (0.2, -0.3, 1.1)
    rates = (0.4, -0.5, 0.6)
    plant = _hover_plant(vehicle, 'paper', state={'euler': euler, 'rates': rates})
    state = plant.state()
    assert_allclose(state.quaternion_wxyz, euler_to_quat(*euler), atol=1e-14)
    assert_allclose(state.body_rates_radps, rates, atol=1e-14)
    raw = plant.raw_state()
    assert_allclose(raw[6:9], euler, atol=1e-14)
    assert_allclose(raw[9:12], euler_rates_from_body_rates(np.array(euler), np.array(rates)),
                    atol=1e-14)


def test_plant_refuses_bad_inputs_and_durations(vehicle):
    plant = _hover_plant(vehicle, 'paper')
    with pytest.raises(ValueError, match='finite'):
        plant.step([float('nan'), 0, 0, 0], 4_000_000)
    with pytest.raises(ValueError, match='4 finite'):
        plant.step([1.0, 0, 0], 4_000_000)
    with pytest.raises(ValueError, match='multiple of the physics step'):
        plant.step([1.0, 0, 0, 0], 1_500_000)
    with pytest.raises(ValueError, match='rigid_body'):
        _hover_plant(vehicle, 'paper', motor_faults=[MotorFault(0.0, math.inf, 1, 0.5)])
    assert plant.t_ns == 0


def test_one_long_step_equals_several_short_ones_across_a_switch(vehicle):
    """Holding inputs for 8 ms at once or as 8 x 1 ms gives the same state, switch included."""
    schedule = Schedule([ScheduleTerm(0.004, math.inf, (0, 4), 'sin', 1.0, 1.5),
                         ScheduleTerm(0.004, math.inf, (2,), 'constant', 0.3)], 6)
    faults = Schedule([ScheduleTerm(0.002, 0.006, (1,), 'constant', 0.01)], 4)
    inputs = [20.0, 0.001, -0.002, 0.0005]
    for model in ('paper', 'rigid_body'):
        extra = {'motor_faults': [MotorFault(0.005, math.inf, 3, 0.8)]} if model == 'rigid_body' \
            else {}
        once = Plant(model, vehicle, _state(), 1_000_000, disturbances=schedule,
                     actuator_faults=faults, **extra)
        split = Plant(model, vehicle, _state(), 1_000_000, disturbances=schedule,
                      actuator_faults=faults, **extra)
        once.step(inputs, 8_000_000)
        for _ in range(8):
            split.step(inputs, 1_000_000)
        assert once.t_ns == split.t_ns == 8_000_000
        assert np.array_equal(once.raw_state(), split.raw_state()), model
