# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated autopilot's mixing against independent computations, and its independence.

Within the rotors' range, PX4's and ArduPilot's mixers must give exactly the wrench asked for:
the motor commands are checked against the squared speeds solved from the plant's own mixing
matrix with ``numpy.linalg.solve``. Beyond it, the firmwares' priorities: PX4 never raises the
thrust and gives up yaw first; ArduPilot keeps the direction of roll and pitch and gives yaw at
least its headroom. And the simulated autopilot shares no code with the project's controllers.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from anfitsmc_ros.core.mixer import mixing_matrix
from anfitsmc_ros.core.vehicle import load_vehicle
from anfitsmc_ros.mavlink.sim.mixing import ArduPilotMixer, Px4Mixer, Rotors
from test_import_graph import REPO, import_graph

VEHICLE = load_vehicle()
LAYOUTS = ['plus', 'x']


def vehicle_of(layout: str):
    return dataclasses.replace(VEHICLE, rotor_layout=layout)


def mixers(layout: str):
    rotors = Rotors.of_vehicle(vehicle_of(layout))
    hover = rotors.throttle(VEHICLE.mass_kg * VEHICLE.gravity_mps2)
    return rotors, {'px4': Px4Mixer(rotors), 'ardupilot': ArduPilotMixer(rotors, hover, 0.5, 0.2)}


def solved_commands(layout: str, inputs: np.ndarray) -> np.ndarray:
    """Motor commands 0..1 of [U1..U4], solved from the plant's mixing matrix directly."""
    vehicle = vehicle_of(layout)
    speed_sq = np.linalg.solve(mixing_matrix(vehicle), inputs)
    low, high = VEHICLE.motor_speed_min_radps ** 2, VEHICLE.motor_speed_max_radps ** 2
    return (speed_sq - low) / (high - low)


@pytest.mark.parametrize('layout', LAYOUTS)
@pytest.mark.parametrize('profile', ['px4', 'ardupilot'])
def test_within_range_the_mixer_gives_the_wrench_asked_for(layout, profile):
    rotors, by_profile = mixers(layout)
    mixer = by_profile[profile]
    rng = np.random.default_rng(3)
    weight_n = VEHICLE.mass_kg * VEHICLE.gravity_mps2
    checked = 0
    for _ in range(300):
        thrust_n = weight_n * rng.uniform(0.6, 1.4)
        torque_norm = rng.uniform(-0.15, 0.15, 3)
        wanted = np.concatenate(([thrust_n], torque_norm * mixer.torque_authority_nm))
        expected = solved_commands(layout, wanted)
        if expected.min() < 0.0 or expected.max() > 1.0:
            continue                       # beyond the rotors: the priorities below
        if profile == 'px4':
            commands = mixer.mix_commands(*torque_norm, rotors.throttle(thrust_n))
        else:
            commands, limit = mixer.mix_commands(*torque_norm, rotors.throttle(thrust_n))
            assert not limit.any()
        np.testing.assert_allclose(commands, expected, atol=1e-9)
        inputs, saturated = mixer.mix_inputs(thrust_n, torque_norm)
        np.testing.assert_allclose(inputs, wanted, rtol=1e-9, atol=1e-12)
        assert not saturated.any()
        checked += 1
    assert checked > 100


@pytest.mark.parametrize('layout', LAYOUTS)
def test_authority_is_the_firmwares_normalisation(layout):
    _, by_profile = mixers(layout)
    arm_m, span_n = VEHICLE.arm_length_m, Rotors.of_vehicle(VEHICLE).thrust_range_n()
    drag_m = VEHICLE.torque_coeff_nm_s2 / VEHICLE.thrust_coeff_n_s2
    # PX4: 1/sqrt(2) of the range on each rotor of the "+" pair, 1/2 on each of the X
    # frame's four (the same column norm), yaw's largest entry 1; ArduPilot: every factor
    # +-0.5.
    px4_tilt = (np.sqrt(2.0) if layout == 'plus' else 2.0) * arm_m * span_n
    ardu_tilt = arm_m * span_n if layout == 'plus' else np.sqrt(2.0) * arm_m * span_n
    np.testing.assert_allclose(by_profile['px4'].torque_authority_nm,
                               [px4_tilt, px4_tilt, 4.0 * drag_m * span_n], rtol=1e-12)
    np.testing.assert_allclose(by_profile['ardupilot'].torque_authority_nm,
                               [ardu_tilt, ardu_tilt, 2.0 * drag_m * span_n], rtol=1e-12)


