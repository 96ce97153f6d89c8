# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``fly --campaign FILE --replay ID``: one campaign sample flown through ROS equals its row.

The campaign is the smoke campaign (2.5 s of the rigid body: a drawn push, motor loss, mass
scale and start) with its own vehicle file (the mass the controller believes) and gains file
(the attitude command filter of every law), so every part of a case has to reach the nodes.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from anfitsmc_ros.campaign import fly_case, load_campaign
from anfitsmc_ros.campaign.columns import PHASE_METRICS, phase_column
from anfitsmc_ros.core.scenario import load_scenario
from node_harness import CONFIG, REPO

#: A sample of the smoke campaign that PID flies without diverging (checked below).
SAMPLE = 4
CONTROLLER = 'pid'


def _campaign(folder: Path, vehicle: bool = True, gains: bool = True) -> Path:
    """Write the smoke campaign with its own vehicle and gains files into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    data = yaml.safe_load((CONFIG / 'campaigns' / 'smoke.yaml').read_text())
    data['scenario'] = str(CONFIG / 'scenarios' / 'motor_loss.yaml')
    if vehicle:
        text = (CONFIG / 'vehicle.yaml').read_text()
        assert 'mass_kg: 2.0' in text
        (folder / 'believed_vehicle.yaml').write_text(text.replace('mass_kg: 2.0',
                                                                   'mass_kg: 2.2'))
        data['vehicle'] = 'believed_vehicle.yaml'
    if gains:
        text = (CONFIG / 'controller.yaml').read_text()
        assert 'filter_natural_frequency_radps: 40.0' in text
        (folder / 'gains.yaml').write_text(text.replace('filter_natural_frequency_radps: 40.0',
                                                        'filter_natural_frequency_radps: 30.0'))
        data['gains'] = 'gains.yaml'
    path = folder / 'campaign.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _fly(*options: str, env: dict | None = None, timeout_s: float = 180):
    return subprocess.run([sys.executable, '-m', 'anfitsmc_ros.fly', *options], env=env,
                          cwd=REPO, capture_output=True, text=True, timeout=timeout_s)


def test_a_replayed_sample_flown_through_ros_equals_its_campaign_row(
        ros_env, ros_domain_id, tmp_path):
    campaign_file = _campaign(tmp_path / 'campaign')
    campaign = load_campaign(campaign_file)
    row = fly_case(campaign, CONTROLLER, SAMPLE)
    assert not row['diverged'] and row['max_position_error_after_from_m'] < 2.0
    # Each file changes the case: a flight that missed one would not match the row.
    for vehicle, gains in ((False, True), (True, False)):
        other = load_campaign(_campaign(tmp_path / f'v{vehicle:d}g{gains:d}', vehicle, gains))
        assert fly_case(other, CONTROLLER, SAMPLE)['phase1_rmse_position_m'] != \
            row['phase1_rmse_position_m']

    out = tmp_path / 'flights'
    run = _fly('--campaign', str(campaign_file), '--replay', str(SAMPLE), '--controller',
               CONTROLLER, '--domain-id', str(ros_domain_id), '--output', str(out),
               '--no-report', '--quiet', env=ros_env)
    assert run.returncode == 0, run.stdout + run.stderr
    assert f'sample {SAMPLE} of campaign {campaign.name!r} (seed {campaign.seed})' in run.stdout
    assert '0 late commands' in run.stdout

    phases = json.loads((out / CONTROLLER / 'metrics.json').read_text())[CONTROLLER]['phases']
    assert len(phases) == len(campaign.phases) == 2
    for index, phase in enumerate(phases):
        assert (phase['start_s'], phase['end_s']) == campaign.phases[index]
        for suffix, key, channel in PHASE_METRICS:
            got = phase[key] if channel is None else phase[key][channel]
            want = row[phase_column(index, suffix)]
            # Lockstep through ROS is the batch simulator bit for bit (test_lockstep.py), so
            # the RMSE agrees far within 1e-9 m: exactly.
            assert got == want, (phase_column(index, suffix), got, want)

    # The case is in the output: the scenario with the draws, the vehicle, the gains.
    replay = out / 'replay'
    assert sorted(p.name for p in replay.iterdir()) == ['controller.yaml', 'scenario.yaml',
                                                        'vehicle.yaml']
    scenario = load_scenario(replay / 'scenario.yaml')
    assert scenario.name == f'smoke_sample_{SAMPLE}'
    assert scenario.plant_vehicle_scale == {'mass_kg': row['mass_scale']}
    assert scenario.motor_faults[0].motor == row['failed_motor']
    marker = json.loads((out / 'flight.json').read_text())
    assert marker['campaign']['sample'] == SAMPLE and marker['campaign']['seed'] == 7
    assert marker['scenario_file'] == str((replay / 'scenario.yaml').resolve())


@pytest.mark.parametrize('argv, message', [
    (['--campaign', 'config/campaigns/smoke.yaml'], '--campaign needs --replay ID'),
    (['--replay', '1'], '--replay needs --campaign FILE'),
    (['--seed', '3'], '--seed and --samples only apply with --campaign'),
    (['--campaign', 'config/campaigns/smoke.yaml', '--replay', '1', '--scenario', 'hover'],
     '--campaign and --scenario exclude each other'),
    (['--campaign', 'config/campaigns/smoke.yaml', '--replay', '1', '--mavlink'],
     '--campaign cannot fly --mavlink'),
    (['--campaign', 'config/campaigns/smoke.yaml', '--replay', '-1'], '--replay -1: must be'),
    (['--campaign', 'no/such.yaml', '--replay', '1'], '--campaign no/such.yaml: no such file'),
])
def test_replay_options_that_do_not_name_one_sample_are_refused(argv, message, capsys):
    from anfitsmc_ros.fly import parse_args
    with pytest.raises(SystemExit) as exit_info:
        parse_args(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_an_id_out_of_range_or_a_bad_campaign_exits_2_naming_it(tmp_path, capsys):
    from anfitsmc_ros.fly import main
    smoke = str(CONFIG / 'campaigns' / 'smoke.yaml')
    out = tmp_path / 'flights'
    assert main(['--campaign', smoke, '--replay', '6', '--output', str(out)]) == 2
    assert "--replay 6: campaign 'smoke'" in capsys.readouterr().err and not out.exists()
    bad = _campaign(tmp_path / 'bad', vehicle=False, gains=False)
    bad.write_text(bad.read_text().replace('distribution: uniform', 'distribution: uniformly', 1))
    assert main(['--campaign', str(bad), '--replay', '0', '--output', str(out)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and 'vary[0].distribution' in err and not out.exists()


def test_the_written_case_is_the_campaigns_sample(tmp_path):
    """The files read back as exactly what the batch simulator flies for that sample."""
    from anfitsmc_ros.campaign.outcome import sample_scenario
    from anfitsmc_ros.campaign.replay import replay_case, write_case
    from anfitsmc_ros.core.controllers import load_gains
    from anfitsmc_ros.core.vehicle import load_vehicle
    campaign_file = _campaign(tmp_path / 'campaign')
    case = replay_case(campaign_file, 7, seed=3, samples=8)
    files = write_case(case, tmp_path / 'replay')
    campaign = load_campaign(campaign_file)
    assert campaign.seed != 3 and case.campaign.seed == 3
    expected, draws = sample_scenario(case.campaign, 7)
    assert case.draws == draws
    written = load_scenario(files.scenario_file)
    for field in ('initial_state', 'motor_faults', 'plant_vehicle_scale', 'phases', 'reference'):
        assert repr(getattr(written, field)) == repr(getattr(expected, field)), field
    assert written.disturbances.at(2.0) == expected.disturbances.at(2.0)
    assert load_vehicle(files.vehicle_file) == load_vehicle(campaign.vehicle_path)
    assert load_gains(files.gains_file) == load_gains(campaign.gains_path)
    # A campaign without vehicle and gains files flies config/'s: no files are written then.
    plain = write_case(replay_case(CONFIG / 'campaigns' / 'smoke.yaml', 0), tmp_path / 'plain')
    assert (plain.vehicle_file, plain.gains_file) == (None, None)


def test_a_gains_file_is_checked_before_any_node_and_not_mixed_with_a_replay(tmp_path, capsys):
    from anfitsmc_ros.fly import main
    out = tmp_path / 'flights'
    smoke = str(CONFIG / 'campaigns' / 'smoke.yaml')
    shipped = str(CONFIG / 'controller.yaml')
    assert main(['--campaign', smoke, '--replay', '0', '--gains', shipped,
                 '--output', str(out)]) == 2
    assert '--gains flies a simulated --scenario' in capsys.readouterr().err
    bad = tmp_path / 'bad.yaml'
    text = (CONFIG / 'controller.yaml').read_text()
    assert 'filter_damping: 0.9' in text
    bad.write_text(text.replace('filter_damping: 0.9', 'filter_damping: -0.9'))
    assert main(['--scenario', 'hover', '--gains', str(bad), '--output', str(out)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and 'allocation.filter_damping' in err and not out.exists()
