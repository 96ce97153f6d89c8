# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The geometric SE(3) law: its gain rules, its maths against numpy, its flights.

The attitude error, the desired rotation, the thrust and the torques are computed again here
from the paper's equations in plain numpy; the law must agree. It must fly ``sim`` and the
campaign path, and appear in every list derived from the registry.
"""
from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from anfitsmc_ros.campaign import fly_case, load_campaign
from anfitsmc_ros.core import controllers
from anfitsmc_ros.core.controllers import GainError, gain_rules, load_gains, make_controller
from anfitsmc_ros.core.controllers import registry
from anfitsmc_ros.core.controllers.laws.se3 import attitude_error, desired_rotation
from anfitsmc_ros.core.frames import euler_to_quat
from anfitsmc_ros.core.types import ReferenceSample, VehicleState
from anfitsmc_ros.core.vehicle import load_vehicle

ROOT = Path(__file__).resolve().parents[1]
GAINS = load_gains()


def _vee(skew: np.ndarray) -> np.ndarray:
    return np.array([skew[2, 1], skew[0, 2], skew[1, 0]])


def _rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), written out here (not the package's)."""
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def _desired(force: np.ndarray, yaw: float) -> np.ndarray:
    b3 = force / np.linalg.norm(force)
    b1c = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    b2 = np.cross(b3, b1c)
    b2 /= np.linalg.norm(b2)
    return np.column_stack([np.cross(b2, b3), b2, b3])


def test_gain_rules_refuse_what_the_law_cannot_fly():
    assert set(gain_rules('se3')) == {'k_error', 'k_rate'}
    gains = copy.deepcopy(GAINS)
    gains['se3']['k_error'][3] = -1.0
    with pytest.raises(GainError, match=r'se3.k_error\[3\] = -1 breaks the rule k_error > 0'):
        make_controller('se3', load_vehicle(), gains, 0.004)
    gains = copy.deepcopy(GAINS)
    gains['se3']['k_rate'] = [1.0] * 5
    with pytest.raises(GainError, match='se3.k_rate has 5 values'):
        make_controller('se3', load_vehicle(), gains, 0.004)
    del gains['se3']['k_rate']
    with pytest.raises(GainError, match='se3.k_rate: missing'):
        make_controller('se3', load_vehicle(), gains, 0.004)


def test_attitude_error_is_the_papers_on_so3():
    draws = np.random.default_rng(7).uniform(-1.2, 1.2, (50, 6))
    for angles in draws:
        desired, rotation = _rotation(*angles[:3]), _rotation(*angles[3:])
        expected = 0.5 * _vee(desired.T @ rotation - rotation.T @ desired)
        assert np.allclose(attitude_error(desired, rotation), expected, atol=1e-14)
    # A small rotation about body x away from the desired attitude is e_R ~ that angle on x.
    assert np.allclose(attitude_error(np.eye(3), _rotation(0.01, 0.0, 0.0)),
                       [np.sin(0.01), 0.0, 0.0], atol=1e-15)


def test_desired_rotation_points_b3_along_the_force_and_b1_toward_the_heading():
    for force, yaw in (([1.0, -2.0, 9.0], 0.3), ([0.0, 0.0, 9.81], -2.0), ([3.0, 1.0, 4.0], 3.1)):
        out = np.empty((3, 3))
        desired_rotation(*force, yaw, out)
        assert np.allclose(out, _desired(np.array(force), yaw), atol=1e-14)
        assert np.allclose(out.T @ out, np.eye(3), atol=1e-14)
        assert np.isclose(np.linalg.det(out), 1.0)


