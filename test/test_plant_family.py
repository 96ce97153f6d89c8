# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The plant family: X and "+" layouts, motor lag, drag, stuck motors, plant errors, sensing.

Each is checked against an independent computation: the mixer against rotor positions and
r x F, the lag against the exponential, the drag against the rotation matrix, the delay as an
exact shift in samples, the noise by its statistics on a long fixed-seed draw.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import ConfigError, config_dir, load_yaml
from anfitsmc_ros.core.controllers.allocation import limit_torques
from anfitsmc_ros.core.dynamics import RigidBodyModel
from anfitsmc_ros.core.frames import euler_to_quat, quat_to_rotation_matrix
from anfitsmc_ros.core.mixer import (input_limits, mix, mixing_matrix, rotor_coefficients,
                                     unmix)
from anfitsmc_ros.core.plant import Plant, make_plant
from anfitsmc_ros.core.scenario import load_scenario, scenario_from_dict
from anfitsmc_ros.core.sensing import DEFAULT_NOISE, OdometryModel, sensing_from_dict
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import VehicleParams, load_vehicle

PLUS = load_vehicle()
X = dataclasses.replace(PLUS, rotor_layout='x')
SCENARIOS = config_dir() / 'scenarios'


def geometric_matrix(vehicle: VehicleParams, azimuth_rad: float) -> np.ndarray:
    """U = A w^2 from the rotor positions: rotor i at azimuth - i * 90 deg (clockwise)."""
    c, d, k = vehicle.thrust_coeff_n_s2, vehicle.arm_length_m, vehicle.torque_coeff_nm_s2
    columns = []
    for i in range(4):
        angle = azimuth_rad - i * math.pi / 2
        r = np.array([d * math.cos(angle), d * math.sin(angle), 0.0])
        torque = np.cross(r, [0.0, 0.0, c])          # r x F of a unit w^2
        columns.append([c, torque[0], torque[1], k if i % 2 == 0 else -k])
    return np.array(columns).T


@pytest.mark.parametrize('vehicle, azimuth', [(PLUS, 0.0), (X, -math.pi / 4)])
def test_mixer_is_the_geometric_derivation_and_unmix_its_inverse(vehicle, azimuth):
    assert_allclose(mixing_matrix(vehicle), geometric_matrix(vehicle, azimuth),
                    rtol=1e-12, atol=1e-18)
    rng = np.random.default_rng(3)
    coeffs = rotor_coefficients(vehicle)
    for _ in range(50):
        w_sq = rng.uniform(0.0, 709.0 ** 2, 4)
        u = np.array(mix(w_sq, *coeffs))
        assert_allclose(u, mixing_matrix(vehicle) @ w_sq, rtol=1e-12)
        assert_allclose(unmix(u, *coeffs), w_sq, rtol=1e-9)


def test_x_frame_torque_limits_are_the_corners_of_the_speed_box():
    """input_limits: the largest single torque over every rotor at a speed limit."""
    low, high = X.motor_speed_min_radps ** 2, X.motor_speed_max_radps ** 2
    corners = np.array([[low if (n >> i) & 1 == 0 else high for i in range(4)]
                        for n in range(16)])
    torques = corners @ mixing_matrix(X).T
    limits = input_limits(X)
    assert_allclose(limits['torque_max_nm'], np.abs(torques[:, 1:]).max(axis=0), rtol=1e-12)
    assert limits['torque_max_nm'][0] == pytest.approx(
        math.sqrt(2) * input_limits(PLUS)['torque_max_nm'][0], rel=1e-12)


