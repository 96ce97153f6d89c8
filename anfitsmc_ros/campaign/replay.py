# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""One campaign sample as the files a flight takes: ``fly --campaign FILE --replay ID``.

:func:`write_case` writes the drawn scenario and, where needed, the vehicle and gains param
files, reads each back and compares it with what the batch simulator flies, so a lockstep
flight of the files equals the campaign's row (docs/CAMPAIGNS.md).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import yaml

from anfitsmc_ros.campaign.outcome import (draws_into_gains, sample_gains, sample_mapping,
                                           sample_scenario)
from anfitsmc_ros.campaign.spec import Campaign, load_campaign
from anfitsmc_ros.core.config import load_yaml
from anfitsmc_ros.core.controllers import load_gains
from anfitsmc_ros.core.vehicle import VehicleParams, load_vehicle

#: The files of a written case, in its folder.
SCENARIO_FILE, VEHICLE_FILE, GAINS_FILE = 'scenario.yaml', 'vehicle.yaml', 'controller.yaml'


@dataclass(frozen=True)
class ReplayCase:
    """A drawn sample: the campaign (seed and samples as flown), the id, the case's parts."""

    campaign: Campaign
    sample_id: int
    draws: dict
    scenario_data: dict                 # the scenario mapping, as its file will hold it
    vehicle: VehicleParams | None       # the campaign's vehicle file, None: config/vehicle.yaml
    gains: dict | None                  # the campaign's gains file with the draws at
    #                                     controller. paths; None: config/controller.yaml


@dataclass(frozen=True)
class ReplayFiles:
    """The files of a written case (``None``: the node's param file from config/)."""

    scenario_file: Path
    vehicle_file: Path | None
    gains_file: Path | None


def replay_case(campaign_file: str | Path, sample_id: int, seed: int | None = None,
                samples: int | None = None) -> ReplayCase:
    """Draw sample ``sample_id`` of a campaign file, as the campaign command line would.

    ``seed`` and ``samples`` replace the file's (``--seed``, ``--samples``); the id must be
    one of the run's, ``0 .. samples - 1``.

    Raises
    ------
    ValueError
        For an id out of range (naming ``--replay``); ConfigError (a ValueError) naming the
        file and the key for a bad campaign, scenario, vehicle or gains file, or draws that
        together give an invalid scenario.
    """
    campaign = load_campaign(campaign_file)
    changes = {k: v for k, v in (('seed', seed), ('samples', samples)) if v is not None}
    campaign = dataclasses.replace(campaign, **changes)
    if not 0 <= sample_id < campaign.samples:
        raise ValueError(f'--replay {sample_id}: campaign {campaign.name!r} ({campaign_file}) '
                         f'has samples 0..{campaign.samples - 1} (--samples N for a longer run)')
    sample_scenario(campaign, sample_id)       # the drawn case is valid, or the error is named
    data, draws = sample_mapping(campaign, sample_id)
    # Named after the case, so the bag's flight description and the report say which it is.
    base = f'base scenario {data["name"]}' + (f': {data["description"]}'
                                              if data.get('description') else '')
    data['name'] = f'{campaign.name}_sample_{sample_id}'
    data['description'] = (f'Sample {sample_id} of campaign {campaign.name}, seed '
                           f'{campaign.seed} ({base})')
    vehicle = None if campaign.vehicle_path is None else load_vehicle(campaign.vehicle_path)
    gains = None if campaign.gains_path is None else load_gains(campaign.gains_path)
    if draws_into_gains(campaign):
        # Draws that go into the gains: the case has its own gains file.
        gains = sample_gains(campaign, draws, load_gains(campaign.gains_path))
    return ReplayCase(campaign=campaign, sample_id=sample_id, draws=draws, scenario_data=data,
                      vehicle=vehicle, gains=gains)


def write_case(case: ReplayCase, folder: Path) -> ReplayFiles:
    """Write the case's scenario (and vehicle and gains files, if any) into ``folder``.

    Raises
    ------
    ValueError
        If a file read back differs from what the batch simulator flies, naming the file and
        the value (the case would not be the campaign's).
    """
    folder.mkdir(parents=True, exist_ok=True)
    campaign = case.campaign
    header = [f'Sample {case.sample_id} of campaign {campaign.name} ({campaign.source}), '
              f'seed {campaign.seed}; drawn:'] + [f'  {k}: {v!r}' for k, v in case.draws.items()]
    scenario_file = _write(folder / SCENARIO_FILE, header, case.scenario_data)
    _check_read_back(scenario_file, load_yaml(scenario_file), case.scenario_data)
    vehicle_file = gains_file = None
    if case.vehicle is not None:
        # Keyed /** as config/vehicle.yaml: the controller and plant_sim both read it.
        vehicle_file = _write(folder / VEHICLE_FILE,
                              [*header, f'The vehicle of {campaign.vehicle_path}'],
                              {'/**': {'ros__parameters': {'vehicle':
                                                           case.vehicle.to_mapping()}}})
        _check_read_back(vehicle_file, {'vehicle': load_vehicle(vehicle_file).to_mapping()},
                         {'vehicle': case.vehicle.to_mapping()})
    if case.gains is not None:
        source = campaign.gains_path or 'config/controller.yaml'
        gains_file = _write(folder / GAINS_FILE,
                            [*header, f'The gains of {source} with the draws'],
                            {'/**/controller': {'ros__parameters': case.gains}})
        _check_read_back(gains_file, load_gains(gains_file), case.gains)
    return ReplayFiles(scenario_file, vehicle_file, gains_file)


class _NoAliases(yaml.SafeDumper):
    """A dumper that writes every value out (the project's loader bounds aliases)."""

    def ignore_aliases(self, data) -> bool:  # noqa: D102 (PyYAML's hook)
        return True


def _write(path: Path, header: list[str], data: dict) -> Path:
    # repr-exact floats: PyYAML writes each with the shortest text that reads back the same.
    text = yaml.dump(data, Dumper=_NoAliases, sort_keys=False, default_flow_style=None,
                     allow_unicode=True)
    comment = ''.join(f'# {line}\n' for line in header)
    path.write_text(comment + text, encoding='utf-8')
    return path


def _check_read_back(path: Path, got, want, key: str = '') -> None:
    """Raise ValueError naming the first value of ``want`` that ``got`` does not hold exactly."""
    if isinstance(want, dict) and isinstance(got, dict) and got.keys() == want.keys():
        for name in want:
            _check_read_back(path, got[name], want[name], f'{key}.{name}' if key else name)
    elif (isinstance(want, (list, tuple)) and isinstance(got, (list, tuple))
          and len(got) == len(want)):
        for index, (item_got, item_want) in enumerate(zip(got, want)):
            _check_read_back(path, item_got, item_want, f'{key}[{index}]')
    elif type(got) is not type(want) or got != want:
        raise ValueError(f'{path}: {key or "the file"} reads back as {got!r}, not {want!r}: '
                         'this case cannot be flown through ROS exactly')
