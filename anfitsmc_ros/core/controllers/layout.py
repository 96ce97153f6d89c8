# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The records a controller kernel reads and mutates: constants, counters, per-channel states.

Each is a numpy structured dtype, so compiled code reads ``constants.mass_kg`` or
``states[i].k_hat`` at a fixed offset, and Python reads the same bytes by name. A law's own
per-channel gain record is declared by the law (:mod:`registry`).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from anfitsmc_ros.core.controllers.command_filter import COEFFICIENT_COLUMNS, STATE_COLUMNS
from anfitsmc_ros.core.controllers.fault import FAULT
from anfitsmc_ros.core.types import STATE_RECORD

#: Rows of a controller's ``observer`` array (the odometry prediction's bias observer): the bias
#: estimate; the previous odometry's body rates and world velocity; the believed motor lag's
#: output at the end of the last interval (4 of 6).
OBSERVER_ROWS = 3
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
#: What one update computes per channel (x, y, z, roll, pitch, yaw; scratch) and the law's
#: ``advance`` integrates: the error, its channel's rate, the surface, the law's own value
#: (ANFITSMC: tanh(s/b)) and whether anti-windup holds the channel's integral.
CHANNEL_SIGNALS = np.dtype([
    *((name, np.float64) for name in ('error', 'rate', 'surface', 'aux')),
    ('frozen', np.bool_)], align=True)


#: The fields of :class:`ControllerMemory` that persist from one update to the next (the rest
#: is scratch, overwritten by every update).
KEPT_FIELDS = ('gains', 'constants', 'filter_coefficients', 'states', 'filters', 'counters',
               'history', 'observer', 'fault')


class ControllerMemory(NamedTuple):
    """Everything a controller's kernel reads and mutates, its own arrays (``kernel_args()``).

    The kernel mutates ``states``, ``filters``, ``counters``, ``history``, ``observer`` and
    ``fault`` in place and overwrites the scratch (``stage``, ``channels``, ``predicted``,
    ``fault_scratch``) every update.
    """

    gains: np.ndarray                   # (6,) the law's gain record (registry.Law.dtype)
    constants: np.ndarray               # (1,) CONSTANTS
    filter_coefficients: np.ndarray     # (2, 9) command_filter.COEFFICIENT_COLUMNS
    states: np.ndarray                  # (6,) CHANNEL_STATES
    filters: np.ndarray                 # (2, 4) roll, pitch: command_filter.STATE_COLUMNS
    counters: np.ndarray                # (1,) COUNTERS
    history: np.ndarray                 # (rows, 4): a ring of the last inputs sent
    observer: np.ndarray                # (OBSERVER_ROWS, 6): the bias observer
    stage: np.ndarray                   # (1,) ATTITUDE_STAGE, scratch
    channels: np.ndarray                # (6,) CHANNEL_SIGNALS, scratch
    predicted: np.ndarray               # (1,) types.STATE_RECORD: the state flown, scratch
    fault: np.ndarray                   # (1,) fault.FAULT: the rotor fault observer
    fault_scratch: np.ndarray           # (1,) fault.FAULT: its next state, scratch

    @classmethod
    def zeros(cls, gains: np.dtype, history_rows: int) -> ControllerMemory:
        """Return a memory of zeros for a law's gain record ``gains``."""
        return cls(np.zeros(6, gains), np.zeros(1, CONSTANTS),
                   np.zeros((2, len(COEFFICIENT_COLUMNS))), np.zeros(6, CHANNEL_STATES),
                   np.zeros((2, len(STATE_COLUMNS))), np.zeros(1, COUNTERS),
                   np.zeros((history_rows, 4)), np.zeros((OBSERVER_ROWS, 6)),
                   np.zeros(1, ATTITUDE_STAGE), np.zeros(6, CHANNEL_SIGNALS),
                   np.zeros(1, STATE_RECORD), np.zeros(1, FAULT), np.zeros(1, FAULT))
