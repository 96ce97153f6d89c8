# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The controller's step is the stamps' difference (core.controllers.base.ControllerBase.update).

A flight with jittered control stamps (the batch loop fed irregular steps) against an
independent integration of what each law integrates: the error integrals (explicit Euler over
the real step, anti-windup), ANFITSMC's estimates (their Euler step and their leakage's exact
decay), and the command filter (its ODE by fine RK4 with the input held). A step beyond the cap
answers from the states and leaves them unchanged; a nominal step is the fixed-step flight.
"""
from __future__ import annotations

import copy
import math
import random

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import config_dir, load_yaml
from anfitsmc_ros.core.controllers import CONTROLLER_TYPES, load_gains, make_controller, registry
from anfitsmc_ros.core.controllers.base import MAX_STEP_PERIODS, InputRefused
from anfitsmc_ros.core.frames import euler_rates_from_body_rates, quat_to_euler, wrap_angle
from anfitsmc_ros.core.scenario import scenario_from_dict
from anfitsmc_ros.core.timebase import control_step_s, ns_to_s
from anfitsmc_ros.core.types import ReferenceSample, VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle

VEHICLE = load_vehicle()
# Table 2's file: the independent integrals below are the paper's laws (no leakage, no dead
# zone, which the shipped gains switch on).
GAINS = load_gains(config_dir() / 'controller_table2.yaml')
PAPER = load_yaml(config_dir() / 'scenarios' / 'paper.yaml')
DURATION_S = 3.0


def short_paper() -> object:
    data = copy.deepcopy(PAPER)
    data.update(duration_s=DURATION_S, phases=[[0.0, DURATION_S]])
    return scenario_from_dict(yaml.safe_load(yaml.safe_dump(data)))


SCENARIO = short_paper()
PERIOD_NS = SCENARIO.control_period_ns
PHYSICS_NS = int(round(SCENARIO.physics_dt_s * 1e9))


def jittered_stamps(seed: int) -> list[int]:
    """Stamps 1..3 periods apart would be too regular: 1 to 7 physics steps, some a period."""
    rng = random.Random(seed)
    stamps, t_ns = [0], 0
    end_ns = int(round(DURATION_S * 1e9))
    while True:
        step = PERIOD_NS if rng.random() < 0.3 else rng.randint(1, 7) * PHYSICS_NS
        if t_ns + step > end_ns:
            return stamps
        t_ns += step
        stamps.append(t_ns)


class Recorder:
    """A controller that records what it integrates around each update of the real one."""

    def __init__(self, inner):
        self.inner = inner
        self.dt_s = inner.dt_s
        self.name = inner.name
        self.steps = []

    def reset(self) -> None:
        self.inner.reset()

    def _states(self) -> dict:
        inner = self.inner
        return {'integral': inner.integral[:],
                'k_hat': list(getattr(inner, 'k_hat', ())),
                'sigma_hat': list(getattr(inner, 'sigma_hat', ())),
                'filters': [(f.value, f.rate, f.started)
                            for f in (inner.roll_filter, inner.pitch_filter)]}

    def update(self, t_s, state, reference, dt_s=None):
        before = self._states()
        command = self.inner.update(t_s, state, reference, dt_s)
        after = self._states()
        after['accelerations'] = [f.acceleration
                                  for f in (self.inner.roll_filter, self.inner.pitch_filter)]
        self.steps.append((dt_s, copy.deepcopy(state), reference, before, after, command))
        return command


def channel_errors_and_rates(state, reference: ReferenceSample, internals: dict):
    """Rebuild the six errors and channel rates the law saw from its input and internals."""
    position_e = list(np.asarray(reference.position_m) - np.asarray(state.position_m))
    euler = quat_to_euler(state.quaternion_wxyz)
    euler_rates = euler_rates_from_body_rates(euler, state.body_rates_radps)
    desired = internals['euler_desired_rad']
    attitude_e = [desired[0] - euler[0], desired[1] - euler[1],
                  wrap_angle(desired[2] - euler[2])]
    return position_e + attitude_e, list(state.velocity_mps) + list(euler_rates)


def filter_by_rk4(value: float, rate: float, command: float, dt_s: float,
                  wn: float, zeta: float, substeps: int = 400) -> tuple[float, float]:
    """Integrate x'' = wn^2 (u - x) - 2 zeta wn x' over ``dt_s``, ``u`` held, by classical RK4."""
    h = dt_s / substeps

    def f(x, v):
        return v, wn * wn * (command - x) - 2.0 * zeta * wn * v

    x, v = value, rate
    for _ in range(substeps):
        k1 = f(x, v)
        k2 = f(x + 0.5 * h * k1[0], v + 0.5 * h * k1[1])
        k3 = f(x + 0.5 * h * k2[0], v + 0.5 * h * k2[1])
        k4 = f(x + h * k3[0], v + h * k3[1])
        x += h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v += h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return x, v


