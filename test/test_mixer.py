# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The "+" mixer against rigid-body statics, its inverse, its limits; the vehicle file's checks."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from anfitsmc_ros.core import mixer
from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.vehicle import VEHICLE_KEYS, VehicleParams, load_vehicle


@pytest.fixture(scope='module')
def vehicle():
    return load_vehicle()


def test_vehicle_file_holds_table_1_and_rotor_constants(vehicle):
    assert isinstance(vehicle, VehicleParams)
    assert vehicle.mass_kg == 2.0
    assert vehicle.inertia_kgm2 == (5.745e-3, 5.745e-3, 1.175e-2)
    assert vehicle.drag_linear_n_s_per_m == (0.01, 0.01, 0.01)
    assert vehicle.drag_angular_nm_s_per_rad == (1.49e-3, 1.35e-2, 1.6e-4)
    assert (vehicle.thrust_coeff_n_s2, vehicle.arm_length_m, vehicle.torque_coeff_nm_s2) == \
        (2.98e-5, 0.225, 1.14e-6)
    assert vehicle.motor_speed_max_radps == 709.0


def test_vehicle_is_frozen_and_copies_are_made_with_replace(vehicle):
    with pytest.raises(dataclasses.FrozenInstanceError):
        vehicle.mass_kg = 3.0
    heavier = dataclasses.replace(vehicle, mass_kg=2.4)
    assert heavier.mass_kg == 2.4 and vehicle.mass_kg == 2.0
    assert heavier.inertia_kgm2 == vehicle.inertia_kgm2


def test_mapping_round_trip_and_keys_are_the_fields(vehicle):
    section = vehicle.to_mapping()
    assert tuple(section) == VEHICLE_KEYS == tuple(f.name for f in dataclasses.fields(vehicle))
    assert section['inertia_kgm2'] == [5.745e-3, 5.745e-3, 1.175e-2]   # lists, as YAML has
    assert VehicleParams.from_mapping(section) == vehicle


def test_round_trip_inputs_to_speeds_and_back(vehicle):
    rng = np.random.default_rng(1)
    for _ in range(50):
        inputs = rng.uniform([5.0, -1.0, -1.0, -0.3], [50.0, 1.0, 1.0, 0.3])
        w_sq = mixer.inputs_to_motor_speeds_sq(inputs, vehicle)
        assert_allclose(mixer.motor_speeds_sq_to_inputs(w_sq, vehicle), inputs,
                        rtol=1e-12, atol=1e-12)


def test_inverse_is_the_matrix_inverse(vehicle):
    matrix = mixer.mixing_matrix(vehicle)
    inputs = np.array([20.0, 0.3, -0.2, 0.05])
    assert_allclose(mixer.inputs_to_motor_speeds_sq(inputs, vehicle),
                    np.linalg.solve(matrix, inputs), rtol=1e-12)
    w_sq = np.array([1.1e5, 1.6e5, 1.3e5, 1.9e5])
    assert_allclose(mixer.motor_speeds_sq_to_inputs(w_sq, vehicle), matrix @ w_sq, rtol=1e-12)


def test_torques_match_rotor_positions_in_flu(vehicle):
    """Roll and pitch torques are r x F of rotors at front, right, back, left (FLU)."""
    c, d = vehicle.thrust_coeff_n_s2, vehicle.arm_length_m
    positions = d * np.array([[1.0, 0, 0], [0, -1.0, 0], [-1.0, 0, 0], [0, 1.0, 0]])
    w_sq = np.array([1.0e5, 1.4e5, 1.7e5, 2.2e5])
    torque = sum(np.cross(r, [0.0, 0.0, c * w]) for r, w in zip(positions, w_sq))
    inputs = mixer.motor_speeds_sq_to_inputs(w_sq, vehicle)
    assert_allclose(inputs[0], c * w_sq.sum())
    assert_allclose(inputs[1:3], torque[0:2], rtol=1e-12)


