# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The outcome columns of the campaign table (docs/CAMPAIGNS.md#the-table).

One row per (controller, sample): ``controller, sample``, then one column per varied quantity
(named in the campaign file, unit as suffix), then :data:`OUTCOME_COLUMNS` after the first two,
then :data:`PHASE_METRICS` for each phase of the base scenario (``phase0_rmse_position_m``, ...).
"""
from __future__ import annotations

#: The table's fixed columns; the varied quantities come between ``sample`` and ``success``.
OUTCOME_COLUMNS = (
    'controller',                       # a registered law: anfitsmc, tsmc, ftsmc, pid, se3
    'sample',                           # the sample id, 0 .. samples - 1
    'success',                          # the campaign's success rule held
    'diverged',                         # the batch simulator stopped the flight
    'diverged_at_s',                    # last control step logged by a diverged flight, else NaN
    'end_time_s',                       # last control step logged
    'success_from_s',                   # the rule's start in this sample (first onset, say)
    'max_position_error_after_from_m',  # max |p_d - p| from success_from_s on (NaN: no step)
    'rmse_position_after_from_m',       # position RMSE from success_from_s on (NaN: no step)
    # Total variation per second of U2 + U3 + U4 from success_from_s on (NaN: under 2 steps).
    'chattering_torque_after_from_nm_per_s',
    'rmse_position_m',                  # over the whole flight
    # Position RMSE from SETTLE_S after success_from_s on (NaN: no step): a complete rotor
    # loss is judged once the re-allocation has had the time to settle.
    'rmse_position_settled_m',
    # The rotor fault observer's first decision other than nominal (NaN: none, or off), and
    # the motor it named then (1..4, 0: none): isolation time and false alarms.
    'fault_declared_at_s',
    'fault_declared_motor',
)
#: Time after success_from_s at which ``rmse_position_settled_m`` starts (s).
SETTLE_S = 2.0
#: Per phase: (column suffix, key of core.metrics.compute_metrics, channel of a 4-vector).
PHASE_METRICS = (
    ('rmse_position_m', 'rmse_position_m', None),
    ('max_position_error_m', 'max_position_error_m', None),
    ('rmse_attitude_rad', 'rmse_attitude_rad', None),
    ('saturation_share', 'saturation_share', None),
    ('chattering_thrust_n_per_s', 'chattering_per_s', 0),
    ('chattering_roll_nm_per_s', 'chattering_per_s', 1),
    ('chattering_pitch_nm_per_s', 'chattering_per_s', 2),
    ('chattering_yaw_nm_per_s', 'chattering_per_s', 3),
)
PHASE_PREFIX = 'phase'


def phase_column(index: int, suffix: str) -> str:
    """Return the column name of one phase metric: ``phase_column(1, 'rmse_position_m')``."""
    return f'{PHASE_PREFIX}{index}_{suffix}'
