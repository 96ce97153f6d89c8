# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Shared fixtures: a private ROS_DOMAIN_ID per test and the environment for child processes."""
from __future__ import annotations

import fcntl
import os
import sys
from pathlib import Path

import pytest

from anfitsmc_ros.flight.processes import use_dds_profile

REPO = Path(__file__).resolve().parents[1]
_LOCK_DIR = Path(os.environ.get('TMPDIR', '/tmp')) / 'anfitsmc_ros_domain_locks'
_held_locks: list = []

# The nodes the tests start and the test processes' own nodes find each other and deliver a
# flight's last samples with fly's Fast DDS timing (docs/NODES.md#middleware): this process's
# participants are the ones a child started later must hear re-announce.
use_dds_profile(os.environ)


def pytest_sessionstart(session) -> None:
    """Compile every kernel not in the cache before any test runs (core.warm.compile_ahead).

    The child processes the tests start then load the cache instead of each compiling for
    seconds on a fresh clone, inside timeouts meant for the flight. Under pytest-xdist only the
    controlling process does it, before it starts the workers (its own hook runs last), so
    the workers never compile into the cache at the same time.
    """
    if hasattr(session.config, 'workerinput'):
        return
    from anfitsmc_ros.core.warm import compile_ahead
    compile_ahead(log=lambda line: print(f'test session: {line}', file=sys.stderr, flush=True))


def _claim_domain_id() -> int:
    """Claim a ROS_DOMAIN_ID no other test process on this machine holds (flock per id)."""
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    start = (os.getpid() * 7) % 200
    for offset in range(200):
        domain = 10 + (start + offset) % 200    # 10..209: stays clear of 0, the default
        handle = open(_LOCK_DIR / f'{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _held_locks.append(handle)
        return domain
    raise RuntimeError('no free ROS_DOMAIN_ID in 10..209')


@pytest.fixture
def ros_domain_id() -> int:
    """Reserve a ROS_DOMAIN_ID private to this test (released when the test process ends)."""
    return _claim_domain_id()


@pytest.fixture
def ros_env(ros_domain_id: int) -> dict[str, str]:
    """Environment for child processes: own domain, localhost-only discovery, unbuffered output."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(ros_domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(REPO), env.get('PYTHONPATH', '')]))
    return env


@pytest.fixture
def closing():
    """Register links (``close``) and simulated vehicles (``stop``) to end after the test."""
    things: list = []
    yield things.append
    for thing in reversed(things):
        (thing.close if hasattr(thing, 'close') else thing.stop)()