@pytest.mark.parametrize('layout', LAYOUTS)
def test_px4_desaturation_lowers_thrust_and_gives_up_yaw_first(layout):
    rotors, by_profile = mixers(layout)
    mixer = by_profile['px4']
    # Near full thrust a roll demand cannot fit: the thrust comes down to make room.
    commands = mixer.mix_commands(0.4, 0.0, 0.0, 0.95)
    assert commands.min() >= 0.0 and commands.max() <= 1.0
    given = rotors.effectiveness() @ commands
    assert given[1] / mixer.torque_authority_nm[0] == pytest.approx(0.4, abs=1e-9)
    assert given[0] < 0.95 * rotors.count * rotors.thrust_range_n()
    # At low thrust it is never raised (airmode off): roll is cut instead.
    commands = mixer.mix_commands(0.4, 0.0, 0.0, 0.05)
    given = rotors.effectiveness() @ commands
    assert given[0] <= 0.05 * rotors.count * rotors.thrust_range_n() + 1e-9
    assert 0.0 < given[1] / mixer.torque_authority_nm[0] < 0.4
    # Roll and pitch that fit keep all of it; yaw gives way.
    commands = mixer.mix_commands(0.3, 0.0, 0.9, 0.5)
    given = (rotors.effectiveness() @ commands)[1:] / mixer.torque_authority_nm
    assert given[0] == pytest.approx(0.3, abs=1e-9) and 0.0 < given[2] < 0.9


@pytest.mark.parametrize('layout', LAYOUTS)
def test_ardupilot_keeps_attitude_before_throttle_and_its_yaw_headroom(layout):
    rotors, by_profile = mixers(layout)
    mixer = by_profile['ardupilot']
    # Roll, pitch beyond the range: scaled together (direction kept), all flagged.
    commands, limit = mixer.mix_commands(1.6, 0.8, 0.0, 0.5)
    given = (rotors.effectiveness() @ commands)[1:] / mixer.torque_authority_nm
    assert limit.all() and commands.min() >= -1e-12 and commands.max() <= 1.0 + 1e-12
    assert given[0] / given[1] == pytest.approx(2.0, rel=1e-9) and given[0] < 1.6
    # Low throttle, roll asked: the throttle rises to give it (attitude first), up to the
    # average of the demand and hover.
    commands, limit = mixer.mix_commands(0.3, 0.0, 0.0, 0.1)
    given = rotors.effectiveness() @ commands
    assert not limit.any() and given[1] / mixer.torque_authority_nm[0] == pytest.approx(0.3)
    assert given[0] > 0.1 * rotors.count * rotors.thrust_range_n()
    # Pitch using nearly the whole room still leaves yaw its headroom (MOT_YAW_HEADROOM 0.2).
    commands, limit = mixer.mix_commands(0.0, 0.95, 0.9, 0.5)
    given = (rotors.effectiveness() @ commands)[1:] / mixer.torque_authority_nm
    assert limit[2]
    if layout == 'plus':       # pitch and yaw use different rotors' room: both fit
        np.testing.assert_allclose(given, [0.0, 0.95, 0.2], atol=1e-9)
    else:                      # every rotor carries both: scaled together
        assert limit.all() and given[2] / given[1] == pytest.approx(0.2 / 0.95)


def test_the_simulated_autopilot_shares_no_code_with_the_controllers():
    graph = import_graph(REPO)
    start = [m for m in graph if m.startswith('anfitsmc_ros.mavlink.sim')
             or m == 'anfitsmc_ros.mavlink.vehicle_sim']
    assert 'anfitsmc_ros.mavlink.sim.control' in start
    seen, todo = set(start), list(start)
    while todo:
        for target in graph[todo.pop()]:
            if target not in seen:
                seen.add(target)
                todo.append(target)
    shared = sorted(m for m in seen if m.startswith('anfitsmc_ros.core.controllers'))
    assert shared == [], f'the simulated autopilot reaches {shared}'
