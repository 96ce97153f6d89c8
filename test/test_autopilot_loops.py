# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated vehicle's PX4 and ArduPilot inner loops against computations of their own.

Each loop's first outputs are worked out by hand from the firmware's published equations and
default parameters; the closed loop (the loops on the rigid-body plant of config/vehicle.yaml)
is compared with the step response of the small-angle linear model of the same gains.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from anfitsmc_ros.core.config import config_dir, load_param_file
from anfitsmc_ros.core.frames import euler_to_quat, quat_to_euler
from anfitsmc_ros.core.plant import Plant
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle
from anfitsmc_ros.mavlink.sim import SimConfig
from anfitsmc_ros.mavlink.sim.ardupilot_loops import sqrt_controller
from anfitsmc_ros.mavlink.sim.control import InnerLoops
from anfitsmc_ros.mavlink.sim.px4_loops import px4_rate_setpoint

DT_S = 0.004                      # rate_hz 250 of config/vehicle_sim.yaml
VEHICLE = load_vehicle()
# One rotor's thrust range (N) and drag torque per newton (m), from config/vehicle.yaml.
ROTOR_T_N = 2.98e-5 * 709.0 ** 2
DRAG_M = 1.14e-6 / 2.98e-5
ARM_M = 0.225
# Torque of a normalised 1: PX4's allocation puts 1/sqrt(2) of the range on each of the two
# rotors of a roll axis (2 * 0.707 * d * T) and 1 on every rotor for yaw (4 k T); ArduPilot's
# mixer puts 0.5 on each (2 * 0.5 * d * T, 4 * 0.5 * k T).
PX4_AUTHORITY = np.array([2 * ARM_M * ROTOR_T_N / math.sqrt(2.0)] * 2 + [4 * DRAG_M * ROTOR_T_N])
AP_AUTHORITY = np.array([ARM_M * ROTOR_T_N] * 2 + [2 * DRAG_M * ROTOR_T_N])
WEIGHT_N = VEHICLE.mass_kg * VEHICLE.gravity_mps2


def loops_for(profile: str, **overrides) -> InnerLoops:
    params = load_param_file(config_dir() / 'vehicle_sim.yaml', 'mavlink_vehicle_sim')
    params['profile'] = profile
    params.update(overrides)
    return InnerLoops(SimConfig.from_params(params), VEHICLE)


def state(rates=(0.0, 0.0, 0.0), q=(1.0, 0.0, 0.0, 0.0)) -> VehicleState:
    return VehicleState(np.array([0.0, 0.0, 5.0]), np.zeros(3), np.array(q, dtype=float),
                        np.array(rates, dtype=float))


def test_the_yaml_carries_the_published_defaults():
    params = load_param_file(config_dir() / 'vehicle_sim.yaml', 'mavlink_vehicle_sim')
    assert SimConfig.from_params(params).px4 == SimConfig().px4
    assert SimConfig.from_params(params).ardupilot == SimConfig().ardupilot
    assert params['px4']['MC_ROLLRATE_P'] == 0.15 and params['ardupilot']['ATC_ANG_RLL_P'] == 4.5


def test_an_unknown_firmware_parameter_is_refused():
    params = load_param_file(config_dir() / 'vehicle_sim.yaml', 'mavlink_vehicle_sim')
    params['px4'] = {'MC_ROLL_PP': 1.0}
    with pytest.raises(Exception, match='MC_ROLL_PP'):
        SimConfig.from_params(params)


