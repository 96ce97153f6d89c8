# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The records a controller kernel reads and mutates: constants, counters, per-channel states.

Each is a numpy structured dtype, so compiled code reads ``constants.mass_kg`` or
``states[i].k_hat`` at a fixed offset, and Python reads the same bytes by name. A law's own
per-channel gain record is declared by the law (:mod:`registry`).
"""
from __future__ import annotations

import numpy as np

#: The scalar constants of a controller (one record; the kernel reads ``constants[0]``).
CONSTANTS = np.dtype([(name, np.float64) for name in (
    'mass_kg', 'gravity_mps2', 'thrust_min_n', 'thrust_max_n', 'tilt_max_rad',
    'vertical_floor_mps2', 'anti_windup_per_channel',
    'gyro_roll', 'gyro_pitch', 'gyro_yaw', 'scale_x', 'scale_y', 'scale_z', 'scale_roll',
    'scale_pitch', 'scale_yaw', 'thrust_coeff_n_s2', 'arm_length_m', 'torque_coeff_nm_s2',
    'rotor_azimuth_rad', 'w2_min', 'w2_max', 'period_s', 'max_step_s',
    'odometry_delay_s', 'motor_time_constant_s', 'heading_lead_s')], align=True)
#: What the kernel counts (one record): steps held, inputs in the history, the history's next
#: row, whether ``observer[1]`` holds a previous odometry (0 or 1).
COUNTERS = np.dtype([(name, np.int64) for name in ('held', 'stored', 'next', 'observed')],
                    align=True)
#: The states a law may integrate, one record per channel (x, y, z, roll, pitch, yaw): the
#: error integral and ANFITSMC's estimates; a law leaves the ones it has not at 0.
CHANNEL_STATES = np.dtype([(name, np.float64) for name in ('integral', 'k_hat', 'sigma_hat')],
                          align=True)
#: The field every law's gain record starts with: the channel's nominal drag k/J (1/s), which
#: the laws cancel and the prediction flies.
DRAG_FIELD = 'drag'
#: What the position stage hands the attitude stage and what that stage gives back (one record
#: per update, scratch): the commanded acceleration u (without g) and the measured Euler angles
#: and their rates in; the collective thrust, the torques before the rotor limits, the desired
#: attitude as Euler angles with the desired roll and pitch rates, and the saturations out.
ATTITUDE_STAGE = np.dtype([
    *((name, np.float64) for name in (
        'ux', 'uy', 'uz', 'roll', 'pitch', 'yaw', 'roll_rate', 'pitch_rate', 'yaw_rate',
        'thrust_n', 'roll_nm', 'pitch_nm', 'yaw_nm', 'roll_d', 'pitch_d', 'yaw_d',
        'roll_rate_d', 'pitch_rate_d')),
    ('thrust_saturated', np.bool_), ('tilt_saturated', np.bool_)], align=True)
