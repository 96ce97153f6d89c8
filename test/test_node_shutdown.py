# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""A stop rclpy reports as an invalid context is a clean stop; other errors still raise."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# In a process of its own: run_node initialises and shuts down rclpy's default context.
PROBE = r"""
import json, sys
import rclpy
from rclpy.executors import SingleThreadedExecutor
from anfitsmc_ros.nodes import run_node

class Made:
    def destroy_node(self):
        pass

def stopped_under_us(_node):
    # What a SIGINT landing in a finalizer leaves: the context shut down, the executor's
    # next wait raising RCLError (a RuntimeError) instead of KeyboardInterrupt.
    node = rclpy.create_node('probe')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    rclpy.shutdown()
    executor.spin_once(timeout_sec=0.01)
    return 7

def a_fault(_node):
    raise RuntimeError('a fault of the node')

codes = {'stopped': run_node('probe', Made, stopped_under_us, ['probe'])}
try:
    run_node('probe', Made, a_fault, ['probe'])
    codes['fault'] = 'returned'
except RuntimeError as err:
    codes['fault'] = str(err)
print(json.dumps(codes))
"""


def test_an_invalid_context_after_the_stop_exits_0_and_a_fault_still_raises(ros_env):
    run = subprocess.run([sys.executable, '-c', PROBE], env=ros_env, cwd=REPO,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    codes = json.loads(run.stdout.splitlines()[-1])
    assert codes == {'stopped': 0, 'fault': 'a fault of the node'}