def test_one_update_gives_the_papers_thrust_and_torques():
    vehicle = load_vehicle()
    controller = make_controller('se3', vehicle, GAINS, 0.004)
    kx, kv = GAINS['se3']['k_error'], GAINS['se3']['k_rate']
    roll, pitch, yaw = 0.05, -0.03, 0.2
    omega = np.array([0.1, -0.2, 0.3])
    state = VehicleState(position_m=np.array([0.1, -0.05, 1.0]),
                         velocity_mps=np.array([0.05, 0.02, -0.01]),
                         quaternion_wxyz=euler_to_quat(roll, pitch, yaw),
                         body_rates_radps=omega)
    reference = ReferenceSample(position_m=np.array([0.0, 0.0, 1.02]),
                                velocity_mps=np.array([0.1, 0.0, 0.0]),
                                acceleration_mps2=np.array([0.2, -0.1, 0.05]),
                                yaw_rad=0.25, yaw_rate_radps=0.4, yaw_acceleration_radps2=0.1)
    command = controller.update(0.0, state, reference)
    m, gravity = vehicle.mass_kg, vehicle.gravity_mps2
    drag = np.asarray(vehicle.drag_linear_n_s_per_m) / m
    e = reference.position_m - state.position_m
    de = reference.velocity_mps - state.velocity_mps
    force = m * (reference.acceleration_mps2 + np.array(kx[:3]) * e + np.array(kv[:3]) * de
                 + drag * state.velocity_mps + np.array([0.0, 0.0, gravity]))
    rotation = _rotation(roll, pitch, yaw)
    desired = _desired(force, reference.yaw_rad)
    assert np.isclose(command.thrust_n, force @ rotation[:, 2], rtol=1e-12)
    inertia = np.diag(vehicle.inertia_kgm2)
    omega_d = reference.yaw_rate_radps * desired.T @ np.array([0.0, 0.0, 1.0])
    domega_d = reference.yaw_acceleration_radps2 * desired.T @ np.array([0.0, 0.0, 1.0])
    e_r = 0.5 * _vee(desired.T @ rotation - rotation.T @ desired)
    e_omega = omega - rotation.T @ desired @ omega_d
    k_r, k_omega = inertia @ np.array(kx[3:]), inertia @ np.array(kv[3:])
    angular_drag = np.asarray(vehicle.drag_angular_nm_s_per_rad)
    torque = (-k_r * e_r - k_omega * e_omega + np.cross(omega, inertia @ omega)
              - inertia @ (np.cross(omega, rotation.T @ desired @ omega_d)
                           - rotation.T @ desired @ domega_d) + angular_drag * omega)
    assert not any(command.internals['saturated'])
    assert np.allclose(command.torque_nm, torque, rtol=1e-9, atol=1e-12)
    # The attitude command is R_d.
    w, x, y, z = command.attitude_wxyz
    commanded = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                          [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                          [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    assert np.allclose(commanded, desired, atol=1e-12)


def test_se3_flies_sim_to_the_reference():
    result = subprocess.run(
        [sys.executable, '-m', 'anfitsmc_ros.sim', '--scenario',
         str(ROOT / 'config/scenarios/hover.yaml'), '--controller', 'se3', '--json'],
        capture_output=True, text=True, cwd=ROOT, timeout=1800)
    assert result.returncode == 0, result.stderr
    flight = json.loads(result.stdout)['se3']
    assert not flight['diverged']
    # The hover starts 1 m off; the last phase holds the vehicle at the reference.
    assert flight['phases'][0]['max_position_error_m'] > 0.5
    assert flight['phases'][-1]['rmse_position_m'] < 0.15, flight['phases']


def test_se3_flies_a_campaign_case():
    campaign = load_campaign(ROOT / 'config/campaigns/smoke.yaml')
    row = fly_case(campaign, 'se3', 0)
    assert row['controller'] == 'se3'
    assert not row['diverged']


def test_the_derived_lists_include_se3():
    assert controllers.CONTROLLER_TYPES == ('anfitsmc', 'tsmc', 'ftsmc', 'pid', 'se3')
    assert registry.get('se3').attitude is not None
    assert [part['name'] for part in registry.search_space('se3')] == [
        'k_error_position', 'k_rate_position', 'k_error_roll_pitch', 'k_rate_roll_pitch',
        'k_error_yaw', 'k_rate_yaw']
    assert '| se3 | `k_error` (per axis) |' in registry.gains_table()
    assert registry.gains_table() in (ROOT / 'docs/CONTROLLERS.md').read_text(encoding='utf-8')
    for module in ('anfitsmc_ros.sim', 'anfitsmc_ros.campaign', 'anfitsmc_ros.fly'):
        out = subprocess.run([sys.executable, '-m', module, '--help'], capture_output=True,
                             text=True, cwd=ROOT, timeout=300).stdout
        assert 'se3' in out, (module, out)
