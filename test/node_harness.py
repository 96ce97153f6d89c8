# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Helpers for the node tests: node processes started as a user would, and an rclpy test node.

The test node lives in the pytest process on the test's private ROS_DOMAIN_ID (its own rclpy
Context), so every message crosses real DDS between real processes.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import rclpy
from rclpy.executors import SingleThreadedExecutor

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'
PERIOD_NS = 4_000_000


def node_argv(module: str, param_files: list[str], *params: str) -> list[str]:
    """``python -m anfitsmc_ros.nodes.<module> --ros-args --params-file config/... -p ...``."""
    argv = [sys.executable, '-m', f'anfitsmc_ros.nodes.{module}', '--ros-args']
    for name in param_files:
        argv += ['--params-file', str(CONFIG / name)]
    for param in params:
        argv += ['-p', param]
    return argv


def start(argv: list[str], env: dict[str, str], log_path: Path) -> subprocess.Popen:
    """Start a node; stdout + stderr into ``log_path``."""
    log = log_path.open('w')
    process = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT,
                               stdin=subprocess.DEVNULL, cwd=REPO)
    log.close()
    return process


def stop(process: subprocess.Popen, timeout_s: float = 10.0) -> int:
    """SIGINT, then SIGKILL if it does not end; the exit status."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            return process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
    return process.wait()


class RosPeer:
    """An rclpy node in the test process, on ``domain_id``, with a private context."""

    def __init__(self, domain_id: int, name: str = 'test_harness'):
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float = 20.0) -> bool:
        """Spin until ``predicate()`` is true; False if ``timeout_s`` passes first."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def spin_for(self, duration_s: float) -> None:
        """Spin for ``duration_s`` (to let messages that may come arrive)."""
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
