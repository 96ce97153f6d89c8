# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Fuzzing every command line's options and the files they read (Hypothesis).

Each example runs the real command in a child process, in a fresh folder, on options drawn from
its own option names with odd values and on a file of one kind (scenario, vehicle, gains,
campaign, bag metadata) mutated at one key or replaced by junk bytes. It must end within the
child's timeout, print no traceback, exit with a code the command documents, and write nothing
in the folder but under the output it was given. Few examples per command keep the whole test
short; each failure Hypothesis finds is shrunk to one small input.
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from anfitsmc_ros.core.config import flatten, unflatten

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'
#: Longest a child may take (s): a refused input ends in seconds, a flight that is valid
#: after all stops on its own --timeout or --duration first.
CHILD_TIMEOUT_S = 120
#: Documented exit codes (core.entry; fly adds 3 for a diverged flight, 4 for the bridge).
EXIT_CODES = {0, 1, 2}

ODD_NUMBERS = st.sampled_from(['0', '-1', 'nan', 'inf', '-inf', '1e308', '1e-320', '3',
                               '1000000000000', '0.5', '-0.0'])
ODD_TEXT = st.sampled_from(['', '-', '--', '/', '.', '..', '*a', '#x', 'a: b', 'true', '[a, b]',
                            '\u00e9', 'x' * 300, '/proc/nope/x', '/dev/null', 'tcp://127.0.0.1:1'])
ODD_VALUES = st.one_of(ODD_NUMBERS, ODD_TEXT)
ODD_YAML_VALUES = st.one_of(
    st.sampled_from([None, True, 0, -1, 1e308, float('nan'), float('inf'), '', 'x', [], {},
                     [1.0], [float('nan')] * 3, {'a': 1}, -1e300, 10 ** 20]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8))

#: The file kinds: a shipped example of each, the section holding its values.
FILE_KINDS = {
    'scenario': CONFIG / 'scenarios' / 'hover.yaml',
    'vehicle': CONFIG / 'vehicle.yaml',
    'gains': CONFIG / 'controller.yaml',
    'campaign': CONFIG / 'campaigns' / 'smoke.yaml',
    'metadata': None,       # a bag's metadata.yaml, built in the example's folder
}


@st.composite
def mutated_file(draw, kind: str) -> bytes:
    """Draw a file of ``kind``: the shipped one with one key changed or removed, or junk."""
    how = draw(st.sampled_from(['value', 'drop', 'bytes']))
    if how == 'bytes':
        return draw(st.one_of(st.binary(max_size=64),
                              st.sampled_from([b'', b'\xff\xfe', b'{unclosed: [', b'- a\n'])))
    if kind == 'metadata':
        data = {'rosbag2_bagfile_information': {
            'version': 9, 'storage_identifier': 'mcap', 'relative_file_paths': ['x.mcap'],
            'topics_with_message_count': [{'topic_metadata': {'name': '/odom'},
                                           'message_count': 1}],
            'custom_data': {'anfitsmc_ros.lost_messages': '{}'}}}
    else:
        data = yaml.safe_load(FILE_KINDS[kind].read_text(encoding='utf-8'))
    flat = flatten(data)
    key = draw(st.sampled_from(sorted(flat)))
    if how == 'drop':
        del flat[key]
    else:
        flat[key] = draw(ODD_YAML_VALUES)
    return yaml.safe_dump(unflatten(flat), allow_unicode=True).encode('utf-8')


def _options(names: list[str]) -> st.SearchStrategy[list[str]]:
    pair = st.tuples(st.sampled_from(names), ODD_VALUES).map(list)
    return st.lists(pair, max_size=3).map(lambda pairs: [t for p in pairs for t in p])