def test_x_frame_limit_torques_keep_every_rotor_within_its_limits():
    coeffs = rotor_coefficients(X)
    low, high = X.motor_speed_min_radps ** 2, X.motor_speed_max_radps ** 2
    rng = np.random.default_rng(11)
    saturated = 0
    for _ in range(500):
        thrust = rng.uniform(0.5, 59.0)
        demand = rng.normal(0.0, [2.0, 2.0, 0.6])
        roll, pitch, yaw, *flags = limit_torques(thrust, tuple(demand), coeffs, (low, high))
        w2 = np.array(unmix([thrust, roll, pitch, yaw], *coeffs))
        assert np.all(w2 >= low - 1e-6 * high) and np.all(w2 <= high + 1e-6 * high)
        for got, want, flag in zip((roll, pitch, yaw), demand, flags):
            if flag:
                # Towards zero, never beyond it (up to round-off of a zero room).
                assert abs(got) <= abs(want)
                assert np.sign(got) in (0.0, np.sign(want)) or abs(got) < 1e-12
            else:
                assert got == pytest.approx(want, rel=1e-12)
        if flags[0]:
            saturated += 1
            # Scaled, not clipped per axis: the tilt torque keeps its direction and uses the
            # whole room around the thrust (|R| + |P| = room, R and P in w^2 per rotor).
            assert roll * demand[1] == pytest.approx(pitch * demand[0], rel=1e-9)
            t = thrust / (4 * X.thrust_coeff_n_s2)
            room = min(t - low, high - t)
            arm = 2.0 * math.sqrt(2.0) * X.arm_length_m * X.thrust_coeff_n_s2
            assert (abs(roll) + abs(pitch)) / arm == pytest.approx(room, rel=1e-9)
    assert 0 < saturated < 500


def test_the_plus_limits_on_an_x_frame_leave_rotors_outside_their_limits():
    """Why the layout must reach the allocation: '+' room on X rotors overdrives them."""
    low, high = X.motor_speed_min_radps ** 2, X.motor_speed_max_radps ** 2
    thrust = 4 * X.thrust_coeff_n_s2 * 0.8 * high
    plus_limited = limit_torques(thrust, (1.2, 1.2, 0.0), rotor_coefficients(PLUS), (low, high))
    w2 = np.array(unmix([thrust, *plus_limited[:3]], *rotor_coefficients(X)))
    assert w2.max() > high
    x_limited = limit_torques(thrust, (1.2, 1.2, 0.0), rotor_coefficients(X), (low, high))
    w2 = np.array(unmix([thrust, *x_limited[:3]], *rotor_coefficients(X)))
    assert w2.max() <= high * (1 + 1e-12)


def test_vehicle_rotor_layout_is_validated_and_plus_by_default():
    section = PLUS.to_mapping()
    assert section['rotor_layout'] == 'plus'
    del section['rotor_layout']
    assert VehicleParams.from_mapping(section).rotor_layout == 'plus'
    with pytest.raises(ConfigError, match='rotor_layout'):
        VehicleParams.from_mapping({**section, 'rotor_layout': 'hexa'})


def hover_state() -> VehicleState:
    return VehicleState(np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))


def test_motor_lag_is_the_exponential_step_response():
    tau = 0.02
    plant = Plant('rigid_body', PLUS, hover_state(), 1_000_000,
                  effects=dataclasses.replace(load_effects(), motor_time_constant_s=tau))
    w0 = math.sqrt(PLUS.mass_kg * PLUS.gravity_mps2 / (4 * PLUS.thrust_coeff_n_s2))
    assert_allclose(plant.motor_speeds_radps(), [w0] * 4, rtol=1e-15)
    w1 = 600.0
    thrust = 4 * PLUS.thrust_coeff_n_s2 * w1 ** 2        # all four rotors commanded to w1
    for k in range(1, 61):
        plant.step([thrust, 0.0, 0.0, 0.0], 1_000_000)
        want = w1 + (w0 - w1) * math.exp(-k * 1e-3 / tau)
        # RK4 at h / tau = 0.05 errs by ~(h/tau)^5 / 120 ~ 3e-9 of the step per step.
        assert_allclose(plant.motor_speeds_radps(), [want] * 4, rtol=1e-7)
    # Not the thrust lagging: the thrust follows the speed squared.
    assert plant.applied_inputs()[0] == thrust


def load_effects():
    from anfitsmc_ros.core.scenario import PlantEffects
    return PlantEffects()


