# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Monte Carlo campaigns over the batch simulator (ROS-free: imports the core only).

``python -m anfitsmc_ros.campaign --campaign FILE ...`` (docs/CAMPAIGNS.md). The parts:
``spec`` (campaign files, distributions), ``outcome`` (one case: draw, fly, measure),
``summary`` (success rate, Wilson interval, percentiles), ``runner`` (in-process or Dask),
``cli`` (the command line), ``replay`` (one sample as the files ``fly --replay`` flies).
"""
from anfitsmc_ros.campaign.outcome import (draw_sample, fly_case, sample_mapping,
                                           sample_scenario, sample_seed, table_columns)
from anfitsmc_ros.campaign.runner import fly_cases, run_cases, write_table
from anfitsmc_ros.campaign.spec import Campaign, Quantity, SuccessRule, load_campaign
from anfitsmc_ros.campaign.summary import summarize, wilson_interval

__all__ = ['Campaign', 'Quantity', 'SuccessRule', 'draw_sample', 'fly_case', 'fly_cases',
           'load_campaign', 'run_cases', 'sample_mapping', 'sample_scenario', 'sample_seed',
           'summarize', 'table_columns', 'wilson_interval', 'write_table']