@pytest.mark.parametrize('name', CONTROLLER_TYPES)
def test_a_flight_on_jittered_stamps_integrates_over_each_real_step(name):
    stamps = jittered_stamps(seed=7)
    spy = Recorder(make_controller(name, VEHICLE, GAINS, ns_to_s(PERIOD_NS)))
    log, diverged = run_closed_loop(SCENARIO, name, VEHICLE, GAINS, controller=spy,
                                    stamps_ns=stamps)
    assert not diverged and len(spy.steps) == len(stamps) == len(log)
    # The controller was told each stamp difference (None: exactly one period).
    told = [step[0] for step in spy.steps]
    assert told == [None] + [control_step_s(b, a, PERIOD_NS) for a, b in zip(stamps, stamps[1:])]
    assert any(dt is None for dt in told[1:]) and sum(dt is not None for dt in told) > 100
    alloc = GAINS['allocation']
    wn, zeta = alloc['filter_natural_frequency_radps'], alloc['filter_damping']
    law = GAINS.get(name, {})
    scale = [VEHICLE.mass_kg] * 3 + list(VEHICLE.inertia_kgm2)
    integrated = 0
    for k, (dt_s, state, reference, before, after, command) in enumerate(spy.steps):
        step_s = ns_to_s(PERIOD_NS) if dt_s is None else dt_s
        internals = command.internals
        errors, rates = channel_errors_and_rates(state, reference, internals)
        sat_thrust, sat_tilt, *torque_sat = (v > 0.5 for v in internals['saturated'])
        # Anti-windup: a saturated channel's integral holds (per channel: z on the thrust).
        per_channel = alloc['anti_windup_per_channel'] == 1.0
        horizontal = sat_thrust or sat_tilt
        frozen = [horizontal, horizontal, sat_thrust if per_channel else horizontal,
                  *torque_sat]
        if name in ('anfitsmc', 'pid'):
            expected = [i + (0.0 if f else step_s * e)
                        for i, e, f in zip(before['integral'], errors, frozen)]
            assert_allclose(after['integral'], expected, rtol=1e-9, atol=1e-12)
            integrated += not any(frozen)
        else:
            assert after['integral'] == [0.0] * 6
        if name == 'anfitsmc':
            s = internals['surface']
            tanh_s = [math.tanh(si / b) for si, b in zip(s, law['b'])]
            k_expected = [min(max(k + step_s * g / j * r * si, 0.0), k_max)
                          for k, g, j, r, si, k_max in zip(before['k_hat'], law['gamma'], scale,
                                                           rates, s, law['k_max'])]
            sigma_expected = [min(max(sig + step_s * lam * si * t, 0.0), s_max)
                              for sig, lam, si, t, s_max in zip(before['sigma_hat'],
                                                                law['lambda'], s, tanh_s,
                                                                law['sigma_max'])]
            assert_allclose(after['k_hat'], k_expected, rtol=1e-9, atol=1e-15)
            assert_allclose(after['sigma_hat'], sigma_expected, rtol=1e-9, atol=1e-15)
        if k == 0:
            continue    # the filters start on the vehicle's attitude (bumpless engagement)
        for (v0, r0, _), (v1, r1, _), acceleration in zip(before['filters'], after['filters'],
                                                          after['accelerations']):
            command_rad = (acceleration + 2.0 * zeta * wn * r1) / (wn * wn) + v1
            value, rate = filter_by_rk4(v0, r0, command_rad, step_s, wn, zeta)
            assert value == pytest.approx(v1, abs=1e-11)
            assert rate == pytest.approx(r1, abs=1e-9)
    if name in ('anfitsmc', 'pid'):
        assert integrated > 100     # the integral check was not vacuous


def test_jittered_stamps_fly_the_same_path_as_the_nominal_sampling():
    nominal, _ = run_closed_loop(SCENARIO, 'anfitsmc', VEHICLE, GAINS)
    jittered, diverged = run_closed_loop(SCENARIO, 'anfitsmc', VEHICLE, GAINS,
                                         stamps_ns=jittered_stamps(seed=3))
    assert not diverged
    # Compared at the stamps both flights share (every whole period of the jittered one).
    shared = np.intersect1d(np.round(nominal.stamp_s, 9), np.round(jittered.stamp_s, 9))
    assert len(shared) > 50
    a = nominal.position_m[np.isin(np.round(nominal.stamp_s, 9), shared)]
    b = jittered.position_m[np.isin(np.round(jittered.stamp_s, 9), shared)]
    # Sampling alone moves the path (the inputs are held over other intervals): 2.8 cm RMS,
    # 4.4 cm at most. A law that integrated a fixed period per update instead flies 9.4 cm RMS
    # off (15.6 cm at most) on the same stamps.
    deviation_m = np.linalg.norm(a - b, axis=1)
    assert math.sqrt(np.mean(deviation_m ** 2)) < 0.04 and np.max(deviation_m) < 0.08


