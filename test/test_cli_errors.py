# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Every command line ends one way: one line naming the problem and the documented exit code.

The inputs are those a bad-input sweep found ending in a traceback, a busy loop or a silent
acceptance; each runs the real command in a child process.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from anfitsmc_ros.core.config import parameter_text
from anfitsmc_ros.core.entry import EXIT_BAD_INPUT, EXIT_FAILED, exit_code_of
from anfitsmc_ros.nodes.params import parse_value

REPO = Path(__file__).resolve().parents[1]


def run(module: str, *args: str, env: dict | None = None, cwd: Path | None = None,
        timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ if env is None else env)
    env['PYTHONPATH'] = str(REPO)
    return subprocess.run([sys.executable, '-m', module, *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def assert_one_line(result: subprocess.CompletedProcess, code: int, *named: str) -> str:
    assert result.returncode == code, result.stdout + result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    last = result.stderr.strip().splitlines()[-1]
    for text in named:
        assert text in last, last
    return last


@pytest.mark.parametrize('name', ['*a', '#x', 'a: b', '-x', 'true', '123', '[a, b]', "it's",
                                  'tab\there', 'ünï', '{x}', '"q"', '~', 'null'])
def test_parameter_text_reads_back_as_the_same_string(name):
    # rcl reads a -p value as YAML, and so does the nodes' preflight: a path stays that path.
    assert parse_value(parameter_text(name)) == name
    assert parse_value(parameter_text([name, 'b'])) == [name, 'b']


def test_the_wrapper_sorts_failures_into_bad_input_and_failed_runs():
    assert exit_code_of(FileNotFoundError(2, 'No such file or directory', 'x.yaml'))[0] == \
        EXIT_BAD_INPUT
    assert exit_code_of(OSError(28, 'No space left on device', 'bag.mcap'))[0] == EXIT_FAILED
    assert exit_code_of(OSError('Timed out trying to connect'))[0] == EXIT_FAILED
    assert exit_code_of(MemoryError())[0] == EXIT_FAILED
    assert exit_code_of(ValueError('x: bad'))[0] == EXIT_BAD_INPUT
    with pytest.raises(AttributeError):     # a bug keeps its traceback
        exit_code_of(AttributeError('no such attribute'))


# A child that leaves one reference cycle with a finalizer as the last thing it does, then ends
# the way its argument says: the finalizer runs only if the interpreter's last garbage
# collection does (made last, so that no collection during the imports takes it earlier).
_CYCLE_CHILD = """
import sys
from anfitsmc_ros.core.entry import run_command
from anfitsmc_ros.nodes import run_node
class Finalized:
    def __del__(self):
        print('finalized at exit', flush=True)
def leave_a_cycle():
    item = Finalized()
    item.self = item
def refused():
    leave_a_cycle()
    raise ValueError('probe: refused')
how = sys.argv[1]
if how == 'plain':
    leave_a_cycle()
elif how == 'command':
    sys.exit(run_command('probe', leave_a_cycle))
else:
    sys.exit(run_node('probe', refused, None, ['probe'], bad_parameter=(ValueError,)))
"""


@pytest.mark.parametrize('how', ['command', 'node'])
def test_commands_and_nodes_skip_the_last_garbage_collection(ros_env, how):
    def child(mode: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, '-c', _CYCLE_CHILD, mode], env=ros_env,
                              capture_output=True, text=True, timeout=120)
    plain = child('plain')
    assert plain.returncode == 0 and 'finalized at exit' in plain.stdout, plain
    ended = child(how)
    assert ended.returncode == (0 if how == 'command' else 2), ended.stdout + ended.stderr
    assert 'finalized at exit' not in ended.stdout, ended.stdout


def test_sim_positions_must_name_a_npz_file(tmp_path):
    scenario = str(REPO / 'config' / 'scenarios' / 'hover.yaml')
    for target, problem in ((f'{tmp_path}/', 'is a folder'), (str(tmp_path), 'is a folder'),
                            (str(tmp_path / 'x.txt'), 'must end in .npz'),
                            ('/proc/nope/x.npz', "no folder '/proc/nope'")):
        result = run('anfitsmc_ros.sim', '--scenario', scenario, '--json', '--positions',
                     target, cwd=tmp_path)
        assert_one_line(result, 2, '--positions', problem)
    assert list(tmp_path.iterdir()) == []       # numpy would have written .npz, x.txt.npz


def test_campaign_report_of_a_binary_table_is_named(tmp_path):
    assert_one_line(run('anfitsmc_ros.campaign.report', '--table', sys.executable,
                        '--output', str(tmp_path / 'r')),
                    2, sys.executable, 'not a CSV text table')


def test_report_output_that_cannot_be_written_is_named(tmp_path):
    (tmp_path / 'file').write_text('x')
    assert_one_line(run('anfitsmc_ros.campaign.report', '--table', str(tmp_path / 'none.csv')),
                    2, 'none.csv')
    assert_one_line(run('anfitsmc_ros.report', str(tmp_path), '--output',
                        str(tmp_path / 'file' / 'x')), 2)


def test_a_campaign_too_large_to_hold_is_refused_before_it_starts(tmp_path):
    started = time.monotonic()
    result = run('anfitsmc_ros.campaign', '--campaign',
                 str(REPO / 'config' / 'campaigns' / 'smoke.yaml'), '--samples',
                 '1000000000000', '--output', str(tmp_path / 'out'), '--workers', '0')
    assert_one_line(result, 2, '--samples 1000000000000', '20000')
    assert not (tmp_path / 'out').exists()
    print(f'refused in {time.monotonic() - started:.1f} s')


def test_run_cases_streams_the_case_list(monkeypatch):
    # The cases reach the flying loop as a generator: nothing lists them all up front.
    from anfitsmc_ros.campaign import runner
    seen = {}

    def fake_fly_cases(campaign, cases, client, advance, total=None):
        seen['cases'], seen['total'] = cases, total
        return []
    monkeypatch.setattr(runner, 'fly_cases', fake_fly_cases)

    class Big:
        samples = 20_000
    runner.run_cases(Big(), ['pid', 'tsmc'], workers=0)
    assert not hasattr(seen['cases'], '__len__') and seen['total'] == 40_000
    assert next(iter(seen['cases'])) == ('pid', 0, None)


def test_tune_with_an_unreachable_scheduler_fails_in_one_line(tmp_path):
    env = dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT='2s')
    result = run('anfitsmc_ros.campaign.tune', '--scheduler', 'tcp://127.0.0.1:1',
                 '--controller', 'pid', '--train-samples', '1', '--heldout-samples', '1',
                 '--popsize', '2', '--generations', '1', '--output', str(tmp_path / 'o'),
                 env=env)
    assert_one_line(result, 1, 'tune: error: ', 'tcp://127.0.0.1:1')


