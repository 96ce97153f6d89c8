# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The physical envelope (core/envelope.py) where files enter: the vehicle and gains files.

Each value outside it is refused with one line naming the key, the value and the bound; before
the envelope, 1e308 N*s^2 of thrust loaded (infinite thrust) and 1e200 rad/s overflowed.
"""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from anfitsmc_ros.core import envelope
from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.controllers import load_gains
from anfitsmc_ros.core.controllers.gains import default_gains_path
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import VehicleParams, load_vehicle


@pytest.mark.parametrize('key, value', [('thrust_coeff_n_s2', 1e308), ('arm_length_m', 1e300),
                                        ('motor_speed_max_radps', 1e200),
                                        ('mass_kg', 5000.0)])
def test_a_vehicle_outside_the_envelope_is_refused_naming_key_value_and_bound(key, value):
    mapping = load_vehicle().to_mapping()
    mapping[key] = value
    with pytest.raises(ConfigError) as err:
        VehicleParams.from_mapping(mapping, 'v.yaml')
    text = str(err.value)
    assert f'vehicle.{key}' in text and f'{envelope.VEHICLE_MAXIMA[key]}' in text
    assert f'{value}' in text and '\n' not in text


@pytest.mark.parametrize('rate', [0.0, 'fast', 1e6])
def test_a_gains_file_control_rate_outside_the_envelope_is_refused(tmp_path, rate):
    params = yaml.safe_load(default_gains_path().read_text())
    section = next(iter(params.values()))['ros__parameters']
    section['control_rate_hz'] = rate
    path = tmp_path / 'gains.yaml'
    path.write_text(yaml.safe_dump(params))
    with pytest.raises(ConfigError, match='control_rate_hz'):
        load_gains(path)


def _state(**overrides) -> VehicleState:
    values = dict(position_m=np.array([1.0, 2.0, 3.0]), velocity_mps=np.array([1.0, 0, 0]),
                  quaternion_wxyz=np.array([1.0, 0, 0, 0]), body_rates_radps=np.zeros(3))
    values.update({k: np.array(v, dtype=float) for k, v in overrides.items()})
    return VehicleState(**values)


@pytest.mark.parametrize('overrides, frames, expected', [
    ({}, ('odom', 'base_link'), ''),
    ({'position_m': [1e6, 0, 0]}, ('odom', 'base_link'),
     'pose.pose.position.x = 1e+06 m is outside the envelope (|pose.pose.position.x| <= 10000 m)'),
    ({'velocity_mps': [0, 1e150, 0]}, ('odom', 'base_link'), 'twist.twist.linear: norm 1e+150'),
    ({'body_rates_radps': [0, 0, 1e200]}, ('odom', 'base_link'), 'twist.twist.angular.z'),
    ({'quaternion_wxyz': [0, 0, 0, 0]}, ('odom', 'base_link'), 'norm 0 differs from 1'),
    ({'position_m': [np.nan, 0, 0]}, ('odom', 'base_link'), 'pose.pose.position.x = nan'),
    ({}, ('map', 'base_link'), "header.frame_id = 'map' is not 'odom'"),
    ({}, ('odom', 'imu'), "child_frame_id = 'imu' is not 'base_link'"),
])
def test_odometry_outside_the_envelope_is_named(overrides, frames, expected):
    problem = envelope.odometry_problem(_state(**overrides), *frames, 1e-3)
    assert (problem == '') if not expected else (expected in problem), problem


def test_the_shipped_files_are_inside_the_envelope():
    load_vehicle()
    load_gains()
