# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""ANFITSMC against docs/CONTROL_LAW.md, and the shared parts every law uses.

The reaching identity, adaptive laws and anti-windup; the shared parts are allocation, the
command filter and internals.
"""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import config_dir, load_yaml
from anfitsmc_ros.core.controllers import load_gains, make_controller
from anfitsmc_ros.core.controllers.allocation import allocate, limit_torques
from anfitsmc_ros.core.controllers.command_filter import CommandFilter
from anfitsmc_ros.core.dynamics import paper_model_rhs
from anfitsmc_ros.core.frames import body_rates_from_euler_rates, euler_to_quat
from anfitsmc_ros.core.internals import INTERNALS_LAYOUT, pack, unpack
from anfitsmc_ros.core.mixer import input_limits, rotor_coefficients, unmix
from anfitsmc_ros.core.scenario import scenario_from_dict
from anfitsmc_ros.core.types import ReferenceSample, VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle

VEHICLE = load_vehicle()
DT_S = 0.004


def frozen_gains(sigma_hat=0.3, k_hat=(0.02, 0.03, 0.004, 0.001, 0.005, 0.0002)) -> dict:
    """Table 2 with the estimates frozen (gamma = lambda = 0) at known, wrong values."""
    gains = copy.deepcopy(load_gains())
    section = gains['anfitsmc']
    section['gamma'] = [0.0] * 6
    section['lambda'] = [0.0] * 6
    section['sigma_hat_initial'] = [sigma_hat] * 6
    section['k_hat_initial'] = list(k_hat)
    return gains


def make_state(position, velocity, euler, euler_rates) -> VehicleState:
    euler = np.asarray(euler, dtype=float)
    return VehicleState(np.asarray(position, float), np.asarray(velocity, float),
                        euler_to_quat(*euler),
                        body_rates_from_euler_rates(euler, np.asarray(euler_rates, float)))


def surface(integral, e, de, eta, mu, p, n):
    """Return s = ∫e + e + eta sig(e)^p + mu sig(de)^n, written independently with numpy."""
    return integral + e + eta * np.sign(e) * np.abs(e) ** p + mu * np.sign(de) * np.abs(de) ** n


def fd_surface_rate(integral, e, de, dde, gains, axis, h=1e-5):
    """Central difference of s along e(t) with a constant second derivative dde."""
    values = []
    for tau in (-h, h):
        e_t = e + de * tau + 0.5 * dde * tau ** 2
        de_t = de + dde * tau
        int_t = integral + e * tau + 0.5 * de * tau ** 2 + dde * tau ** 3 / 6.0
        values.append(surface(int_t, e_t, de_t, gains['eta'][axis], gains['mu'][axis],
                              gains['p'][axis], gains['n'][axis]))
    return (values[1] - values[0]) / (2 * h)


def predicted_rate(s, de, rate, gains, axis, k_true, scale):
    """ρ(−h s − σ̂ tanh(s/b)) + ρ (k̃/J) q̇ with ρ = μ n |ė|^(n−1).

    The reaching identity of docs/CONTROL_LAW.md#the-reaching-identity.
    """
    g = gains
    rho = g['mu'][axis] * g['n'][axis] * abs(de) ** (g['n'][axis] - 1.0)
    k_tilde = k_true - g['k_hat_initial'][axis]
    return rho * (-g['h'][axis] * s - g['sigma_hat_initial'][axis] * math.tanh(s / g['b'][axis])
                  + k_tilde / scale * rate)


def test_reaching_identity_position_axis():
    gains = frozen_gains()
    ctrl = make_controller('anfitsmc', VEHICLE, gains, DT_S)
    # Small errors and a helix-like reference keep thrust and tilt away from their limits.
    state = make_state([2.98, 0.05, 2.02], [0.1, 2.8, 0.45], [-0.2, -0.05, 0.48],
                       [0.05, -0.02, 0.01])
    ref = ReferenceSample(np.array([3.0, 0.0, 2.0]), np.array([0.0, 3.0, 0.5]),
                          np.array([-3.0, 0.0, 0.0]), 0.5)
    command = ctrl.update(0.0, state, ref)
    assert not any(command.internals['saturated'])
    g = gains['anfitsmc']
    m = VEHICLE.mass_kg
    for axis in range(3):
        a_cmd = command.internals['virtual_accel_mps2'][axis]
        rate = state.velocity_mps[axis]
        # The paper model's channel at the commanded second derivative: q'' = a - (k/m) q'.
        k_true = VEHICLE.drag_linear_n_s_per_m[axis]
        qdd = a_cmd - k_true / m * rate
        e = ref.position_m[axis] - state.position_m[axis]
        de = ref.velocity_mps[axis] - rate
        dde = ref.acceleration_mps2[axis] - qdd
        s = surface(0.0, e, de, g['eta'][axis], g['mu'][axis], g['p'][axis], g['n'][axis])
        assert_allclose(command.internals['surface'][axis], s, rtol=1e-12)
        assert abs(de) > g['epsilon']          # the identity holds above the floor
        fd = fd_surface_rate(0.0, e, de, dde, g, axis)
        assert_allclose(fd, predicted_rate(s, de, rate, g, axis, k_true, m), rtol=1e-6)


@pytest.mark.parametrize('axis', [3, 4, 5])
def test_reaching_identity_attitude_axes(axis):
    gains = frozen_gains()
    ctrl = make_controller('anfitsmc', VEHICLE, gains, DT_S)
    euler = np.array([0.05, -0.04, 0.42])
    euler_rates = np.array([0.3, -0.25, 0.2])           # gyroscopic terms are not zero
    state = make_state([0.0, 0.0, 2.0], [0.0, 0.0, 0.0], euler, euler_rates)
    ref = ReferenceSample(np.array([0.05, -0.03, 2.02]), np.zeros(3), np.zeros(3), 0.5, 0.1, 0.3)
    # Two updates: the second sees a moving command filter and a non-zero error integral.
    ctrl.update(0.0, state, ref)
    integral = ctrl.integral[axis]
    command = ctrl.update(DT_S, state, ref)
    assert not any(command.internals['saturated'])
    assert integral != 0.0
    if axis == 3:
        filt = ctrl.roll_filter
    elif axis == 4:
        filt = ctrl.pitch_filter
    if axis < 5:
        q_d, dq_d, ddq_d = filt.value, filt.rate, filt.acceleration
        assert dq_d != 0.0 and ddq_d != 0.0
        assert_allclose(command.internals['euler_desired_rad'][axis - 3], q_d, rtol=1e-15)
    else:
        q_d, dq_d, ddq_d = ref.yaw_rad, ref.yaw_rate_radps, ref.yaw_acceleration_radps2
    # The paper model driven by the commanded torques gives the actual second derivative.
    x = [*state.position_m, *state.velocity_mps, *euler, *euler_rates]
    qdd = paper_model_rhs(0.0, x, command.inputs().tolist(), VEHICLE)[9 + axis - 3]
    g = gains['anfitsmc']
    e = q_d - euler[axis - 3]
    de = dq_d - euler_rates[axis - 3]
    dde = ddq_d - qdd
    s = surface(integral, e, de, g['eta'][axis], g['mu'][axis], g['p'][axis], g['n'][axis])
    assert_allclose(command.internals['surface'][axis], s, rtol=1e-12)
    inertia = VEHICLE.inertia_kgm2[axis - 3]
    k_true = VEHICLE.drag_angular_nm_s_per_rad[axis - 3]
    fd = fd_surface_rate(integral, e, de, dde, g, axis)
    assert_allclose(fd, predicted_rate(s, de, euler_rates[axis - 3], g, axis, k_true, inertia),
                    rtol=1e-6)


def test_k_hat_grows_when_rate_times_surface_is_positive_and_is_projected():
    gains = copy.deepcopy(load_gains())
    gains['anfitsmc']['lambda'] = [0.0] * 6
    ctrl = make_controller('anfitsmc', VEHICLE, gains, DT_S)
    # Behind a reference moving along +x: e > 0, de > 0 so s_x > 0, and x' > 0.
    state = make_state([2.9, 0.0, 2.0], [0.5, 0.0, 0.0], [0, 0, 0], [0, 0, 0])
    ref = ReferenceSample(np.array([3.0, 0.0, 2.0]), np.array([0.8, 0.0, 0.0]), np.zeros(3), 0.0)
    command = ctrl.update(0.0, state, ref)
    assert not command.internals['saturated'][0] and not command.internals['saturated'][1]
    s_x = command.internals['surface'][0]
    assert s_x > 0.0
    expected = DT_S * gains['anfitsmc']['gamma'][0] / VEHICLE.mass_kg * 0.5 * s_x
    assert_allclose(ctrl.k_hat[0], expected, rtol=1e-12)
    assert ctrl.k_hat[0] > 0.0
    # Moving backwards (x' < 0, s > 0): the law drives k_hat down, projection stops it at 0.
    ctrl.reset()
    state_back = make_state([2.9, 0.0, 2.0], [-0.1, 0.0, 0.0], [0, 0, 0], [0, 0, 0])
    ctrl.update(0.0, state_back, ref)
    assert ctrl.k_hat[0] == 0.0
    # A huge gamma hits the upper bound k_max exactly.
    gains['anfitsmc']['gamma'] = [1e6] * 6
    big = make_controller('anfitsmc', VEHICLE, gains, DT_S)
    big.update(0.0, state, ref)
    assert big.k_hat[0] == gains['anfitsmc']['k_max'][0]


def test_sigma_hat_grows_with_either_sign_of_s_and_is_projected():
    gains = copy.deepcopy(load_gains())
    gains['anfitsmc']['gamma'] = [0.0] * 6
    lam = gains['anfitsmc']['lambda'][0]
    b = gains['anfitsmc']['b'][0]
    ref = ReferenceSample(np.array([3.0, 0.0, 2.0]), np.zeros(3), np.zeros(3), 0.0)
    for dx in (-0.1, 0.1):
        ctrl = make_controller('anfitsmc', VEHICLE, gains, DT_S)
        state = make_state([3.0 + dx, 0.0, 2.0], [0, 0, 0], [0, 0, 0], [0, 0, 0])
        command = ctrl.update(0.0, state, ref)
        assert not command.internals['saturated'][1]
        s_x = command.internals['surface'][0]
        assert np.sign(s_x) == -np.sign(dx)
        assert_allclose(ctrl.sigma_hat[0], DT_S * lam * s_x * math.tanh(s_x / b), rtol=1e-12)
        assert ctrl.sigma_hat[0] > 0.0
    gains['anfitsmc']['lambda'] = [1e6] * 6          # the largest gain the rules allow
    ctrl = make_controller('anfitsmc', VEHICLE, gains, DT_S)
    ctrl.update(0.0, make_state([4.0, 0.0, 2.0], [0, 0, 0], [0, 0, 0], [0, 0, 0]), ref)
    assert ctrl.sigma_hat[0] == gains['anfitsmc']['sigma_max'][0]


def test_anti_windup_holds_the_integral_of_saturated_channels_only():
    ctrl = make_controller('anfitsmc', VEHICLE, load_gains(), DT_S)
    # 40 m behind in x: tilt saturates; a yaw rate error saturates the yaw torque.
    state = make_state([-37.0, 0.0, 2.0], [0, 0, 0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    ref = ReferenceSample(np.array([3.0, 0.0, 2.0]), np.zeros(3), np.zeros(3), 0.0, 50.0, 0.0)
    command = ctrl.update(0.0, state, ref)
    flags = command.internals['saturated']
    assert flags[1] == 1.0 and flags[4] == 1.0          # tilt and yaw torque
    assert flags[2] == 0.0                              # roll torque free
    assert ctrl.integral[0:3] == [0.0, 0.0, 0.0]
    assert ctrl.integral[5] == 0.0
    # The estimates are not held (docs/CONTROL_LAW.md#anti-windup: only the integral);
    # projection bounds them.
    s_x = command.internals['surface'][0]
    g = load_gains()['anfitsmc']
    assert_allclose(ctrl.sigma_hat[0], DT_S * g['lambda'][0] * s_x * math.tanh(s_x / g['b'][0]),
                    rtol=1e-12)
    # An unsaturated attitude channel keeps integrating.
    roll_e = command.internals['euler_desired_rad'][0] - command.internals['euler_rad'][0]
    assert_allclose(ctrl.integral[3], DT_S * roll_e, rtol=1e-12)
    # The yaw torque was clamped to what the rotors can add to the thrust: a motor on a limit.
    w2 = np.array(unmix(command.inputs(), *rotor_coefficients(VEHICLE)))
    low, high = VEHICLE.motor_speed_min_radps ** 2, VEHICLE.motor_speed_max_radps ** 2
    assert np.all(w2 >= low - 1e-6) and np.all(w2 <= high + 1e-6)
    assert np.any(np.isclose(w2, low, atol=1e-6 * high) | np.isclose(w2, high, atol=1e-6 * high))


def test_torque_limits_are_what_the_rotors_can_add_to_the_thrust():
    rotor = rotor_coefficients(VEHICLE)
    c, d, *_ = rotor
    low, high = VEHICLE.motor_speed_min_radps ** 2, VEHICLE.motor_speed_max_radps ** 2
    rng = np.random.default_rng(7)
    for _ in range(300):
        thrust = rng.uniform(0.5, 59.0)
        demand = rng.normal(0.0, [2.0, 2.0, 0.6])
        roll, pitch, yaw, *flags = limit_torques(thrust, tuple(demand), rotor, (low, high))
        w2 = np.array(unmix([thrust, roll, pitch, yaw], *rotor))
        assert np.all(w2 >= low - 1e-6) and np.all(w2 <= high + 1e-6)
        for got, want, flag in zip((roll, pitch, yaw), demand, flags):
            if flag:
                assert abs(got) < abs(want) and np.sign(got) in (0.0, np.sign(want))
            else:
                assert got == pytest.approx(want, rel=1e-12)
        # A clamped roll or pitch uses all the room its motor pair has around the thrust; a
        # clamped yaw (given last) leaves a motor on a limit.
        room = 2.0 * d * c * min(thrust / (4 * c) - low, high - thrust / (4 * c))
        for j in (0, 1):
            if flags[j]:
                assert abs((roll, pitch)[j]) == pytest.approx(room, rel=1e-12)
        if flags[2]:
            assert np.any(np.isclose(w2, low, atol=1e-6 * high) |
                          np.isclose(w2, high, atol=1e-6 * high))
    # Never beyond the one-axis bounds of core.mixer.input_limits.
    limits = input_limits(VEHICLE)['torque_max_nm']
    half = 2.0 * c * (low + high)       # the thrust with the most room
    got = limit_torques(half, (10.0, -10.0, 0.0), rotor, (low, high))
    assert_allclose(got[:2], [limits[0], -limits[1]], rtol=1e-12)
    got = limit_torques(half, (0.0, 0.0, 10.0), rotor, (low, high))
    assert_allclose(got[2], limits[2], rtol=1e-12)


def test_allocation_realises_the_virtual_acceleration_through_the_model():
    m, g = VEHICLE.mass_kg, VEHICLE.gravity_mps2
    limits = input_limits(VEHICLE)
    for ux, uy, uz, yaw in ((1.0, -2.0, 0.5, 0.5), (-3.0, 0.5, -1.0, -2.0), (0.0, 0.0, 0.0, 1.0)):
        thrust, roll, pitch, sat_t, sat_tilt = allocate(
            (ux, uy, uz), yaw, m, g, (limits['thrust_min_n'], limits['thrust_max_n']),
            math.radians(35.0), 1.0)
        assert not sat_t and not sat_tilt
        # The model's translational equations with these inputs give back (ux, uy, uz).
        x = [0, 0, 0, 0, 0, 0, roll, pitch, yaw, 0, 0, 0]
        acc = paper_model_rhs(0.0, x, [thrust, 0, 0, 0], VEHICLE)[3:6]
        assert_allclose(acc, [ux, uy, uz], atol=1e-12)


def test_allocation_clamps_tilt_with_vertical_priority_and_floors_the_vertical():
    m, g = VEHICLE.mass_kg, VEHICLE.gravity_mps2
    tilt = math.radians(35.0)
    thrust, roll, pitch, sat_t, sat_tilt = allocate((0.0, 40.0, 0.0), 0.0, m, g, (0.0, 60.0),
                                                    tilt, 1.0)
    assert sat_tilt and roll == pytest.approx(-tilt) and pitch == 0.0
    assert_allclose(thrust * math.cos(roll) * math.cos(pitch) / m, g, rtol=1e-12)
    thrust, roll, pitch, sat_t, sat_tilt = allocate((0.0, 0.0, -30.0), 0.0, m, g, (0.0, 60.0),
                                                    tilt, 1.0)
    assert sat_t and thrust == pytest.approx(m * 1.0)
    thrust, *_, sat_t, _ = allocate((0.0, 0.0, 50.0), 0.0, m, g, (0.0, 60.0), tilt, 1.0)
    assert sat_t and thrust == 60.0


def _filter_reference(wn, zeta, command, t_end, h=1e-5):
    """Fine RK4 of x'' = wn^2 (u - x) - 2 zeta wn x' from rest at 0, for a step u."""
    x = np.zeros(2)
    f = lambda s: np.array([s[1], wn * wn * (command - s[0]) - 2 * zeta * wn * s[1]])  # noqa
    for _ in range(int(round(t_end / h))):
        k1 = f(x); k2 = f(x + h / 2 * k1); k3 = f(x + h / 2 * k2); k4 = f(x + h * k3)  # noqa
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@pytest.mark.parametrize('dt_s', [0.01, 0.004, 0.001])
def test_command_filter_is_exact_for_held_inputs_at_any_rate(dt_s):
    filt = CommandFilter(40.0, 0.9, dt_s)
    filt.step(0.0)                                  # starts at rest on 0
    steps = int(round(0.05 / dt_s))
    for _ in range(steps):
        value, rate, acc = filt.step(0.3)
    ref = _filter_reference(40.0, 0.9, 0.3, steps * dt_s)
    assert_allclose([value, rate], ref, rtol=1e-7, atol=1e-10)
    assert_allclose(acc, 40.0 ** 2 * (0.3 - value) - 2 * 0.9 * 40.0 * rate, rtol=1e-12)