def test_drag_terms_against_the_rotation_matrix():
    k_rotor, c_body = 0.6, 0.03
    model = RigidBodyModel(PLUS, 0.0, k_rotor, c_body)
    nominal = RigidBodyModel(PLUS)
    q = euler_to_quat(0.3, -0.2, 0.7)
    v = np.array([2.0, -1.0, 0.5])
    x = [0.0, 0.0, 0.0, *v, *q, 0.1, -0.2, 0.3]
    u = [400.0, 410.0, 390.0, 405.0]
    got = np.array(model.rhs(0.0, x, u)[3:6]) - np.array(nominal.rhs(0.0, x, u)[3:6])
    rotation = quat_to_rotation_matrix(q)
    v_body = rotation.T @ v
    rotor_drag_world = rotation @ (-k_rotor * np.array([v_body[0], v_body[1], 0.0]))
    want = (rotor_drag_world - c_body * np.linalg.norm(v) * v) / PLUS.mass_kg
    assert_allclose(got, want, rtol=1e-12, atol=1e-15)


def test_a_stuck_motor_runs_at_its_speed_whatever_the_command():
    data = load_yaml(SCENARIOS / 'stuck_motor.yaml')
    data['motor_faults'][0]['start_s'] = 0.008
    plant = make_plant(scenario_from_dict(data), PLUS)
    hover_n = PLUS.mass_kg * PLUS.gravity_mps2
    plant.step([hover_n, 0.0, 0.5, 0.0], 4_000_000)
    # Before the onset motor 3 follows the pitch command.
    assert plant.motor_speeds_radps()[2] > 405.0
    for torque in (0.5, -0.5):
        plant.step([hover_n, 0.0, torque, 0.0], 4_000_000)
        speeds = plant.motor_speeds_radps()
        assert speeds[2] == 350.0 and speeds[0] != 350.0


def test_plant_errors_on_arm_length_and_rotor_constants_stay_out_of_the_controller():
    data = load_yaml(SCENARIOS / 'x_frame.yaml')
    data['plant_vehicle'] = {'scale': {'arm_length_m': 1.1, 'thrust_coeff_n_s2': 0.9,
                                       'torque_coeff_nm_s2': 1.2}}
    data['duration_s'], data['phases'] = 1.0, [[0.0, 1.0]]
    scenario = scenario_from_dict(data)
    plant = make_plant(scenario, PLUS)
    assert plant.vehicle.rotor_layout == 'x'
    assert plant.vehicle.arm_length_m == pytest.approx(1.1 * PLUS.arm_length_m)
    assert plant.vehicle.thrust_coeff_n_s2 == pytest.approx(0.9 * PLUS.thrust_coeff_n_s2)
    assert plant.vehicle.torque_coeff_nm_s2 == pytest.approx(1.2 * PLUS.torque_coeff_nm_s2)
    from anfitsmc_ros.core.controllers import make_controller
    seen = []

    def spy(name, vehicle, gains, dt_s):
        seen.append(vehicle)
        return make_controller(name, vehicle, gains, dt_s)
    controller = spy('pid', X, None, 1 / 250)
    _, diverged = run_closed_loop(scenario, 'pid', PLUS, controller=controller)
    assert not diverged
    # run_closed_loop builds the controller with the flown (X) nominal vehicle, unscaled.
    import anfitsmc_ros.core.controllers as controllers
    original = controllers.make_controller
    controllers.make_controller = spy
    try:
        run_closed_loop(scenario, 'pid', PLUS)
    finally:
        controllers.make_controller = original
    assert seen[-1] == X