def test_px4_rate_pid_first_outputs_by_hand():
    loops = loops_for('px4')
    error = np.array([0.5, -0.3, 0.2])
    first = loops.rates(state(), error, WEIGHT_N)
    # Period 1: P only (no integral yet, no earlier rate for the derivative).
    expected = np.array([0.15 * 0.5, 0.15 * -0.3, 0.2 * 0.2]) * PX4_AUTHORITY
    assert first[0] == pytest.approx(WEIGHT_N)
    assert first[1:] == pytest.approx(expected, rel=1e-9)
    second = loops.rates(state(), error, WEIGHT_N)
    # Period 2: the integral of period 1 (gain faded by 1 - (e / 400 deg/s)^2) is added ...
    fade = 1.0 - (error / math.radians(400.0)) ** 2
    integral = np.array([0.2, 0.2, 0.1]) * error * DT_S * fade
    raw = np.array([0.15, 0.15, 0.2]) * error + integral
    # ... and yaw goes through MC_YAW_TQ_CUTOFF = 2 Hz, first order, from its first value.
    alpha = DT_S / (DT_S + 1.0 / (2.0 * math.pi * 2.0))
    yaw = 0.2 * 0.2 + alpha * (raw[2] - 0.2 * 0.2)
    assert second[1:] == pytest.approx(np.array([raw[0], raw[1], yaw]) * PX4_AUTHORITY,
                                       rel=1e-9)


def test_px4_d_term_acts_on_the_measured_rate_not_the_setpoint():
    loops = loops_for('px4', px4={'MC_ROLLRATE_I': 0.0, 'IMU_DGYRO_CUTOFF': 0.0})
    loops.rates(state(), np.zeros(3), WEIGHT_N)
    # A setpoint step alone: P only, no derivative kick.
    kick = loops.rates(state(), np.array([1.0, 0.0, 0.0]), WEIGHT_N)
    assert kick[1] == pytest.approx(0.15 * 1.0 * PX4_AUTHORITY[0], rel=1e-9)
    # The measured rate moves 0.1 rad/s in a period: D opposes 0.1 / dt rad/s^2.
    moved = loops.rates(state(rates=(0.1, 0.0, 0.0)), np.array([1.0, 0.0, 0.0]), WEIGHT_N)
    expected = 0.15 * 0.9 - 0.003 * 0.1 / DT_S
    assert moved[1] == pytest.approx(expected * PX4_AUTHORITY[0], rel=1e-9)


def test_px4_integrator_stops_at_its_limit():
    loops = loops_for('px4')
    error = np.array([1.0, 0.0, 0.0])
    for _ in range(int(0.3 / (0.2 * DT_S)) + 50):       # long enough to pass MC_RR_INT_LIM
        out = loops.rates(state(), error, WEIGHT_N)
    assert out[1] == pytest.approx((0.15 * 1.0 + 0.3) * PX4_AUTHORITY[0], rel=1e-9)
    loops.reset()
    assert loops.rates(state(), error, WEIGHT_N)[1] == pytest.approx(0.15 * PX4_AUTHORITY[0])


def test_px4_integrator_does_not_wind_up_into_saturation():
    loops = loops_for('px4')
    big = np.array([5.0, 0.0, 0.0])         # 0.75 normalised: more roll than the rotors give
    saturated = loops.rates(state(), big, WEIGHT_N)[1]
    for _ in range(200):
        assert loops.rates(state(), big, WEIGHT_N)[1] == pytest.approx(saturated)
    # Only the first period (not yet known to saturate) integrated.
    first = 0.2 * 5.0 * DT_S * (1.0 - (5.0 / math.radians(400.0)) ** 2)
    after = loops.rates(state(), np.zeros(3), WEIGHT_N)[1]
    assert after == pytest.approx(first * PX4_AUTHORITY[0], rel=1e-9)


def test_px4_attitude_p_and_rate_limit():
    gains = np.array([6.5, 6.5, 2.8])
    limit = np.radians([220.0, 220.0, 200.0])
    level = np.array([1.0, 0.0, 0.0, 0.0])
    roll = px4_rate_setpoint(level, euler_to_quat(0.1, 0.0, 0.0), gains, 0.4, limit)
    assert roll == pytest.approx([6.5 * 2.0 * math.sin(0.05), 0.0, 0.0], abs=1e-12)
    far = px4_rate_setpoint(level, euler_to_quat(1.5, 0.0, 0.0), gains, 0.4, limit)
    assert far[0] == pytest.approx(math.radians(220.0))
    # Pure yaw: 0.4 of the turn at once, the gain divided by 0.4.
    yaw = px4_rate_setpoint(level, euler_to_quat(0.0, 0.0, 0.5), gains, 0.4, limit)
    assert yaw == pytest.approx([0.0, 0.0, 2.8 / 0.4 * 2.0 * math.sin(0.4 * 0.5 / 2.0)],
                                abs=1e-12)