#: Per command: (module, fixed arguments, fuzzed option names, file kind and its option).
#: ``{file}`` is the fuzzed file, ``{out}`` the output named on the command line.
COMMANDS = {
    'sim': ('anfitsmc_ros.sim', ['--scenario', '{file}', '--json', '--positions', '{out}.npz'],
            ['--controller', '--vehicle', '--gains', '--autopilot', '--bridge-mode'],
            'scenario'),
    'sim-vehicle': ('anfitsmc_ros.sim', ['--scenario', str(CONFIG / 'scenarios' / 'hover.yaml'),
                                         '--vehicle', '{file}'], ['--controller'], 'vehicle'),
    'sim-gains': ('anfitsmc_ros.sim', ['--scenario', str(CONFIG / 'scenarios' / 'hover.yaml'),
                                       '--gains', '{file}'], ['--controller'], 'gains'),
    'report': ('anfitsmc_ros.report', ['{bag}', '--output', '{out}'], ['--output'], 'metadata'),
    'bag': ('anfitsmc_ros.bag', ['{bag}'], ['--reindex'], 'metadata'),
    'campaign': ('anfitsmc_ros.campaign', ['--campaign', '{file}', '--output', '{out}',
                                           '--workers', '0', '--quiet', '--no-report'],
                 ['--samples', '--seed', '--replay', '--controller', '--scheduler'],
                 'campaign'),
    'campaign.report': ('anfitsmc_ros.campaign.report', ['--table', '{file}', '--output',
                                                         '{out}'], ['--quiet'], 'campaign'),
    'campaign.tune': ('anfitsmc_ros.campaign.tune', ['--train', '{file}', '--output', '{out}',
                                                     '--workers', '0', '--generations', '1',
                                                     '--popsize', '2'],
                      ['--train-samples', '--heldout-samples', '--seed', '--gains'],
                      'campaign'),
    'vehicle_sim': ('anfitsmc_ros.mavlink.vehicle_sim', ['--params-file', '{file}',
                                                         '--connection', 'udpin:127.0.0.1:0',
                                                         '--duration', '1'],
                    ['--duration', '--resend-s', '--scenario', '--profile', '--lockstep'],
                    'vehicle'),
    'fly': ('anfitsmc_ros.fly', ['--scenario', '{file}', '--output', '{out}', '--timeout', '30',
                                 '--no-report', '--quiet'],
            ['--controller', '--gains', '--max-error-m', '--replay', '--rt-priority',
             '--domain-id', '--timeout'], 'scenario'),
}


#: Inputs the bad-input sweep found ending in a traceback: always tried, before the drawn ones.
SWEEP_FOUND = {
    'bag': ([], b'{unclosed: ['),                          # junk metadata.yaml: YAMLError
    'campaign.report': ([], b'\x7fELF\x02\x01\x01\x00\xd0\xff'),  # a binary as the table
    'report': ([], b'\xff\xfe not text'),                  # a metadata.yaml that is not UTF-8
}


def _files_under(folder: Path) -> set[Path]:
    return {p for p in folder.rglob('*')}


def run_example(command: str, options: list[str], content: bytes, env: dict) -> None:
    module, fixed, _, kind = COMMANDS[command]
    with tempfile.TemporaryDirectory(prefix='anfitsmc_fuzz_') as folder:
        folder = Path(folder)
        given_file = folder / f'input_{kind}.yaml'
        given_file.write_bytes(content)
        bag = folder / 'bag'
        bag.mkdir()
        (bag / 'metadata.yaml').write_bytes(content)
        (bag / 'x.mcap').write_bytes(b'\x89MCAP0\r\n')
        out = folder / 'out'
        before = _files_under(folder)
        argv = [a.replace('{file}', str(given_file)).replace('{out}', str(out))
                .replace('{bag}', str(bag)) for a in fixed] + options
        result = subprocess.run([sys.executable, '-m', module, *argv], cwd=folder, env=env,
                                capture_output=True, text=True, timeout=CHILD_TIMEOUT_S,
                                errors='replace')
        codes = EXIT_CODES | ({3, 4} if command == 'fly' else set())
        shown = f'{command} {argv}\n{result.stderr[-3000:]}'
        assert 'Traceback' not in result.stderr, shown
        assert result.returncode in codes, shown
        if result.returncode:
            assert result.stderr.strip(), shown      # a failure always says why
        # Written: only under the named output (or the .npz named), and a bag's own repair.
        named = [folder / value for option, value in zip(options, options[1:])
                 if option == '--output']
        allowed = (out, Path(f'{out}.npz'), bag, *named)
        stray = [p for p in _files_under(folder) - before
                 if not any(p == a or a in p.parents for a in allowed)]
        assert not stray, f'{shown}\nwritten outside the output: {stray}'


def _strategy(command: str):
    _, _, names, kind = COMMANDS[command]
    return st.tuples(_options(names), mutated_file(kind))


@pytest.mark.parametrize('command', sorted(COMMANDS))
def test_no_command_line_ends_in_a_traceback(command, ros_env):
    env = dict(ros_env, MPLBACKEND='Agg', DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT='2s')

    def check(drawn) -> None:
        options, content = drawn
        run_example(command, options, content, env)

    test = given(_strategy(command))(check)
    if command in SWEEP_FOUND:
        test = example(SWEEP_FOUND[command])(test)
    settings(max_examples=2, deadline=None, derandomize=True, database=None,
             suppress_health_check=[HealthCheck.too_slow])(test)()