def test_internals_follow_the_layout_and_the_attitude_command_matches():
    ctrl = make_controller('anfitsmc', VEHICLE, load_gains(), DT_S)
    state = make_state([2.9, 0.1, 2.0], [0.0, 2.5, 0.4], [0.1, -0.1, 0.5], [0.1, 0.2, 0.0])
    ref = ReferenceSample(np.array([3.0, 0.0, 2.0]), np.array([0.0, 3.0, 0.5]),
                          np.array([-3.0, 0.0, 0.0]), 0.5)
    command = ctrl.update(0.0, state, ref)
    own = {'position_m', 'euler_desired_rad', 'euler_rad', 'virtual_accel_mps2', 'surface',
           'k_hat', 'sigma_hat', 'saturated'}
    # Every law's command carries the shared rotor fault observer's fields, off or on.
    shared = {'rotor_effectiveness', 'fault_decision', 'fault_motor'}
    assert set(command.internals) == own | shared
    assert_allclose(command.internals['rotor_effectiveness'], np.ones(4))
    assert command.internals['fault_motor'][0] == 0.0
    sizes = dict(INTERNALS_LAYOUT)
    for key, value in command.internals.items():
        assert len(value) == sizes[key]
    fields = unpack(pack(0.0, ref, command))
    assert_allclose(fields['euler_rad'], [0.1, -0.1, 0.5], atol=1e-12)
    assert_allclose(fields['position_m'], state.position_m)
    roll_d, pitch_d, yaw_d = command.internals['euler_desired_rad']
    assert yaw_d == 0.5
    assert_allclose(command.attitude_wxyz, euler_to_quat(roll_d, pitch_d, yaw_d))
    assert_allclose(fields['inputs'], command.inputs())


