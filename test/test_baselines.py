"""The baselines of CONTROL.md §8 against their reaching laws, and what they share with
ANFITSMC."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.core.controllers import load_gains, make_controller
from anfitsmc_ros.core.controllers.allocation import allocate
from anfitsmc_ros.core.dynamics import paper_model_rhs
from anfitsmc_ros.core.frames import body_rates_from_euler_rates, euler_to_quat
from anfitsmc_ros.core.mixer import input_limits
from anfitsmc_ros.core.types import ReferenceSample, VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle

VEHICLE = load_vehicle()
DT_S = 0.004
EULER = np.array([0.04, -0.03, 0.45])
EULER_RATES = np.array([0.2, -0.15, 0.1])
STATE = VehicleState(np.array([2.97, 0.04, 2.03]), np.array([0.1, 2.8, 0.45]),
                     euler_to_quat(*EULER), body_rates_from_euler_rates(EULER, EULER_RATES))
# Yaw: a small error with an error rate that nearly cancels it in the surfaces, so the tuned
# (stiff) attitude gains stay inside the yaw torque limit.
REF = ReferenceSample(np.array([3.0, 0.0, 2.0]), np.array([0.0, 3.0, 0.5]),
                      np.array([-3.0, 0.0, 0.0]), float(EULER[2]) + 0.002,
                      float(EULER_RATES[2]) - 0.16, 0.4)


def sig(a, r):
    return np.sign(a) * np.abs(a) ** r


def channel(command, axis):
    """(e, de, dd_ref, q'' of the paper model at the command) for a position or the yaw axis."""
    x = [*STATE.position_m, *STATE.velocity_mps, *EULER, *EULER_RATES]
    if axis < 3:
        qdd = command.internals['virtual_accel_mps2'][axis] - \
            VEHICLE['drag_linear'][axis] / VEHICLE['mass_kg'] * STATE.velocity_mps[axis]
        return (REF.position_m[axis] - STATE.position_m[axis],
                REF.velocity_mps[axis] - STATE.velocity_mps[axis],
                REF.acceleration_mps2[axis], qdd)
    qdd = paper_model_rhs(0.0, x, command.inputs().tolist(), VEHICLE)[11]
    return (REF.yaw_rad - EULER[2], REF.yaw_rate_radps - EULER_RATES[2],
            REF.yaw_acceleration_radps2, qdd)


def fd_rate(surface, e, de, dde, h=1e-6):
    vals = [surface(e + de * t + 0.5 * dde * t * t, de + dde * t) for t in (-h, h)]
    return (vals[1] - vals[0]) / (2 * h)


@pytest.mark.parametrize('axis', [0, 1, 2, 5])
def test_tsmc_reaching_law(axis):
    gains = load_gains()
    g = gains['tsmc']
    command = make_controller('tsmc', VEHICLE, gains, DT_S).update(0.0, STATE, REF)
    # Position channels are checked at the commanded acceleration, so only a torque limit
    # could break the identity.
    assert not command.internals['saturated'][4]
    e, de, dd_ref, qdd = channel(command, axis)
    beta, qp = g['beta'][axis], g['q_over_p'][axis]
    surface = lambda e_, de_: de_ + beta * sig(e_, qp)          # noqa: E731
    s = surface(e, de)
    assert_allclose(command.internals['surface'][axis], s, rtol=1e-12, atol=1e-12)
    assert abs(e) > g['epsilon']
    assert_allclose(fd_rate(surface, e, de, dd_ref - qdd),
                    -g['k'][axis] * math.tanh(s / g['b'][axis]), rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize('axis', [0, 1, 2, 5])
def test_ftsmc_reaching_law(axis):
    gains = load_gains()
    g = gains['ftsmc']
    command = make_controller('ftsmc', VEHICLE, gains, DT_S).update(0.0, STATE, REF)
    # Position channels are checked at the commanded acceleration, so only a torque limit
    # could break the identity.
    assert not command.internals['saturated'][4]
    e, de, dd_ref, qdd = channel(command, axis)
    alpha, beta, qp = g['alpha'][axis], g['beta'][axis], g['q_over_p'][axis]
    surface = lambda e_, de_: de_ + alpha * e_ + beta * sig(e_, qp)   # noqa: E731
    s = surface(e, de)
    assert_allclose(command.internals['surface'][axis], s, rtol=1e-12, atol=1e-12)
    assert_allclose(fd_rate(surface, e, de, dd_ref - qdd),
                    -g['k1'][axis] * s - g['k2'][axis] * sig(s, g['r'][axis]),
                    rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize('axis', [0, 1, 2, 5])
def test_pid_error_dynamics(axis):
    gains = load_gains()
    g = gains['pid']
    ctrl = make_controller('pid', VEHICLE, gains, DT_S)
    ctrl.update(0.0, STATE, REF)
    integral = ctrl.integral[axis]
    assert integral != 0.0
    command = ctrl.update(DT_S, STATE, REF)
    e, de, dd_ref, qdd = channel(command, axis)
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
    thrust, *_ = allocate(ux, uy, uz, EULER[2], VEHICLE['mass_kg'], VEHICLE['gravity_mps2'],
                          limits['thrust_min_n'], limits['thrust_max_n'], math.radians(35.0), 1.0)
    assert_allclose(command.thrust_n, thrust, rtol=1e-12)
    # A wild yaw demand hits the same torque limit for every law.
    wild = copy.deepcopy(REF)
    wild.yaw_rate_radps = 80.0
    command = make_controller(name, VEHICLE, load_gains(), DT_S).update(0.0, STATE, wild)
    assert command.internals['saturated'][4] == 1.0
    assert abs(command.torque_nm[2]) == pytest.approx(limits['torque_max_nm'][2])
