# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Frames, setpoint encoding and telemetry parsing of the MAVLink side, on real MAVLink bytes."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

import anfitsmc_ros.mavlink  # noqa: F401
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.frames import euler_to_quat, quat_to_rotation_matrix, yaw_to_quat
from anfitsmc_ros.mavlink.frames import (enu_to_ned, flu_to_frd, quat_enu_flu_to_ned_frd,
                                         quat_ned_frd_to_enu_flu)
from anfitsmc_ros.mavlink.setpoints import (SetpointConfig, actuator_target, attitude_target,
                                            normalise_thrust)
from anfitsmc_ros.mavlink.telemetry import TelemetryAssembler, odometry_to_state

# Independent rotation matrices: columns of the target frame's axes in the source frame.
ENU_TO_NED = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], dtype=float)
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])


def _wire(msg):
    """Encode then decode through a real MAVLink 2 parser."""
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
    buf = msg.pack(mav)
    decoder = mavlink.MAVLink(None)
    return decoder.decode(bytearray(buf))


def test_vectors_follow_mavros():
    assert_allclose(enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    assert_allclose(flu_to_frd([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])


def test_identity_ned_attitude_is_enu_yaw_plus_90_deg():
    q_enu = quat_ned_frd_to_enu_flu(np.array([1.0, 0.0, 0.0, 0.0]))
    assert_allclose(q_enu, yaw_to_quat(math.pi / 2), atol=1e-12)
    assert_allclose(quat_enu_flu_to_ned_frd(yaw_to_quat(math.pi / 2)), [1, 0, 0, 0], atol=1e-12)


@pytest.mark.parametrize('euler', [(0.3, -0.2, 1.1), (-0.5, 0.4, -2.8), (0.0, 0.0, 0.0)])
def test_attitude_conversion_matches_rotation_matrices(euler):
    q_enu = euler_to_quat(*euler)
    q_ned = quat_enu_flu_to_ned_frd(q_enu)
    # R_NED<-FRD = T_ENU->NED  R_ENU<-FLU  T_FLU->FRD^T, computed with matrices only
    expected = ENU_TO_NED @ quat_to_rotation_matrix(q_enu) @ FLU_TO_FRD.T
    assert_allclose(quat_to_rotation_matrix(q_ned), expected, atol=1e-12)
    assert q_ned[0] >= 0.0
    assert_allclose(quat_to_rotation_matrix(quat_ned_frd_to_enu_flu(q_ned)),
                    quat_to_rotation_matrix(q_enu), atol=1e-12)


CONFIG = SetpointConfig(mode='attitude', hover_thrust=0.4, mass_kg=2.0, gravity_mps2=9.81)


def test_attitude_mode_fields_and_type_mask():
    q_enu = euler_to_quat(0.1, -0.2, 0.7)
    msg = _wire(attitude_target(q_enu, 2.0 * 9.81, CONFIG, 1234, 7, 1))
    assert msg.get_type() == 'SET_ATTITUDE_TARGET'
    assert msg.type_mask == 7        # body roll, pitch, yaw rates ignored
    assert (msg.target_system, msg.target_component, msg.time_boot_ms) == (7, 1, 1234)
    assert_allclose(quat_to_rotation_matrix(np.array(msg.q)),
                    ENU_TO_NED @ quat_to_rotation_matrix(q_enu) @ FLU_TO_FRD.T, atol=1e-6)
    assert msg.thrust == pytest.approx(0.4, abs=1e-6)     # hover: U1 = m g -> hover_thrust


def test_rates_mode_ignores_attitude_and_sends_frd_rates():
    config = SetpointConfig(mode='rates', hover_thrust=0.5, mass_kg=2.0, gravity_mps2=9.81,
                            rate_gain_per_s=(5.0, 5.0, 5.0), max_rate_radps=(3.0, 3.0, 3.0))
    current = np.array([1.0, 0.0, 0.0, 0.0])
    desired = euler_to_quat(0.0, 0.0, 0.2)          # 0.2 rad yaw left (FLU +z)
    msg = _wire(attitude_target(desired, 9.81, config, 0, 1, 1, q_current_enu_flu=current))
    assert msg.type_mask == 128
    assert_allclose([msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate],
                    [0.0, 0.0, -1.0], atol=1e-6)     # FRD yaw rate is minus FLU's
    assert msg.thrust == pytest.approx(0.25, abs=1e-6)
    with pytest.raises(ValueError, match='telemetry'):
        attitude_target(desired, 9.81, config, 0, 1, 1)


def test_actuator_mode_group_0_normalised_frd_and_clamped():
    config = SetpointConfig(mode='actuator', normalisation='max', max_thrust_n=40.0,
                            max_torque_nm=(0.5, 0.5, 0.1))
    msg = _wire(actuator_target(10.0, np.array([0.25, 0.1, -0.3]), config, 99, 1, 1))
    assert msg.get_type() == 'SET_ACTUATOR_CONTROL_TARGET' and msg.group_mlx == 0
    assert_allclose(msg.controls, [0.5, -0.2, 1.0, 0.25, 0, 0, 0, 0], atol=1e-6)


@pytest.mark.parametrize('thrust_n,expected',
                         [(-5.0, 0.1), (0.0, 0.1), (500.0, 0.9), (19.62, 0.5)])
def test_thrust_clamping(thrust_n, expected):
    config = SetpointConfig(hover_thrust=0.5, mass_kg=2.0, gravity_mps2=9.81, thrust_min=0.1,
                            thrust_max=0.9)
    assert normalise_thrust(thrust_n, config) == pytest.approx(expected)


def test_non_finite_command_is_refused():
    with pytest.raises(ValueError, match='not finite'):
        attitude_target(np.array([1.0, 0, 0, 0]), math.nan, CONFIG, 0, 1, 1)
    with pytest.raises(ValueError, match='not finite'):
        attitude_target(np.array([math.nan, 0, 0, 0]), 10.0, CONFIG, 0, 1, 1)


def test_setpoint_config_names_bad_keys():
    good = {'mode': 'attitude', 'normalisation': 'hover', 'hover_thrust': 0.5,
            'max_thrust_n': 60.0,
            'thrust_min': 0.0, 'thrust_max': 1.0, 'max_torque_nm': [1.0, 1.0, 0.2],
            'rate_gain_per_s': [6.0, 6.0, 4.0], 'max_rate_radps': [3.0, 3.0, 2.0]}
    assert SetpointConfig.from_params(good, 2.0, 9.81).hover_thrust == 0.5
    with pytest.raises(ConfigError, match='setpoint.mode'):
        SetpointConfig.from_params({**good, 'mode': 'velocity'}, 2.0, 9.81)
    with pytest.raises(ConfigError, match='setpoint.hover_thrust'):
        SetpointConfig.from_params({**good, 'hover_thrust': 1.5}, 2.0, 9.81)


def test_local_position_and_attitude_become_enu_flu_state():
    asm = TelemetryAssembler('local_position')
    q_enu = euler_to_quat(0.1, 0.2, 0.3)
    q_ned = quat_enu_flu_to_ned_frd(q_enu)
    assert asm.update(_wire(mavlink.MAVLink_attitude_quaternion_message(
        5, *q_ned, 0.1, 0.2, 0.3, [0, 0, 0, 0]))) is None      # no position yet
    asm.update(_wire(mavlink.MAVLink_local_position_ned_message(
        5, 1.0, 2.0, -3.0, 0.5, -0.5, 1.0)))
    state = asm.update(_wire(mavlink.MAVLink_attitude_quaternion_message(
        6, *q_ned, 0.1, 0.2, 0.3, [0, 0, 0, 0])))
    assert_allclose(state.position_m, [2.0, 1.0, 3.0], atol=1e-6)
    assert_allclose(state.velocity_mps, [-0.5, 0.5, -1.0], atol=1e-6)
    assert_allclose(state.body_rates_radps, [0.1, -0.2, -0.3], atol=1e-6)
    assert_allclose(quat_to_rotation_matrix(state.quaternion_wxyz),
                    quat_to_rotation_matrix(q_enu), atol=1e-6)


@pytest.mark.parametrize('child', [mavlink.MAV_FRAME_BODY_FRD, mavlink.MAV_FRAME_LOCAL_NED])
def test_odometry_honours_child_frame_id(child):
    q_enu = euler_to_quat(0.2, -0.1, 1.0)
    velocity_enu = np.array([1.0, -2.0, 0.5])
    if child == mavlink.MAV_FRAME_BODY_FRD:
        velocity = FLU_TO_FRD @ quat_to_rotation_matrix(q_enu).T @ velocity_enu
    else:
        velocity = ENU_TO_NED @ velocity_enu
    nan21 = [math.nan] * 21
    msg = _wire(mavlink.MAVLink_odometry_message(
        1, mavlink.MAV_FRAME_LOCAL_NED, child, 1.0, 2.0, -3.0,
        list(quat_enu_flu_to_ned_frd(q_enu)), *velocity, 0.0, 0.0, 0.0, nan21, nan21, 0, 0, 100))
    state = odometry_to_state(msg)
    assert_allclose(state.velocity_mps, velocity_enu, atol=1e-5)
    assert_allclose(state.position_m, [2.0, 1.0, 3.0], atol=1e-6)


def test_non_finite_telemetry_is_rejected_and_counted():
    asm = TelemetryAssembler('odometry')
    nan21 = [math.nan] * 21
    msg = _wire(mavlink.MAVLink_odometry_message(
        1, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, math.nan, 0.0, 0.0,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, nan21, nan21, 0, 0, 100))
    assert asm.update(msg) is None
    assert asm.rejected == 1 and 'position' in asm.last_error
    bad_frame = _wire(mavlink.MAVLink_odometry_message(
        1, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_GLOBAL, 0.0, 0.0, 0.0,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, nan21, nan21, 0, 0, 100))
    assert asm.update(bad_frame) is None and 'child_frame_id' in asm.last_error


def test_local_position_with_non_finite_velocity_is_rejected_whole():
    # PX4 sends NaN for a velocity it does not know: the message must be dropped as a whole,
    # not leave a new position paired with no (or an older) velocity.
    asm = TelemetryAssembler('local_position')
    q_ned = quat_enu_flu_to_ned_frd(euler_to_quat(0.0, 0.0, 0.0))
    asm.update(_wire(mavlink.MAVLink_local_position_ned_message(
        5, 1.0, 2.0, -3.0, math.nan, 0.0, 0.0)))
    assert asm.rejected == 1 and 'velocity' in asm.last_error
    assert asm.update(_wire(mavlink.MAVLink_attitude_quaternion_message(
        6, *q_ned, 0.0, 0.0, 0.0, [0, 0, 0, 0]))) is None      # still no position
    asm.update(_wire(mavlink.MAVLink_local_position_ned_message(
        7, 1.0, 2.0, -3.0, 0.5, -0.5, 1.0)))
    asm.update(_wire(mavlink.MAVLink_local_position_ned_message(
        8, 9.0, 9.0, -9.0, math.nan, 0.0, 0.0)))
    state = asm.update(_wire(mavlink.MAVLink_attitude_quaternion_message(
        9, *q_ned, 0.0, 0.0, 0.0, [0, 0, 0, 0])))
    assert asm.rejected == 2
    assert_allclose(state.position_m, [2.0, 1.0, 3.0], atol=1e-6)     # of message 7, not 8
    assert_allclose(state.velocity_mps, [-0.5, 0.5, -1.0], atol=1e-6)
