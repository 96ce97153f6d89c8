# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""One case of a campaign: draw sample ``i``, build its scenario, fly it, measure the outcome.

The draws of sample ``i`` come from ``numpy.random.SeedSequence(seed).spawn(n)[i]`` (the same
child for every ``n > i``), so a sample's values depend on the seed and its id only: not on the
number of samples, the workers or the order in which the cases run. Every controller flies the
same drawn cases.
"""
from __future__ import annotations

import copy
import math
import os

import numpy as np

from anfitsmc_ros.campaign.columns import (OUTCOME_COLUMNS, PHASE_METRICS, SETTLE_S,
                                           phase_column)
from anfitsmc_ros.campaign.spec import Campaign, is_controller_path, parse_path, set_path
from anfitsmc_ros.core.batch import run_closed_loop
from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.core.controllers import default_gains_path, load_gains
from anfitsmc_ros.core.metrics import compute_metrics
from anfitsmc_ros.core.scenario import Scenario, scenario_from_dict
from anfitsmc_ros.core.vehicle import default_vehicle_path, load_vehicle


def sample_seed(seed: int, sample_id: int) -> np.random.SeedSequence:
    """Return the seed of one sample: the ``sample_id``-th child of ``SeedSequence(seed)``.

    ``SeedSequence(seed).spawn(n)[i]`` is ``SeedSequence(seed, spawn_key=(i,))``; built
    directly, a sample needs no list of the others.
    """
    if sample_id < 0:
        raise ValueError(f'sample ids start at 0, got {sample_id}')
    return np.random.SeedSequence(seed, spawn_key=(int(sample_id),))


def draw_sample(campaign: Campaign, sample_id: int) -> dict:
    """Draw the varied quantities of one sample, in file order: ``{name: value}``."""
    rng = np.random.default_rng(sample_seed(campaign.seed, sample_id))
    return {quantity.name: quantity.draw(rng) for quantity in campaign.vary}


def sample_mapping(campaign: Campaign, sample_id: int) -> tuple[dict, dict]:
    """Return the scenario mapping of one sample (not validated) and its draws.

    The mapping is the campaign's base scenario with each drawn value set where its quantity
    says: what a scenario file of this case holds (``fly --campaign FILE --replay ID``). The
    values drawn for the controller's gains go in through :func:`sample_gains`.
    """
    draws = draw_sample(campaign, sample_id)
    data = copy.deepcopy(campaign.base)
    for quantity in campaign.vary:
        for text in quantity.at:
            path = parse_path(text)
            if not is_controller_path(path):
                set_path(data, path, draws[quantity.name])
    return data, draws


def draws_into_gains(campaign: Campaign) -> bool:
    """Whether any quantity of the campaign sets a gain (an ``at`` path ``controller.``)."""
    return any(is_controller_path(parse_path(text)) for q in campaign.vary for text in q.at)


def sample_gains(campaign: Campaign, draws: dict, gains: dict) -> dict:
    """Return ``gains`` with the drawn values at the ``controller.`` paths (a copy if any)."""
    if not draws_into_gains(campaign):
        return gains
    out = copy.deepcopy(gains)
    for quantity in campaign.vary:
        for text in quantity.at:
            path = parse_path(text)
            if is_controller_path(path):
                set_path(out, path[1:], draws[quantity.name])
    return out


def sample_scenario(campaign: Campaign, sample_id: int) -> tuple[Scenario, dict]:
    """Return the scenario of one sample and its draws.

    Raises
    ------
    ConfigError
        If the drawn values together make the scenario invalid (each alone was checked at
        load), naming the campaign file and the sample.
    """
    data, draws = sample_mapping(campaign, sample_id)
    try:
        scenario = scenario_from_dict(data, f'{campaign.scenario_path} (sample {sample_id})')
    except ConfigError as err:
        raise ConfigError(campaign.source, f'sample {sample_id}', f'the draws {draws} give an '
                          f'invalid scenario: {err.key}: {err.problem}') from err
    return scenario, draws


def table_columns(campaign: Campaign) -> list[str]:
    """Return the table's columns: ids, varied quantities, outcomes, per-phase metrics."""
    columns = list(OUTCOME_COLUMNS[:2]) + [q.name for q in campaign.vary]
    columns += OUTCOME_COLUMNS[2:]
    for index in range(len(campaign.phases)):
        columns += [phase_column(index, suffix) for suffix, _, _ in PHASE_METRICS]
    return columns