def test_scenario_family_keys_are_validated():
    base = load_yaml(SCENARIOS / 'realistic.yaml')
    scenario_from_dict(base)
    for change, key in (({'vehicle': {'rotor_layout': 'y'}}, 'vehicle.rotor_layout'),
                        ({'plant': {'motor_time_constant_s': 0.2}},
                         'plant.motor_time_constant_s'),
                        ({'plant': {'lag': 0.01}}, 'plant.lag'),
                        ({'sensing': {'delay_s': 0.015}}, 'sensing.delay_s'),
                        ({'sensing': {'noise': {'gps': 1.0}}}, 'sensing.noise.gps'),
                        ({'sensing': {'seed': -1}}, 'sensing.seed'),
                        ({'motor_faults': [{'start_s': 1.0, 'motor': 2}]}, 'motor_faults[0]'),
                        ({'model': 'paper'}, 'plant')):
        with pytest.raises(ConfigError) as err:
            scenario_from_dict({**base, **change})
        assert err.value.key == key, (change, err.value)


def sample_states(n: int) -> list[VehicleState]:
    rng = np.random.default_rng(5)
    out = []
    for _ in range(n):
        q = rng.normal(size=4)
        out.append(VehicleState(rng.normal(size=3), rng.normal(size=3), q / np.linalg.norm(q),
                                rng.normal(size=3)))
    return out


def test_sensing_delay_is_an_exact_shift_in_samples():
    spec = sensing_from_dict({'delay_s': 0.012, 'noise': {k: 0.0 for k in DEFAULT_NOISE}},
                             4_000_000, 'test')
    assert spec.delay_steps == 3
    odometry = OdometryModel(spec)
    states = sample_states(20)
    got = [odometry.measure(s) for s in states]
    for k, sample in enumerate(got):
        want = states[max(k - 3, 0)]
        for name in ('position_m', 'velocity_mps', 'quaternion_wxyz', 'body_rates_radps'):
            assert_allclose(getattr(sample, name), getattr(want, name), rtol=0, atol=0)


def test_sensing_noise_has_its_sigmas_and_is_reproducible():
    spec = sensing_from_dict({'seed': 42}, 10_000_000, 'test')
    truth = sample_states(1)[0]
    draws = [OdometryModel(spec) for _ in range(2)]
    n = 20_000
    samples = [[odometry.measure(truth) for _ in range(n)] for odometry in draws]
    first, second = samples
    assert all(np.array_equal(a.position_m, b.position_m) for a, b in zip(first, second))
    position = np.array([s.position_m for s in first]) - truth.position_m
    velocity = np.array([s.velocity_mps for s in first]) - truth.velocity_mps
    rates = np.array([s.body_rates_radps for s in first]) - truth.body_rates_radps
    # The attitude error as a body-frame rotation vector: small angle of q_true^-1 q_meas.
    r_true = quat_to_rotation_matrix(truth.quaternion_wxyz)
    attitude = []
    for s in first:
        e = r_true.T @ quat_to_rotation_matrix(s.quaternion_wxyz)
        attitude.append([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
    attitude = np.array(attitude) / 2.0
    for values, sigma in ((position, DEFAULT_NOISE['position_m']),
                          (velocity, DEFAULT_NOISE['velocity_mps']),
                          (attitude, DEFAULT_NOISE['attitude_rad']),
                          (rates, DEFAULT_NOISE['body_rates_radps'])):
        # 20 000 draws: the standard error of a sigma estimate is 0.5 %, of a mean 0.7 % sigma.
        assert_allclose(values.std(axis=0), sigma, rtol=0.03)
        assert np.all(np.abs(values.mean(axis=0)) < 0.03 * sigma)
        corr = np.corrcoef(values[:-1, 0], values[1:, 0])[0, 1]
        assert abs(corr) < 0.03       # white: no correlation from one sample to the next
    other = OdometryModel(sensing_from_dict({'seed': 43}, 10_000_000, 'test')).measure(truth)
    assert not np.array_equal(other.position_m, first[0].position_m)


def test_without_sensing_the_odometry_is_the_truth():
    state = sample_states(1)[0]
    assert OdometryModel(None).measure(state) is state


@pytest.mark.parametrize('name', ['x_frame', 'motor_lag', 'drag', 'sensing', 'stuck_motor',
                                  'realistic'])
def test_every_family_scenario_loads(name):
    scenario = load_scenario(SCENARIOS / f'{name}.yaml')
    assert scenario.model == 'rigid_body'
    make_plant(scenario, PLUS)