def _axis_angle_quat(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.concatenate(([math.cos(angle / 2)], axis * math.sin(angle / 2)))


def test_px4_yaw_weight_splits_tilt_and_heading():
    gains = np.array([6.5, 6.5, 2.8])
    limit = np.full(3, 100.0)
    level = np.array([1.0, 0.0, 0.0, 0.0])
    desired = euler_to_quat(0.3, -0.2, 0.8)
    # Weight 1: plain P on the full attitude error 2 Im(q_d) (q = identity).
    full = px4_rate_setpoint(level, desired, gains, 1.0, limit)
    assert full == pytest.approx(gains * 2.0 * desired[1:], abs=1e-12)
    # Weight 0 (yaw P left as it is): only the shortest turn of the thrust axis, worked out
    # from its axis and angle: no heading in it, whatever the desired yaw.
    z_d = np.array([2 * (desired[1] * desired[3] + desired[0] * desired[2]),
                    2 * (desired[2] * desired[3] - desired[0] * desired[1]),
                    1 - 2 * (desired[1] ** 2 + desired[2] ** 2)])
    axis = np.cross([0.0, 0.0, 1.0], z_d)
    turn = _axis_angle_quat(axis, math.acos(z_d[2]))
    tilt_only = px4_rate_setpoint(level, desired, gains, 0.0, limit)
    assert tilt_only == pytest.approx(gains * 2.0 * turn[1:], abs=1e-12)
    assert tilt_only[2] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize('error, p, limit, dt, expected', [
    (0.1, 4.5, 12.0, 0.004, 0.45),                                        # linear part
    (1.0, 4.5, 12.0, 0.004, math.sqrt(2 * 12.0 * (1.0 - 12.0 / 4.5 ** 2 / 2))),
    (-1.0, 4.5, 12.0, 0.004, -math.sqrt(2 * 12.0 * (1.0 - 12.0 / 4.5 ** 2 / 2))),
    (0.5, 0.0, 8.0, 0.004, math.sqrt(2 * 8.0 * 0.5)),                     # no P: pure sqrt
    (0.5, 3.0, 0.0, 0.004, 1.5),                                          # no limit: P
    (0.001, 1000.0, 1e6, 0.004, 0.001 / 0.004),                           # not past zero
])
def test_sqrt_controller(error, p, limit, dt, expected):
    assert sqrt_controller(error, p, limit, dt) == pytest.approx(expected, rel=1e-12)


def test_ardupilot_rate_pid_first_outputs_by_hand():
    loops = loops_for('ardupilot')
    request = np.array([0.5, -0.3, 0.2])
    out = loops.rates(state(), request, WEIGHT_N)
    # The rate target moves from the gyro (0) by at most ATC_ACCEL_*_MAX * dt ...
    accel = np.radians([1100.0, 1100.0, 270.0])
    target = np.clip(request, -accel * DT_S, accel * DT_S)
    # ... the target equals the attitude target's (no error yet), the PID starts on it:
    # P e + I (integrated once before the output, as AC_PID does), no D.
    kp = np.array([0.135, 0.135, 0.18])
    ki = np.array([0.135, 0.135, 0.018])
    assert out[1:] == pytest.approx((kp * target + ki * target * DT_S) * AP_AUTHORITY,
                                    rel=1e-9)


def test_ardupilot_integrator_limit_and_freeze():
    loops = loops_for('ardupilot', ardupilot={'ATC_RAT_RLL_D': 0.0, 'ATC_RAT_RLL_FLTT': 0.0,
                                              'ATC_RAT_RLL_P': 0.0})
    law = loops.law
    steady = np.array([1.0, 0.0, 0.0])
    for _ in range(int(0.5 / (0.135 * DT_S)) + 50):       # past ATC_RAT_RLL_IMAX
        law.rate_torque(state(), steady)
    assert law.integrator[0] == pytest.approx(0.5)
    law.saturation(np.array([0.5, 0, 0]), np.array([True, False, False]))
    law.rate_torque(state(), np.array([0.2, 0.0, 0.0]))   # limited: does not move
    assert law.integrator[0] == pytest.approx(0.5)
    law.rate_torque(state(), np.array([-0.2, 0.0, 0.0]))  # limited, but unwinding: moves
    assert law.integrator[0] == pytest.approx(0.5 - 0.135 * 0.2 * DT_S)


def _step_response(profile: str, axis: int, step_rad: float, duration_s: float = 2.0):
    loops = loops_for(profile)
    plant = Plant('rigid_body', VEHICLE, state(), 1_000_000, [], [], [])
    angles = np.zeros(3)
    angles[axis] = step_rad
    desired = euler_to_quat(*angles)
    out = []
    for _ in range(int(round(duration_s / DT_S))):
        plant.step(loops.attitude(plant.state(), desired, WEIGHT_N), int(DT_S * 1e9))
        out.append(quat_to_euler(plant.state().quaternion_wxyz)[axis])
    return np.arange(1, len(out) + 1) * DT_S, np.array(out)


def _rise_overshoot(t, y, final):
    rise = t[np.argmax(y >= 0.9 * final)] - t[np.argmax(y >= 0.1 * final)]
    return rise, 100.0 * (y.max() / final - 1.0)


def _linear_step(matrix, b, output, duration_s=2.0, h=1e-4):
    """RK4 of x' = M x + b (unit step), the output row applied to every sample."""
    x = np.zeros(len(b))
    ts, ys = [], []
    f = lambda v: matrix @ v + b           # noqa: E731
    for k in range(int(round(duration_s / h))):
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ts.append((k + 1) * h)
        ys.append(output @ x)
    return np.array(ts), np.array(ys)


def _px4_roll_model():
    # theta' = w; (J + A kd) w' = A (kp (r - w) + I) - k1 w; I' = ki (r - w); r = P (1 - theta)
    j, k1, a = VEHICLE.inertia_kgm2[0], VEHICLE.drag_angular_nm_s_per_rad[0], PX4_AUTHORITY[0]
    kp, ki, kd, p = 0.15, 0.2, 0.003, 6.5
    je = j + a * kd
    m = np.array([[0.0, 1.0, 0.0],
                  [-a * kp * p / je, -(a * kp + k1) / je, a / je],
                  [-ki * p, -ki, 0.0]])
    b = np.array([0.0, a * kp * p / je, ki * p])
    return m, b, np.array([1.0, 0.0, 0.0])


def _ardupilot_roll_model():
    # Target angle theta_t' = (1 - theta_t) / tc (its rate fed forward); rate target
    # r = theta_t' + P (theta_t - theta); T' = aT (r - T) (FLTT); e = T - w;
    # z' = aD (e - z), D = aD (e - z) (FLTD on de/dt); I' = ki e;
    # J w' = A (kp e + I + kd D) - k1 w.
    j, k1, a = VEHICLE.inertia_kgm2[0], VEHICLE.drag_angular_nm_s_per_rad[0], AP_AUTHORITY[0]
    kp, ki, kd, p, tc = 0.135, 0.135, 0.0036, 4.5, 0.15
    a_t = a_d = 2 * math.pi * 20.0
    # state: theta_t, theta, w, T, z, I
    m = np.zeros((6, 6))
    b = np.zeros(6)
    m[0, 0], b[0] = -1 / tc, 1 / tc
    m[1, 2] = 1.0
    # r = (1 - theta_t)/tc + P theta_t - P theta
    m[3, 0], m[3, 1], m[3, 3], b[3] = a_t * (-1 / tc + p), -a_t * p, -a_t, a_t / tc
    m[4, 3], m[4, 2], m[4, 4] = a_d, -a_d, -a_d
    m[5, 3], m[5, 2] = ki, -ki
    # u = kp (T - w) + I + kd aD (T - w - z)
    u = np.zeros(6)
    u[3] = kp + kd * a_d
    u[2] = -(kp + kd * a_d)
    u[4] = -kd * a_d
    u[5] = 1.0
    m[2] = a * u / j
    m[2, 2] -= k1 / j
    return m, b, np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize('profile, model, step_rad', [
    ('px4', _px4_roll_model, 0.2),
    # Small enough that the ATC_ACCEL_R_MAX slew (19 rad/s^2) lasts a few periods only.
    ('ardupilot', _ardupilot_roll_model, 0.03),
])
def test_roll_step_rise_and_overshoot_match_the_linear_model(profile, model, step_rad):
    t_lin, y_lin = _linear_step(*model())
    rise_lin, over_lin = _rise_overshoot(t_lin, y_lin, 1.0)
    t, y = _step_response(profile, 0, step_rad)
    rise, over = _rise_overshoot(t, y, step_rad)
    # Sampling at 250 Hz (a ZOH delay of about 2 ms against rises of hundreds of ms), the
    # rate measured once per period and the filters the model leaves out shift the rise by
    # a few periods and the overshoot by a few tenths of a point.
    assert rise == pytest.approx(rise_lin, abs=4 * DT_S), (rise, rise_lin)
    assert over == pytest.approx(over_lin, abs=1.5), (over, over_lin)
    assert y[-1] == pytest.approx(step_rad, rel=0.02)      # and it holds the new attitude


@pytest.mark.parametrize('profile', ['px4', 'ardupilot'])
def test_holds_attitude_with_the_inner_loops(profile):
    t, y = _step_response(profile, 1, 0.0, duration_s=1.0)
    assert np.max(np.abs(y)) < 1e-9


@pytest.mark.parametrize('profile, gain, cutoff', [('px4', 'MC_ROLLRATE_P', 'IMU_DGYRO_CUTOFF'),
                                                   ('ardupilot', 'ATC_RAT_RLL_P',
                                                    'ATC_RAT_RLL_FLTD')])
def test_retune_takes_new_gains_and_keeps_the_state(profile, gain, cutoff):
    # A PARAM_SET in flight: the loop object stays (the modes fly through it too), its
    # integrators and filters carry on, and what it computes next is the new gains'.
    loops = loops_for(profile)
    law = loops.law
    tilted = state(rates=(0.3, -0.2, 0.1), q=euler_to_quat(0.1, -0.05, 0.0))
    for _ in range(50):
        loops.attitude(tilted, euler_to_quat(0.0, 0.0, 0.0), WEIGHT_N)
    integral = law.integral if profile == 'px4' else law.integrator
    kept = np.array(integral, copy=True)
    assert np.all(kept != 0.0)
    firmware = getattr(loops.config, profile)
    setattr(loops.config, profile, {**firmware, gain: 2.0 * firmware[gain]})
    loops.retune()
    assert loops.law is law
    assert law.kp[0] == pytest.approx(2.0 * firmware[gain] * (
        firmware['MC_ROLLRATE_K'] if profile == 'px4' else 1.0))
    assert np.array_equal(law.integral if profile == 'px4' else law.integrator, kept)
    fresh = loops_for(profile, **{profile: {**firmware, gain: 2.0 * firmware[gain]}})
    assert np.array_equal(law.kp, fresh.law.kp) and np.array_equal(law.ki, fresh.law.ki)
    if profile == 'px4':
        dgyro = law.dgyro
        loops.retune()                             # the same cutoff: the filter goes on
        assert law.dgyro is dgyro and dgyro._w is not None
        setattr(loops.config, profile, {**loops.config.px4, cutoff: 20.0})
        loops.retune()                             # a new one: restarts at its next sample
        assert law.dgyro is not dgyro and law.dgyro._w is None
    else:
        derivative = np.array(law.pid_derivative, copy=True)
        loops.config.ardupilot = {**loops.config.ardupilot, cutoff: 10.0}
        loops.retune()                             # a first-order filter keeps its output
        assert law.alpha_d[0] < fresh.law.alpha_d[0]
        assert np.array_equal(law.pid_derivative, derivative)