def test_hover_speed_is_the_equal_split_of_the_weight(vehicle):
    weight = vehicle.mass_kg * vehicle.gravity_mps2
    w_sq = mixer.inputs_to_motor_speeds_sq([weight, 0.0, 0.0, 0.0], vehicle)
    assert_allclose(w_sq, [mixer.hover_motor_speed_radps(vehicle) ** 2] * 4, rtol=1e-12)
    assert_allclose(4 * vehicle.thrust_coeff_n_s2 * mixer.hover_motor_speed_radps(vehicle) ** 2,
                    weight)


def test_input_limits_bound_every_reachable_input(vehicle):
    limits = mixer.input_limits(vehicle)
    high = vehicle.motor_speed_max_radps ** 2
    assert_allclose(limits['thrust_max_n'], 4 * vehicle.thrust_coeff_n_s2 * high)
    assert limits['thrust_min_n'] == 0.0
    # The bounds are attained at corners of the speed box ...
    assert_allclose(mixer.motor_speeds_sq_to_inputs([0, 0, 0, high], vehicle)[1],
                    limits['torque_max_nm'][0])
    assert_allclose(mixer.motor_speeds_sq_to_inputs([0, 0, high, 0], vehicle)[2],
                    limits['torque_max_nm'][1])
    assert_allclose(mixer.motor_speeds_sq_to_inputs([high, 0, high, 0], vehicle)[3],
                    limits['torque_max_nm'][2])
    # ... and never exceeded inside it.
    rng = np.random.default_rng(2)
    inputs = np.array([mixer.motor_speeds_sq_to_inputs(w, vehicle)
                       for w in rng.uniform(0.0, high, size=(2000, 4))])
    assert np.all(inputs[:, 0] <= limits['thrust_max_n'] + 1e-9)
    assert np.all(np.abs(inputs[:, 1:]) <= np.array(limits['torque_max_nm']) + 1e-12)


def test_clip_applies_the_speed_limits(vehicle):
    high = vehicle.motor_speed_max_radps ** 2
    assert_allclose(mixer.clip_motor_speeds_sq([-5.0, 10.0, 2 * high, high], vehicle),
                    [0.0, 10.0, high, high])


def _write_vehicle(tmp_path, section):
    path = tmp_path / 'vehicle.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'vehicle': section}}}))
    return path


@pytest.mark.parametrize('change, key', [
    (lambda v: v.pop('mass_kg'), 'vehicle.mass_kg'),
    (lambda v: v.update(mass_kg=-2.0), 'vehicle.mass_kg'),
    (lambda v: v.update(masskg=2.0), 'vehicle.masskg'),
    (lambda v: v.update(inertia_kgm2=[1.0, 2.0]), 'vehicle.inertia_kgm2'),
    (lambda v: v.update(drag_angular_nm_s_per_rad=[0.1, 'x', 0.1]),
     'vehicle.drag_angular_nm_s_per_rad[1]'),
    (lambda v: v.update(motor_speed_max_radps=100.0), 'vehicle.motor_speed_max_radps'),
])
def test_bad_vehicle_files_are_refused_naming_file_and_key(tmp_path, vehicle, change, key):
    section = vehicle.to_mapping()
    change(section)
    path = _write_vehicle(tmp_path, section)
    with pytest.raises(ConfigError) as err:
        load_vehicle(path)
    assert err.value.key == key
    assert str(path) in str(err.value)


@pytest.mark.parametrize('old, new', [
    ('thrust_coeff', 'thrust_coeff_n_s2'), ('torque_coeff', 'torque_coeff_nm_s2'),
    ('drag_linear', 'drag_linear_n_s_per_m'), ('drag_angular', 'drag_angular_nm_s_per_rad'),
])
def test_old_key_names_are_unknown_and_the_error_lists_the_new_ones(tmp_path, vehicle, old, new):
    section = vehicle.to_mapping()
    section[old] = section.pop(new)
    path = _write_vehicle(tmp_path, section)
    with pytest.raises(ConfigError) as err:
        load_vehicle(path)
    assert err.value.key == f'vehicle.{old}'
    assert 'unknown key' in err.value.problem
    assert all(key in err.value.problem for key in VEHICLE_KEYS)
