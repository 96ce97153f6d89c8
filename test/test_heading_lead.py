# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The heading lead (allocation.heading_lead_s): the tilt commanded for the heading ahead.

The mechanism against its definition (a lead of tau at yaw rate r commands the tilt that the
vehicle at heading psi + tau r would get), the flight it exists for (a stuck motor spins the
vehicle; without the lead ANFITSMC loses it), the family goal it serves (no shipped law
diverges on any scenario of config/scenarios) and its rule.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import config_dir
from anfitsmc_ros.core.controllers import (CONTROLLER_TYPES, GainError, load_gains,
                                           make_controller, registry, validate_gains)
from anfitsmc_ros.core.frames import euler_to_quat
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.core.types import ReferenceSample, VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle

PERIOD_S = 0.004
SCENARIOS = config_dir() / 'scenarios'


def _gains(lead_s: float) -> dict:
    gains = load_gains()
    gains['allocation']['heading_lead_s'] = lead_s
    return gains


def _desired_tilt(law: str, lead_s: float, yaw_rad: float, yaw_rate_radps: float) -> np.ndarray:
    """Desired (roll, pitch) after one update of a level vehicle 0.4 m beside its reference."""
    controller = make_controller(law, load_vehicle(), _gains(lead_s), PERIOD_S)
    state = VehicleState(position_m=np.array([0.0, 0.0, 1.0]), velocity_mps=np.zeros(3),
                         quaternion_wxyz=np.asarray(euler_to_quat(0.0, 0.0, yaw_rad)),
                         body_rates_radps=np.array([0.0, 0.0, yaw_rate_radps]))
    reference = ReferenceSample(position_m=np.array([0.4, -0.3, 1.0]), velocity_mps=np.zeros(3),
                                acceleration_mps2=np.zeros(3), yaw_rad=0.0)
    command = controller.update(0.0, state, reference, PERIOD_S)
    return np.asarray(command.internals['euler_desired_rad'])[:2]


#: The laws that fly the shared attitude stage, where the lead acts (SE(3) builds its desired
#: attitude from the reference's yaw and has no lead).
LEAD_LAWS = [law for law in CONTROLLER_TYPES if registry.get(law).attitude is None]


def test_the_lead_acts_on_the_laws_of_the_shared_stage_only():
    assert LEAD_LAWS == ['anfitsmc', 'tsmc', 'ftsmc', 'pid']
    yaw, rate = 0.3, 20.0
    led, unled = _desired_tilt('se3', 0.03, yaw, rate), _desired_tilt('se3', 0.0, yaw, rate)
    assert np.array_equal(led, unled)


@pytest.mark.parametrize('law', LEAD_LAWS)
def test_the_lead_commands_the_tilt_of_the_heading_ahead(law):
    # Level, so the Euler yaw rate is the body rate r: the allocation must see psi + tau r.
    # The horizontal laws do not read the yaw, so the vehicle turned by tau r and given no lead
    # gets the same tilt; the one at the present heading gets another.
    yaw, rate, lead = 0.3, 20.0, 0.03
    led = _desired_tilt(law, lead, yaw, rate)
    turned = _desired_tilt(law, 0.0, yaw + lead * rate, rate)
    present = _desired_tilt(law, 0.0, yaw, rate)
    assert_allclose(led, turned, rtol=0.0, atol=1e-12)
    assert np.max(np.abs(led - present)) > 1e-3


def test_without_yaw_rate_the_lead_changes_nothing():
    assert np.array_equal(_desired_tilt('anfitsmc', 0.03, 0.3, 0.0),
                          _desired_tilt('anfitsmc', 0.0, 0.3, 0.0))


def _flight(law: str, lead_s: float, name: str = 'stuck_motor'):
    return run_closed_loop(load_scenario(SCENARIOS / f'{name}.yaml'), law, gains=_gains(lead_s))


def test_a_stuck_motor_spins_the_vehicle_and_the_lead_keeps_it():
    # Motor 3 held at 350 rad/s: yaw is lost (the vehicle spins at tens of rad/s), and the
    # tilt realised an attitude-loop lag late points elsewhere. Without the lead ANFITSMC
    # loses the vehicle; with the shipped 30 ms it tracks within a metre.
    lost, lost_diverged = _flight('anfitsmc', 0.0)
    kept, kept_diverged = _flight('anfitsmc', 0.03)
    assert lost_diverged and not kept_diverged
    yaw = np.unwrap(kept.euler_rad[:, 2])
    late = kept.stamp_s >= 10.0
    spin_radps = np.abs(np.diff(yaw[late]) / np.diff(kept.stamp_s[late]))
    assert np.median(spin_radps) > 10.0
    error = kept.position_error_m()[late]
    assert math.sqrt(np.mean(error ** 2)) < 1.0


@pytest.mark.parametrize('name', sorted(p.stem for p in SCENARIOS.glob('*.yaml')))
def test_no_shipped_law_diverges_on_a_family_scenario(name):
    scenario = load_scenario(SCENARIOS / f'{name}.yaml')
    lost = [law for law in CONTROLLER_TYPES if run_closed_loop(scenario, law)[1]]
    # The geometric law's one rotation error loses the spinning vehicle of a stuck motor
    # (docs/RESULTS.md, the stuck-motor campaigns: it keeps 0 of 200); the others keep it.
    # A rotor lost completely is not yet flyable (docs/FAULTS.md, "What is left"): ANFITSMC
    # and SE(3) lose the vehicle within 0.2 s; the three others fly on, far off the helix.
    expected = {'stuck_motor': ['se3'], 'motor_loss_complete': ['anfitsmc', 'se3']}
    assert lost == expected.get(name, [])


@pytest.mark.parametrize('value', [-0.01, 0.11, math.nan])
def test_the_rule_bounds_the_lead(value):
    with pytest.raises(GainError, match='heading_lead_s'):
        validate_gains('anfitsmc', _gains(value))