def test_leakage_decays_over_the_real_steps_as_the_exponential():
    gains = copy.deepcopy(load_gains(config_dir() / 'controller_table2.yaml'))
    sigma_rest, k_rest = 0.5, [0.1, 0.2, 0.3, 0.01, 0.02, 0.03]
    sigma_leak, k_leak = [0.7, 0.7, 1.5, 0.2, 0.2, 3.0], [0.3, 0.3, 0.3, 2.0, 2.0, 2.0]
    gains['anfitsmc'].update(sigma_leakage=sigma_leak, k_leakage=k_leak,
                             sigma_hat_initial=[sigma_rest] * 6, k_hat_initial=k_rest)
    ctrl = make_controller('anfitsmc', VEHICLE, gains, 0.004)
    sigma_0, k_0 = [5.0, 4.0, 3.0, 2.0, 1.0, 7.0], [0.9, 0.8, 0.7, 0.09, 0.08, 0.07]
    ctrl.sigma_hat[:], ctrl.k_hat[:] = sigma_0, k_0
    hover = ReferenceSample(np.array([0.0, 0.0, 2.0]), np.zeros(3), np.zeros(3), 0.0)
    # On the reference at rest: s = 0 on every axis, only the leakage acts.
    state = VehicleState(np.array([0.0, 0.0, 2.0]), np.zeros(3), np.array([1.0, 0, 0, 0]),
                         np.zeros(3))
    rng = random.Random(11)
    t_s = 0.0
    ctrl.update(t_s, state, hover)          # a first update: the period
    elapsed_s = 0.004
    for _ in range(300):
        dt_s = rng.choice((0.001, 0.002, 0.005, 0.007, 0.012))
        t_s += dt_s
        ctrl.update(t_s, state, hover, dt_s)
        elapsed_s += dt_s
    assert_allclose(ctrl.sigma_hat, [sigma_rest + (s0 - sigma_rest) * math.exp(-r * elapsed_s)
                                     for s0, r in zip(sigma_0, sigma_leak)], rtol=1e-11)
    assert_allclose(ctrl.k_hat, [rest + (k - rest) * math.exp(-r * elapsed_s)
                                 for k, rest, r in zip(k_0, k_rest, k_leak)], rtol=1e-11)


def _flown(name: str, updates: int):
    """Fly ``updates`` nominal updates of the short paper flight; return the law and its log."""
    spy = Recorder(make_controller(name, VEHICLE, GAINS, ns_to_s(PERIOD_NS)))
    stamps = [k * PERIOD_NS for k in range(updates)]
    run_closed_loop(SCENARIO, name, VEHICLE, GAINS, controller=spy, stamps_ns=stamps)
    return spy


@pytest.mark.parametrize('name', CONTROLLER_TYPES)
def test_a_gap_beyond_the_cap_is_answered_with_the_states_held(name):
    spy = _flown(name, 200)
    ctrl = spy.inner
    _, state, reference, _, _, _ = spy.steps[-1]
    cap_s = MAX_STEP_PERIODS * ctrl.dt_s
    assert ctrl.max_step_s == cap_s
    held = spy._states()
    accelerations = [f.acceleration for f in (ctrl.roll_filter, ctrl.pitch_filter)]
    command = ctrl.update(1.0, state, reference, cap_s * 1.01)
    assert spy._states() == held and ctrl.steps_held == 1
    assert [f.acceleration for f in (ctrl.roll_filter, ctrl.pitch_filter)] == accelerations
    assert np.all(np.isfinite(command.inputs()))
    # The answer is the one of a step of length 0: the states as they are, none integrated.
    copy_ctrl = copy.deepcopy(ctrl)
    copy_ctrl._step_s, copy_ctrl._filter_step_s = 0.0, 0.0
    assert np.array_equal(copy_ctrl._update(1.0, state, reference).inputs(), command.inputs())
    # Up to the cap the gap is answered, not held; the shared attitude stage then steps its
    # command filters (a law with its own stage, SE(3), has no filter to step).
    ctrl.update(1.0, state, reference, cap_s)
    assert ctrl.steps_held == 1
    if registry.get(name).attitude is None:
        assert spy._states()['filters'] != held['filters']


def test_a_nominal_step_given_is_the_fixed_step_flight_and_a_bad_step_is_refused():
    a = _flown('anfitsmc', 50).inner
    b = make_controller('anfitsmc', VEHICLE, GAINS, ns_to_s(PERIOD_NS))
    spy = Recorder(b)
    for k, (_, state, reference, _, _, _) in enumerate(_flown('anfitsmc', 50).steps):
        spy.update(ns_to_s(k * PERIOD_NS), state, reference, None if k == 0 else b.dt_s)
    assert spy._states() == Recorder(a)._states()
    for bad in (0.0, -0.004, math.nan, math.inf):
        before = spy._states()
        with pytest.raises(InputRefused, match='dt_s'):
            b.update(1.0, state, reference, bad)
        assert spy._states() == before