def test_yaw_error_is_wrapped():
    gains = frozen_gains(sigma_hat=0.0, k_hat=(0.0,) * 6)
    ctrl = make_controller('anfitsmc', VEHICLE, gains, DT_S)
    state = make_state([0, 0, 2], [0, 0, 0], [0, 0, 3.1], [0, 0, 0])
    ref = ReferenceSample(np.array([0.0, 0.0, 2.0]), np.zeros(3), np.zeros(3), -3.1)
    command = ctrl.update(0.0, state, ref)
    e = 2 * math.pi - 6.2                             # -3.1 - 3.1 wrapped: +0.0832 rad
    g = gains['anfitsmc']
    assert_allclose(command.internals['surface'][5],
                    e + g['eta'][5] * e ** g['p'][5], rtol=1e-9)


def test_non_finite_state_or_reference_is_refused():
    ctrl = make_controller('anfitsmc', VEHICLE, load_gains(), DT_S)
    good = make_state([0, 0, 2], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    ref = ReferenceSample(np.array([0.0, 0.0, 2.0]), np.zeros(3), np.zeros(3), 0.0)
    bad = copy.deepcopy(good)
    bad.velocity_mps[1] = math.nan
    with pytest.raises(ValueError, match='state holds NaN or Inf'):
        ctrl.update(0.0, bad, ref)
    bad_ref = copy.deepcopy(ref)
    bad_ref.position_m[0] = math.inf
    with pytest.raises(ValueError, match='reference holds NaN or Inf'):
        ctrl.update(0.0, good, bad_ref)
    assert ctrl.integral == [0.0] * 6                  # nothing integrated


def test_reset_restores_the_initial_state():
    ctrl = make_controller('anfitsmc', VEHICLE, load_gains(), DT_S)
    state = make_state([2.9, 0.1, 2.0], [0.0, 2.5, 0.4], [0.1, -0.1, 0.5], [0.1, 0.2, 0.0])
    ref = ReferenceSample(np.array([3.0, 0.0, 2.0]), np.array([0.0, 3.0, 0.5]),
                          np.array([-3.0, 0.0, 0.0]), 0.5)
    first = ctrl.update(0.0, state, ref).inputs()
    ctrl.update(DT_S, state, ref)
    ctrl.reset()
    assert_allclose(ctrl.update(0.0, state, ref).inputs(), first, rtol=0, atol=0)


@pytest.mark.parametrize('e, de', [(0.1, 0.0), (-0.1, 0.0), (0.0, 0.2), (0.0, -0.2), (0.0, 0.0),
                                   (-0.1, -0.0005), (0.07, 0.0004), (-0.05, 0.3)])
def test_law_at_zero_and_negative_errors_uses_the_floor_only_below_epsilon(e, de):
    gains = frozen_gains(sigma_hat=0.2, k_hat=(0.01,) * 6)
    g = gains['anfitsmc']
    ctrl = make_controller('anfitsmc', VEHICLE, gains, DT_S)
    vx = 0.3
    state = make_state([1.0 - e, 0.0, 2.0], [vx - de, 0.0, 0.0], [0, 0, 0], [0, 0, 0])
    ref = ReferenceSample(np.array([1.0, 0.0, 2.0]), np.array([vx, 0.0, 0.0]),
                          np.array([0.5, 0.0, 0.0]), 0.0)
    command = ctrl.update(0.0, state, ref)
    # Errors as the controller sees them (the subtraction rounds), then the law with numpy.
    e = 1.0 - state.position_m[0]
    de = vx - state.velocity_mps[0]
    eta, mu, p, n, b, h = (g[k][0] for k in ('eta', 'mu', 'p', 'n', 'b', 'h'))
    s = e + eta * np.sign(e) * abs(e) ** p + mu * np.sign(de) * abs(de) ** n
    expected = (0.5 + (e + de) / (mu * n) * max(abs(de), g['epsilon']) ** (1 - n)
                + eta * p / (mu * n) * abs(e) ** (p - 1) * np.sign(de) * abs(de) ** (2 - n)
                + 0.01 / VEHICLE.mass_kg * state.velocity_mps[0]
                + 0.2 * np.tanh(s / b) + h * s)
    assert math.isfinite(command.internals['virtual_accel_mps2'][0])
    assert_allclose(command.internals['surface'][0], s, rtol=1e-12, atol=1e-15)
    assert_allclose(command.internals['virtual_accel_mps2'][0], expected, rtol=1e-12, atol=1e-12)


def test_engagement_is_bumpless_the_filter_starts_at_the_vehicle_attitude():
    ctrl = make_controller('anfitsmc', VEHICLE, load_gains(), DT_S)
    euler, rates = np.array([0.1, -0.05, 0.3]), np.array([0.2, 0.1, 0.0])
    state = make_state([0.0, 0.0, 2.0], [0, 0, 0], euler, rates)
    ref = ReferenceSample(np.array([0.5, 0.0, 2.0]), np.zeros(3), np.zeros(3), 0.3)
    command = ctrl.update(0.0, state, ref)
    ux, uy, uz = command.internals['virtual_accel_mps2']
    limits = input_limits(VEHICLE)
    _, roll_cmd, pitch_cmd, *_ = allocate((ux, uy, uz), 0.3, VEHICLE.mass_kg,
                                          VEHICLE.gravity_mps2, (limits['thrust_min_n'],
                                                                 limits['thrust_max_n']),
                                          math.radians(35.0), 1.0)
    for j, cmd in ((0, roll_cmd), (1, pitch_cmd)):
        filt = CommandFilter(40.0, 0.9, DT_S)
        filt.start(euler[j], rates[j])
        value, *_ = filt.step(cmd)
        assert_allclose(command.internals['euler_desired_rad'][j], value, rtol=1e-9)
        # One period after engagement the desired angle is still near the vehicle's, not at
        # the (distant) allocation command.
        assert abs(value - euler[j]) < 0.1 * abs(cmd - euler[j]) + 0.01


def static_error(rhs, eta, p):
    """Solve e + eta e^p = rhs for e > 0 (bisection; the left side increases with e)."""
    lo, hi = 0.0, max(1.0, rhs)
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if mid + eta * mid ** p < rhs else (lo, mid)
    return 0.5 * (lo + hi)


def test_constant_torque_fault_is_carried_by_h_s_and_the_integral_takes_it_over():
    """Show why large torque faults defeat Table 2.

    As docs/CONTROLLERS.md, "Actuator faults beyond the paper's scenario" says: a constant
    fault f is rejected by h s + sigma_hat tanh(s/b) alone, so s is pinned near
    s* = -(f/J - sigma_hat)/h; the attitude error holds s* until the integral in s has grown
    to it. Hover on the paper model, +0.05 N*m pitch torque from 1 s.
    """
    fault_nm, start_s = 0.05, 1.0
    data = load_yaml(config_dir() / 'scenarios' / 'hover.yaml')
    data.update(duration_s=13.0, phases=[[0.0, 13.0]], disturbances=[],
                initial_state={'position_m': [0.0, 0.0, 2.0]},
                actuator_faults=[{'start_s': start_s, 'input': 'pitch_torque',
                                  'kind': 'constant', 'amplitude': fault_nm}])
    # Table 2's gains: the mechanism measured on the paper's own (h, integral, sigma_hat).
    table2 = load_gains(config_dir() / 'controller_table2.yaml')
    log, diverged = run_closed_loop(scenario_from_dict(data), 'anfitsmc', gains=table2)
    assert not diverged
    g = table2['anfitsmc']
    iyy, h = VEHICLE.inertia_kgm2[1], g['h'][4]
    t = log.stamp_s
    s = log.surface[:, 4]
    e = log.euler_desired_rad[:, 1] - log.euler_rad[:, 1]
    s_star = -(fault_nm / iyy - log.sigma_hat[:, 4]) / h        # sigma_hat adapts slowly
    assert np.all(log.saturated[:, 3] == 0.0)                   # never a pitch torque limit
    # Within a second of the fault the surface sits near s* and stays there on average.
    after = t >= start_s + 1.0
    assert_allclose(np.mean(s[after]), np.mean(s_star[after]), rtol=0.1)
    # At the end the commanded torque cancels the fault, e is back near 0 and the integral
    # holds the whole of s* (the steady law: h s + sigma_hat tanh(s/b) = -f/J, tanh = -1).
    end = t >= t[-1] - 0.5
    assert_allclose(log.inputs[end, 2], -fault_nm, atol=2e-3)
    assert_allclose(s[end], s_star[end], rtol=0.01)
    assert np.max(np.abs(e[end])) < 0.01
    # Meanwhile the pitch error carried it: at its peak e + eta e^p is most of |s*|, an error
    # of the order of 0.44 rad for this small fault (a stiff loop would need ~0.01 rad).
    e_star = static_error(-s_star[t >= start_s][0], g['eta'][4], g['p'][4])
    assert 0.5 * e_star < np.max(np.abs(e[t >= start_s])) <= 1.05 * e_star
