# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""fly as a user runs it: a child killed mid-flight, Ctrl-C, a bad scenario file."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from anfitsmc_ros.bag import read_flight_log
from anfitsmc_ros.flight.commands import node_command
from node_harness import REPO
from test_lockstep import short_paper_scenario


def _children(pid: int) -> dict[int, str]:
    """{pid: command line} of the processes whose parent is ``pid``."""
    out = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
            cmdline = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
        except OSError:
            continue
        # Field 4 (after the parenthesised name, which may hold spaces) is the parent pid.
        if int(stat.rsplit(')', 1)[1].split()[1]) == pid:
            out[int(entry.name)] = cmdline
    return out


def _start_fly(ros_env, ros_domain_id, tmp_path, duration_s):
    scenario_file = short_paper_scenario(tmp_path / 'scenario.yaml', duration_s)
    out = tmp_path / 'flights'
    process = subprocess.Popen(
        [sys.executable, '-m', 'anfitsmc_ros.fly', '--scenario', str(scenario_file),
         '--domain-id', str(ros_domain_id), '--output', str(out), '--no-report'],
        env=ros_env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return process, out


def _wait_until_flying(out: Path, process: subprocess.Popen) -> None:
    """Wait until the flight is under way: plant_sim has reported its progress.

    plant_sim starts only once the recorder matched the controller (fly), and prints its
    first ``progress`` event after some flown steps, so the bag then holds a flight.
    """
    log = out / 'anfitsmc' / 'logs' / 'plant_sim.log'
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and process.poll() is None:
        if log.exists() and '"event": "progress"' in log.read_text():
            return
        time.sleep(0.1)
    pytest.fail('the flight did not start')


def test_fly_names_the_child_killed_mid_flight(ros_env, ros_domain_id, tmp_path):
    process, out = _start_fly(ros_env, ros_domain_id, tmp_path, 20.0)
    try:
        _wait_until_flying(out, process)
        victims = [pid for pid, cmd in _children(process.pid).items()
                   if 'anfitsmc_ros.nodes.controller' in cmd]
        assert len(victims) == 1, _children(process.pid)
        os.kill(victims[0], signal.SIGKILL)
        stdout, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 1, stdout + stderr
    assert "child 'controller'" in stderr and 'exit code -9' in stderr and 'SIGKILL' in stderr
    # Every other child was stopped and waited for: none is left, and the bag is complete.
    assert _children(process.pid) == {}
    assert len(read_flight_log(out / 'anfitsmc' / 'bag')) > 0


def test_interrupt_stops_every_node_and_leaves_a_valid_bag(ros_env, ros_domain_id, tmp_path):
    process, out = _start_fly(ros_env, ros_domain_id, tmp_path, 20.0)
    try:
        _wait_until_flying(out, process)
        children = _children(process.pid)
        assert len(children) == 4, children
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, stdout + stderr
    assert 'interrupted' in stderr
    for pid in children:
        assert not Path(f'/proc/{pid}').exists() or \
            Path(f'/proc/{pid}/stat').read_text().split()[2] == 'Z'
    log = read_flight_log(out / 'anfitsmc' / 'bag')
    assert 0 < len(log) < 5001
    assert (out / 'anfitsmc' / 'bag' / 'metadata.yaml').exists()


def test_bad_scenario_file_is_named(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: x\nduration_s: -1\n')
    run = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.fly', '--scenario', str(bad),
                          '--output', str(tmp_path / 'out')],
                         cwd=REPO, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert str(bad) in run.stderr


_DIVERGING = """\
name: diverge
description: Hover with a roll push (1000 rad/s^2) no law can hold; the tilt passes 90 deg at once.
duration_s: 1.0
physics_dt_s: 0.001
control_rate_hz: 250.0
model: paper
initial_state:
  position_m: [0.0, 0.0, 2.0]
reference:
  type: hover
  position_m: [0.0, 0.0, 2.0]
  yaw_rad: 0.0
disturbances:
  - {start_s: 0.0, axes: [roll], kind: constant, amplitude: 1000.0}
phases: [[0.0, 1.0]]
"""


def test_a_diverged_flight_is_written_out_then_exits_3_naming_the_controller(
        ros_env, ros_domain_id, tmp_path):
    from anfitsmc_ros.core.batch import run_closed_loop
    from anfitsmc_ros.core.scenario import load_scenario
    scenario_file = tmp_path / 'diverge.yaml'
    scenario_file.write_text(_DIVERGING)
    _, batch_diverged = run_closed_loop(load_scenario(scenario_file), 'pid')
    assert batch_diverged          # the scenario does what it is for, without ROS too
    out = tmp_path / 'flights'
    run = subprocess.run(
        [sys.executable, '-m', 'anfitsmc_ros.fly', '--scenario', str(scenario_file),
         '--controller', 'pid', '--domain-id', str(ros_domain_id), '--output', str(out)],
        env=ros_env, cwd=REPO, capture_output=True, text=True, timeout=180)
    assert run.returncode == 3, run.stdout + run.stderr
    assert 'fly: the flight with pid diverged' in run.stderr
    assert 'DIVERGED' in run.stdout
    # Everything was still written: the bag, metrics.json and the report.
    assert json.loads((out / 'pid' / 'metrics.json').read_text())['pid']['diverged'] is True
    assert len(read_flight_log(out / 'pid' / 'bag')) > 0
    assert (out / 'report').is_dir() and any((out / 'report').iterdir())


def test_fly_help_lists_the_exit_codes():
    run = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.fly', '--help'],
                         cwd=REPO, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0
    assert '3 a flight diverged' in ' '.join(run.stdout.split())
    assert '4 with --mavlink, the bridge gave up' in ' '.join(run.stdout.split())


def test_node_commands_qualify_overrides_with_the_node_name():
    argv = node_command('controller', ['vehicle.yaml'], {'controller_type': 'pid',
                                                         'control_rate_hz': 250.0,
                                                         'lockstep': False})
    assert argv[:4] == [sys.executable, '-m', 'anfitsmc_ros.nodes.controller', '--ros-args']
    assert argv[4] == '--params-file' and argv[5].endswith('vehicle.yaml')
    # Strings double-quoted, so rcl reads them back as strings whatever they spell.
    assert argv[6:] == ['-p', 'controller:controller_type:="pid"',
                        '-p', 'controller:control_rate_hz:=250.0',
                        '-p', 'controller:lockstep:=false']


_STUBBORN = """
import signal, sys, time
ignored = [getattr(signal, name) for name in sys.argv[1:]]
for sig in ignored:
    signal.signal(sig, signal.SIG_IGN)
print('ready', flush=True)
time.sleep(60)
"""


@pytest.mark.parametrize('ignored, expected', [
    ([], -signal.SIGINT),                          # stops on SIGINT
    (['SIGINT'], -signal.SIGTERM),                 # needs SIGTERM
    (['SIGINT', 'SIGTERM'], -signal.SIGKILL),      # needs SIGKILL
])
def test_children_are_stopped_with_sigint_then_sigterm_then_sigkill(tmp_path, ignored, expected):
    from anfitsmc_ros.flight.processes import ChildSpec, ProcessGroup
    lines = []
    group = ProcessGroup(tmp_path / 'logs')
    child = group.start(ChildSpec('stubborn', [sys.executable, '-c', _STUBBORN, *ignored],
                                  dict(os.environ), on_line=lines.append))
    deadline = time.monotonic() + 30
    while 'ready' not in lines and time.monotonic() < deadline:
        time.sleep(0.02)
    problems = group.stop(timeouts_s=(0.5, 0.5))
    assert child.process.returncode == expected
    # A child that needed SIGKILL did not stop cleanly, and that is reported by name.
    assert [p.child.spec.name for p in problems] == (['stubborn'] if expected == -signal.SIGKILL
                                                     else [])


@pytest.mark.parametrize('argv, message', [
    (['--bridge-mode', 'rates'], 'only apply with --mavlink'),
    (['--autopilot', 'ardupilot'], 'only apply with --mavlink'),
    (['--vehicle-params', 'config/vehicle_sim.yaml'], 'only apply with --mavlink'),
    (['--router', 'mavproxy'], 'only apply with --mavlink'),
    (['--mavlink', '--router', 'mavrouter'], "invalid choice: 'mavrouter'"),
    (['--mavlink', '--vehicle-params', 'no/such.yaml'], 'no/such.yaml: no such file'),
    (['--mavlink', '--bridge-mode', 'actuator', '--autopilot', 'ardupilot'],
     'ArduPilot has no SET_ACTUATOR_CONTROL_TARGET'),
    (['--mavlink', '--bridge-mode', 'thrust'], "invalid choice: 'thrust'"),
])
def test_mavlink_options_are_refused_where_they_cannot_apply(argv, message, capsys):
    from anfitsmc_ros.fly import parse_args
    with pytest.raises(SystemExit) as exit_info:
        parse_args(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_mavlink_options_reach_the_flight():
    from anfitsmc_ros.fly import parse_args
    args = parse_args(['--mavlink', '--bridge-mode', 'actuator', '--autopilot', 'px4'])
    assert (args.bridge_mode, args.autopilot) == ('actuator', 'px4')
    assert parse_args(['--mavlink', '--router', 'mavproxy']).router == 'mavproxy'
    args = parse_args(['--mavlink', '--autopilot', 'ardupilot'])
    assert (args.bridge_mode, args.autopilot) == ('attitude', 'ardupilot')


@pytest.mark.parametrize('option', ['--timeout', '--max-error-m'])
@pytest.mark.parametrize('value', ['-1', '0', 'nan', 'inf', '-inf', 'ten'])
def test_numeric_options_refuse_non_positive_and_non_finite_values(option, value, capsys):
    from anfitsmc_ros.fly import parse_args
    with pytest.raises(SystemExit) as exit_info:
        parse_args([f'{option}={value}'])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert f'argument {option}: ' in err and repr(value) in err


def test_numeric_options_take_positive_finite_values():
    from anfitsmc_ros.fly import parse_args
    args = parse_args(['--timeout', '2.5', '--max-error-m', '0.3'])
    assert (args.timeout, args.max_error_m) == (2.5, 0.3)
    assert parse_args([]).max_error_m == 2.0


_HOVER_PUSH = """\
name: hover_push
description: A short hover with a push on x from 0.2 s (what the error bound is measured after).
duration_s: 0.6
physics_dt_s: 0.001
control_rate_hz: 250.0
model: paper
initial_state:
  position_m: [0.0, 0.0, 2.0]
reference:
  type: hover
  position_m: [0.0, 0.0, 2.0]
  yaw_rad: 0.0
disturbances:
  - {start_s: 0.2, axes: [x], kind: constant, amplitude: 0.5}
phases: [[0.0, 0.2], [0.2, 0.6]]
"""


def _fly(tmp_path, ros_env, ros_domain_id, *options, timeout_s=180):
    scenario_file = tmp_path / 'hover_push.yaml'
    scenario_file.write_text(_HOVER_PUSH)
    return subprocess.run(
        [sys.executable, '-m', 'anfitsmc_ros.fly', '--scenario', str(scenario_file),
         '--domain-id', str(ros_domain_id), '--quiet', *options],
        env=ros_env, cwd=REPO, capture_output=True, text=True, timeout=timeout_s)


def test_output_folder_that_is_not_flys_is_refused_unless_overwrite(
        ros_env, ros_domain_id, tmp_path):
    out = tmp_path / 'mine'
    out.mkdir()
    (out / 'notes.txt').write_text('mine')
    run = _fly(tmp_path, ros_env, ros_domain_id, '--output', str(out), '--no-report')
    assert run.returncode == 2, run.stdout + run.stderr
    assert f'--output {out}: the folder holds files and is not an earlier output' in run.stderr
    assert sorted(p.name for p in out.iterdir()) == ['notes.txt']    # nothing touched
    run = _fly(tmp_path, ros_env, ros_domain_id, '--output', str(out), '--no-report',
               '--overwrite')
    assert run.returncode == 0, run.stdout + run.stderr
    assert (out / 'notes.txt').read_text() == 'mine'
    assert len(read_flight_log(out / 'anfitsmc' / 'bag')) > 0


@pytest.mark.parametrize('kind', ['file', 'unwritable'])
def test_output_that_cannot_be_written_is_a_clear_error(kind, tmp_path):
    if kind == 'file':
        out = tmp_path / 'a_file'
        out.write_text('x')
        expected = f'--output {out}: is a file, not a folder'
    else:
        out = Path('/sys/anfitsmc_flights')     # sysfs: nobody, root included, creates here
        expected = f'--output {out}: cannot write there'
    run = subprocess.run([sys.executable, '-m', 'anfitsmc_ros.fly', '--output', str(out)],
                         cwd=REPO, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stdout + run.stderr
    assert f'fly: error: {expected}' in run.stderr and 'Traceback' not in run.stderr


def test_an_earlier_output_is_replaced_whole_per_controller(ros_env, ros_domain_id, tmp_path):
    # What an earlier `fly --controller all` left.
    out = tmp_path / 'flights'
    for controller in ('anfitsmc', 'tsmc'):
        (out / controller / 'bag').mkdir(parents=True)
        (out / controller / 'bag' / 'stale_0.mcap').write_text('old')
        (out / controller / 'logs').mkdir()
        (out / controller / 'logs' / 'old_node.log').write_text('old')
        (out / controller / 'metrics.json').write_text('{}')
    (out / 'report').mkdir()
    (out / 'report' / 'comparison.md').write_text('old comparison')
    (out / 'flight.json').write_text('{"written_by": "anfitsmc_ros.fly"}')
    run = _fly(tmp_path, ros_env, ros_domain_id, '--output', str(out), '--no-report')
    assert run.returncode == 0, run.stdout + run.stderr
    assert not (out / '.anfitsmc.new').exists() and not (out / '.anfitsmc.old').exists()
    # The controller flown now: a new folder, nothing of the old one left in it.
    assert not (out / 'anfitsmc' / 'bag' / 'stale_0.mcap').exists()
    assert not (out / 'anfitsmc' / 'logs' / 'old_node.log').exists()
    assert len(read_flight_log(out / 'anfitsmc' / 'bag')) > 0
    # No stale comparison mixed with the new flight; the other flight is left as it was.
    assert not (out / 'report').exists()
    assert (out / 'tsmc' / 'bag' / 'stale_0.mcap').exists()
    marker = json.loads((out / 'flight.json').read_text())
    assert marker['written_by'] == 'anfitsmc_ros.fly' and marker['controllers'] == ['anfitsmc']
    assert marker['flights']['anfitsmc']['error_bound']['exceeded'] is False


def test_a_folder_with_flys_layout_but_no_marker_is_not_taken_for_flys(
        ros_env, ros_domain_id, tmp_path):
    out = tmp_path / 'flights'
    (out / 'pid' / 'bag').mkdir(parents=True)
    (out / 'pid' / 'bag' / 'mine.mcap').write_text("not fly's")
    run = _fly(tmp_path, ros_env, ros_domain_id, '--output', str(out), '--controller', 'pid')
    assert run.returncode == 2, run.stdout + run.stderr
    assert 'is not an earlier output of fly (no flight.json)' in run.stderr
    assert (out / 'pid' / 'bag' / 'mine.mcap').read_text() == "not fly's"


def test_a_rerun_that_fails_keeps_the_earlier_flight_whole(ros_env, ros_domain_id, tmp_path):
    out = tmp_path / 'flights'
    first = _fly(tmp_path, ros_env, ros_domain_id, '--output', str(out), '--no-report',
                 timeout_s=600)
    assert first.returncode == 0, first.stdout + first.stderr
    earlier = len(read_flight_log(out / 'anfitsmc' / 'bag'))
    # The re-run gives up after a second of wall time, long before its flight ends.
    slow = tmp_path / 'slow.yaml'
    slow.write_text(_HOVER_PUSH.replace('duration_s: 0.6', 'duration_s: 600.0')
                    .replace('[0.2, 0.6]', '[0.2, 600.0]'))
    run = subprocess.run(
        [sys.executable, '-m', 'anfitsmc_ros.fly', '--scenario', str(slow), '--domain-id',
         str(ros_domain_id), '--quiet', '--output', str(out), '--timeout', '1',
         '--no-report'], env=ros_env, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert run.returncode == 1, run.stdout + run.stderr
    assert f'the earlier flight in {out / "anfitsmc"} is kept' in run.stderr
    assert len(read_flight_log(out / 'anfitsmc' / 'bag')) == earlier
    assert (out / '.anfitsmc.new' / 'logs').is_dir()     # the failed flight's files, named


def test_a_flight_that_diverges_at_its_first_step_exits_3(ros_env, ros_domain_id, tmp_path):
    scenario_file = tmp_path / 'far.yaml'
    # 100 m from its reference at t = 0: past the 50 m divergence bound, inside the envelope
    # every input is checked against (a reference too far away is refused before any flight).
    scenario_file.write_text(_HOVER_PUSH.replace(
        'initial_state:\n  position_m: [0.0, 0.0, 2.0]\n',
        'initial_state:\n  position_m: [100.0, 0.0, 2.0]\n'))
    out = tmp_path / 'flights'
    run = subprocess.run(
        [sys.executable, '-m', 'anfitsmc_ros.fly', '--scenario', str(scenario_file),
         '--domain-id', str(ros_domain_id), '--quiet', '--output', str(out)],
        env=ros_env, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert run.returncode == 3, run.stdout + run.stderr
    assert 'Traceback' not in run.stderr and 'BagError' not in run.stderr
    assert 'fly: the flight with anfitsmc diverged' in run.stderr
    assert 'DIVERGED at t = 0.000 s' in run.stdout
    assert json.loads((out / 'anfitsmc' / 'metrics.json').read_text())['anfitsmc']['diverged']


def test_a_flight_past_the_error_bound_is_written_out_then_exits_3(
        ros_env, ros_domain_id, tmp_path):
    out = tmp_path / 'flights'
    run = _fly(tmp_path, ros_env, ros_domain_id, '--output', str(out), '--max-error-m', '1e-6')
    assert run.returncode == 3, run.stdout + run.stderr
    assert 'fly: the flight with anfitsmc passed the error bound: ' in run.stderr
    assert '(bound 1e-06 m from 0.2 s, --max-error-m)' in run.stderr
    entry = json.loads((out / 'anfitsmc' / 'metrics.json').read_text())['anfitsmc']
    assert entry['diverged'] is False
    bound = json.loads((out / 'flight.json').read_text())['flights']['anfitsmc']['error_bound']
    assert bound['exceeded'] is True and bound['from_s'] == 0.2 and bound['at_s'] >= 0.2
    assert len(read_flight_log(out / 'anfitsmc' / 'bag')) > 0
    assert (out / 'report').is_dir() and any((out / 'report').iterdir())


def _wait_for_line(lines: list[str], text: str, process: subprocess.Popen) -> None:
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        if any(text in line for line in lines):
            return
        if process.poll() is not None:
            break
        time.sleep(0.05)
    pytest.fail(f'fly never said {text!r}; it said: {lines}')


def test_triple_ctrl_c_says_which_nodes_were_killed(ros_env, ros_domain_id, tmp_path):
    import threading
    process, out = _start_fly(ros_env, ros_domain_id, tmp_path, 20.0)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(process.stderr.readline, '')),
                              daemon=True)
    try:
        _wait_until_flying(out, process)
        children = _children(process.pid)
        pids = {name: pid for pid, cmd in children.items()
                for name in ('plant_sim', 'controller', 'reference', 'recorder')
                if f'anfitsmc_ros.nodes.{name} ' in cmd}
        assert len(pids) == 4, children
        # A node that cannot react to SIGINT or SIGTERM: stopped (SIGSTOP) until killed.
        os.kill(pids['reference'], signal.SIGSTOP)
        reader.start()
        process.send_signal(signal.SIGINT)
        _wait_for_line(lines, 'fly: stopping the nodes', process)
        # The stop reaches the frozen reference after plant_sim and controller are gone.
        deadline = time.monotonic() + 60
        while (time.monotonic() < deadline
               and any(pid in _children(process.pid) for pid in
                       (pids['plant_sim'], pids['controller']))):
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        _wait_for_line(lines, 'fly: hurrying: reference', process)
        process.send_signal(signal.SIGINT)
        process.wait(timeout=60)
        reader.join(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
    stderr = ''.join(lines)
    assert process.returncode == 130, stderr
    assert 'every node was stopped' not in stderr
    verdict = next(line for line in lines if 'fly: interrupted;' in line)
    assert 'killed with SIGKILL: recorder, reference' in verdict, verdict
    assert 'stopped: controller, plant_sim' in verdict, verdict
    assert 'bag --reindex' in verdict
    for pid in pids.values():       # nothing left running, whatever fly said
        assert not Path(f'/proc/{pid}').exists() or \
            Path(f'/proc/{pid}/stat').read_text().split()[2] == 'Z'
