# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The layout of a controller kernel's arrays: the ``constants`` vector and the ``counters``.

Shared by :mod:`step` (the update) and :mod:`prediction` (the prediction over the odometry's
latency), which both index them.
"""
from __future__ import annotations

#: The scalar constants of a controller, in the order of its ``constants`` vector.
CONSTANT_NAMES = (
    'mass_kg', 'gravity_mps2', 'thrust_min_n', 'thrust_max_n', 'tilt_max_rad',
    'vertical_floor_mps2', 'anti_windup_per_channel', 'epsilon',
    'gyro_roll', 'gyro_pitch', 'gyro_yaw', 'scale_x', 'scale_y', 'scale_z', 'scale_roll',
    'scale_pitch', 'scale_yaw', 'thrust_coeff_n_s2', 'arm_length_m', 'torque_coeff_nm_s2',
    'rotor_azimuth_rad', 'w2_min', 'w2_max', 'period_s', 'max_step_s', 'robust',
    'odometry_delay_s', 'motor_time_constant_s', 'heading_lead_s')
(C_MASS, C_GRAVITY, C_THRUST_MIN, C_THRUST_MAX, C_TILT_MAX, C_VERTICAL_FLOOR,
 C_PER_CHANNEL, C_EPS, C_GYRO_ROLL, C_GYRO_PITCH, C_GYRO_YAW, C_SCALE_X, C_SCALE_Y, C_SCALE_Z,
 C_SCALE_ROLL, C_SCALE_PITCH, C_SCALE_YAW, C_ROTOR_C, C_ROTOR_D, C_ROTOR_K, C_ROTOR_AZIMUTH,
 C_W2_MIN, C_W2_MAX, C_PERIOD, C_MAX_STEP, C_ROBUST, C_DELAY, C_MOTOR_TAU, C_HEADING_LEAD
 ) = range(len(CONSTANT_NAMES))
#: ``counters``: steps held, inputs in the history, the history's next row, whether
#: ``observer[1]`` holds a previous odometry.
N_HELD, N_STORED, N_NEXT, N_OBSERVED = 0, 1, 2, 3
COUNTERS_SIZE = 4
