# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The baselines of docs/CONTROL_LAW.md#baselines against their reaching laws.

Also what they share with ANFITSMC.
"""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.core.controllers import load_gains, make_controller
from anfitsmc_ros.core.controllers.allocation import allocate
from anfitsmc_ros.core.controllers.tune import START_POINTS
from anfitsmc_ros.core.dynamics import paper_model_rhs
from anfitsmc_ros.core.frames import body_rates_from_euler_rates, euler_to_quat
from anfitsmc_ros.core.mixer import input_limits, rotor_coefficients, unmix
from anfitsmc_ros.core.types import ReferenceSample, VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle

VEHICLE = load_vehicle()
DT_S = 0.004
EULER = np.array([0.04, -0.03, 0.45])
EULER_RATES = np.array([0.2, -0.15, 0.1])
STATE = VehicleState(np.array([2.97, 0.04, 2.03]), np.array([0.1, 2.8, 0.45]),
                     euler_to_quat(*EULER), body_rates_from_euler_rates(EULER, EULER_RATES))
REF = ReferenceSample(np.array([3.0, 0.0, 2.0]), np.array([0.0, 3.0, 0.5]),
                      np.array([-3.0, 0.0, 0.0]), 0.5, 0.2, 0.4)
# Yaw is checked in a hover (no position error, level) so roll and pitch leave the rotors room
# for a yaw torque; yaw error 2 mrad with a rate error that keeps the law's surface small.
HOVER = VehicleState(np.array([0.0, 0.0, 2.0]), np.zeros(3), euler_to_quat(0.0, 0.0, 0.45),
                     body_rates_from_euler_rates(np.array([0.0, 0.0, 0.45]),
                                                 np.array([0.0, 0.0, 0.1])))


def yaw_reference(name: str, gains: dict) -> ReferenceSample:
    e = 0.002
    g = gains[name]
    if name == 'tsmc':
        de = -g['beta'][5] * e ** g['q_over_p'][5] + 0.003
    elif name == 'ftsmc':
        de = -(g['alpha'][5] * e + g['beta'][5] * e ** g['q_over_p'][5]) + 0.003
    else:
        de = -0.16
    return ReferenceSample(np.array([0.0, 0.0, 2.0]), np.zeros(3), np.zeros(3), 0.45 + e,
                           0.1 + de, 0.4)


def sig(a, r):
    return np.sign(a) * np.abs(a) ** r


def channel(command, axis, ref):
    """(e, de, dd_ref, q'' of the paper model at the command) for a position or the yaw axis."""
    if axis < 3:
        qdd = command.internals['virtual_accel_mps2'][axis] - \
            VEHICLE.drag_linear_n_s_per_m[axis] / VEHICLE.mass_kg * STATE.velocity_mps[axis]
        return (ref.position_m[axis] - STATE.position_m[axis],
                ref.velocity_mps[axis] - STATE.velocity_mps[axis],
                ref.acceleration_mps2[axis], qdd)
    assert not command.internals['saturated'][4]      # a clamped yaw torque breaks the law
    x = [*HOVER.position_m, *HOVER.velocity_mps, 0.0, 0.0, 0.45, 0.0, 0.0, 0.1]
    qdd = paper_model_rhs(0.0, x, command.inputs().tolist(), VEHICLE)[11]
    return (ref.yaw_rad - 0.45, ref.yaw_rate_radps - 0.1, ref.yaw_acceleration_radps2, qdd)


def case(name, axis):
    """(gains, state, reference) of one check: the helix state for x, y, z; the hover for yaw.

    Yaw uses the tuner's moderate start points: the shipped attitude gains are stiff enough
    that any yaw error above the floor asks for more torque than the rotors have at hover.
    """
    gains = load_gains()
    if axis < 3:
        return gains, STATE, REF
    gains[name].update(copy.deepcopy(START_POINTS[name]))
    return gains, HOVER, yaw_reference(name, gains)


def fd_rate(surface, e, de, dde, h=1e-6):
    vals = [surface(e + de * t + 0.5 * dde * t * t, de + dde * t) for t in (-h, h)]
    return (vals[1] - vals[0]) / (2 * h)


@pytest.mark.parametrize('axis', [0, 1, 2, 5])
def test_tsmc_reaching_law(axis):
    gains, state, ref = case('tsmc', axis)
    g = gains['tsmc']
    # Position channels are checked at the commanded acceleration: thrust or tilt limits do
    # not enter; only a clamped torque could break the identity (checked in channel()).
    command = make_controller('tsmc', VEHICLE, gains, DT_S).update(0.0, state, ref)
    e, de, dd_ref, qdd = channel(command, axis, ref)
    beta, qp = g['beta'][axis], g['q_over_p'][axis]
    surface = lambda e_, de_: de_ + beta * sig(e_, qp)          # noqa: E731
    s = surface(e, de)
    assert_allclose(command.internals['surface'][axis], s, rtol=1e-12, atol=1e-12)
    assert abs(e) > g['epsilon']
    assert_allclose(fd_rate(surface, e, de, dd_ref - qdd),
                    -g['k'][axis] * math.tanh(s / g['b'][axis]), rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize('axis', [0, 1, 2, 5])
def test_ftsmc_reaching_law(axis):
    gains, state, ref = case('ftsmc', axis)
    g = gains['ftsmc']
    command = make_controller('ftsmc', VEHICLE, gains, DT_S).update(0.0, state, ref)
    e, de, dd_ref, qdd = channel(command, axis, ref)
    alpha, beta, qp = g['alpha'][axis], g['beta'][axis], g['q_over_p'][axis]
    surface = lambda e_, de_: de_ + alpha * e_ + beta * sig(e_, qp)   # noqa: E731
    s = surface(e, de)
    assert_allclose(command.internals['surface'][axis], s, rtol=1e-12, atol=1e-12)
    assert_allclose(fd_rate(surface, e, de, dd_ref - qdd),
                    -g['k1'][axis] * s - g['k2'][axis] * sig(s, g['r'][axis]),
                    rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize('axis', [0, 1, 2, 5])
def test_pid_error_dynamics(axis):
    gains, state, ref = case('pid', axis)
    g = gains['pid']
    ctrl = make_controller('pid', VEHICLE, gains, DT_S)
    ctrl.update(0.0, state, ref)
    integral = ctrl.integral[axis]
    assert integral != 0.0
    command = ctrl.update(DT_S, state, ref)
    e, de, dd_ref, qdd = channel(command, axis, ref)
    # e'' = -(kp e + ki ∫e + kd e') on the paper model with the nominal drag cancelled.
    assert_allclose(dd_ref - qdd, -(g['kp'][axis] * e + g['ki'][axis] * integral
                                    + g['kd'][axis] * de), rtol=1e-9, atol=1e-12)
    assert list(command.internals['surface']) == [0.0] * 6


@pytest.mark.parametrize('name', ['tsmc', 'ftsmc', 'pid'])
def test_baselines_do_not_adapt_and_share_allocation_and_limits(name):
    ctrl = make_controller(name, VEHICLE, load_gains(), DT_S)
    command = ctrl.update(0.0, STATE, REF)
    for _ in range(5):
        command = ctrl.update(DT_S, STATE, REF)
    assert list(command.internals['k_hat']) == [0.0] * 6
    assert list(command.internals['sigma_hat']) == [0.0] * 6
    ux, uy, uz = command.internals['virtual_accel_mps2']
    limits = input_limits(VEHICLE)
    thrust, *_ = allocate((ux, uy, uz), EULER[2], VEHICLE.mass_kg, VEHICLE.gravity_mps2,
                          (limits['thrust_min_n'], limits['thrust_max_n']), math.radians(35.0),
                          1.0)
    assert_allclose(command.thrust_n, thrust, rtol=1e-12)
    # A wild yaw demand is clamped to what the rotors can give, the same way for every law:
    # every squared motor speed within its limits, one of them on a limit.
    wild = copy.deepcopy(REF)
    wild.yaw_rate_radps = 80.0
    command = make_controller(name, VEHICLE, load_gains(), DT_S).update(0.0, HOVER, wild)
    assert command.internals['saturated'][4] == 1.0
    assert_motors_at_a_limit(command.inputs())


def assert_motors_at_a_limit(inputs):
    w2 = np.array(unmix(inputs, *rotor_coefficients(VEHICLE)))
    low, high = VEHICLE.motor_speed_min_radps ** 2, VEHICLE.motor_speed_max_radps ** 2
    tol = 1e-6 * high
    assert np.all(w2 >= low - tol) and np.all(w2 <= high + tol), w2
    assert np.any(np.isclose(w2, low, atol=tol) | np.isclose(w2, high, atol=tol)), w2