#: (loader name, path, its mtime and size) -> what the loader returned: a worker flies thousands
#: of cases from the same two files, and parsing YAML would cost more than a flight.
_LOADED: dict = {}


def _load_once(loader, path: str | None, default_path) -> object:
    """``loader(path)``, parsed again only when the file (``default_path`` for None) changed."""
    key = (loader.__name__, path)
    try:
        status = os.stat(default_path if path is None else path)
        stamp = (status.st_mtime_ns, status.st_size)
    except OSError:     # let the loader raise its own, named error
        return loader(path)
    cached = _LOADED.get(key)
    if cached is None or cached[0] != stamp:
        cached = (stamp, loader(path))
        _LOADED[key] = cached
    return cached[1]


def fly_case(campaign: Campaign, controller: str, sample_id: int,
             gains: dict | None = None) -> dict:
    """Fly one sample with one controller through the batch simulator; the table row.

    ``gains`` (the controller node's nested parameters, as :func:`load_gains` returns them)
    replaces the campaign's gains file: the tuner flies its candidates this way. Either way the
    draws at ``controller.`` paths go into them (:func:`sample_gains`).

    Returns
    -------
    dict
        ``{column: value}`` in :func:`table_columns` order: the draws, whether the flight
        diverged (and when), the success rule's verdict and the per-phase metrics.
    """
    scenario, draws = sample_scenario(campaign, sample_id)
    vehicle = _load_once(load_vehicle, campaign.vehicle_path, default_vehicle_path())
    if gains is None:   # validated and never changed by the flight, but a copy all the same
        gains = copy.deepcopy(_load_once(load_gains, campaign.gains_path, default_gains_path()))
    gains = sample_gains(campaign, draws, gains)
    log, diverged = run_closed_loop(scenario, controller, vehicle, gains)
    error_m = log.position_error_m()
    end_time_s = float(log.stamp_s[-1]) if len(log) else 0.0
    from_s = campaign.success.start_s(scenario)
    after = error_m[log.stamp_s >= from_s]
    max_after_m = float(np.max(after)) if after.size else math.nan
    # The same metrics as a phase, over [from_s, end]: RMSE and torque chattering after onset.
    after_metrics = compute_metrics(log, [(from_s, max(end_time_s, from_s))])[0] \
        if len(log) else {'rmse_position_m': math.nan, 'chattering_per_s': [math.nan] * 4}
    settled = error_m[log.stamp_s >= from_s + SETTLE_S]
    declared = np.flatnonzero(log.fault_decision[:, 0] != 0) if len(log) else np.empty(0)
    row: dict = {'controller': controller, 'sample': int(sample_id), **draws}
    row.update(
        success=bool(not diverged and max_after_m < campaign.success.position_error_below_m),
        diverged=bool(diverged),
        diverged_at_s=end_time_s if diverged else math.nan,
        end_time_s=end_time_s,
        success_from_s=float(from_s),
        max_position_error_after_from_m=max_after_m,
        rmse_position_after_from_m=float(after_metrics['rmse_position_m']),
        chattering_torque_after_from_nm_per_s=float(sum(after_metrics['chattering_per_s'][1:])),
        rmse_position_m=float(np.sqrt(np.mean(error_m ** 2))) if len(log) else math.nan,
        rmse_position_settled_m=float(np.sqrt(np.mean(settled ** 2))) if settled.size
        else math.nan,
        fault_declared_at_s=float(log.stamp_s[declared[0]]) if declared.size else math.nan,
        fault_declared_motor=int(log.fault_motor[declared[0], 0]) if declared.size else 0,
    )
    for index, phase in enumerate(compute_metrics(log, campaign.phases)):
        for suffix, key, channel in PHASE_METRICS:
            value = phase[key] if channel is None else phase[key][channel]
            row[phase_column(index, suffix)] = float(value)
    return row