@pytest.mark.parametrize('args, named', [
    (['--duration', 'nan'], '--duration'), (['--duration', '-1'], '--duration'),
    (['--lockstep', '--resend-s', '0'], '--resend-s'),
    (['--lockstep', '--resend-s', '-1'], '--resend-s'),
    (['--lockstep', '--resend-s', 'nan'], '--resend-s'),
    (['--lockstep', '--resend-s', 'inf'], '--resend-s'),
])
def test_vehicle_sim_refuses_durations_that_mean_nothing(args, named):
    result = run('anfitsmc_ros.mavlink.vehicle_sim', '--connection', 'udpin:127.0.0.1:0',
                 *args, timeout=60)
    assert_one_line(result, 2, named)


@pytest.mark.parametrize('override, named', [
    ('queue_depth:=0', 'queue_depth'), ('flush_period_s:=0.0', 'flush_period_s'),
    ('flush_period_s:=.nan', 'flush_period_s'), ('drain_timeout_s:=-1.0', 'drain_timeout_s'),
    ('flush_chunk_bytes:=1', 'flush_chunk_bytes'), ('fsync:=maybe', 'fsync'),
    ('flight.scenario:=true', 'flight.scenario'),
])
def test_recorder_parameters_are_checked_like_the_other_nodes(ros_env, tmp_path, override,
                                                              named):
    result = subprocess.run(
        [sys.executable, '-m', 'anfitsmc_ros.nodes.recorder', '--ros-args', '--params-file',
         str(REPO / 'config' / 'recorder.yaml'), '-p', f'output_dir:={tmp_path / "bag"}',
         '-p', override], env=ros_env, capture_output=True, text=True, timeout=120)
    line = assert_one_line(result, 2, 'recorder: invalid parameter: ', named)
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not (tmp_path / 'bag').exists(), line


@pytest.mark.parametrize('name', ['*a', '#x', 'a: b', '-x', 'true'])
def test_the_recorder_takes_output_names_that_are_not_ros_parameter_text(ros_env, tmp_path,
                                                                         name):
    # As fly starts it (flight.commands.node_command): the name reaches the recorder intact.
    from anfitsmc_ros.flight.commands import node_command
    argv = node_command('recorder', ['recorder.yaml'], {'output_dir': str(tmp_path / name)},
                        extra=['-p', 'topics:=["odom:nav_msgs/msg/Odometry"]'])
    process = subprocess.Popen(argv, env=ros_env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    try:
        lines = []
        for line in process.stdout:
            lines.append(line)
            if 'topics into' in line:       # the bag is open
                break
        assert process.poll() is None, ''.join(lines)
        process.send_signal(signal.SIGINT)
        output = ''.join(lines) + process.communicate(timeout=60)[0]
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, output
    assert (tmp_path / name / 'metadata.yaml').is_file(), output
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
