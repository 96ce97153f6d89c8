# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The controller answers its parameter services before its kernels are in, and commands after.

Its kernels load on a thread (``nodes.kernels.KernelLoad``); here the load is held on an event,
so what the node does meanwhile is seen whatever the machine's speed: the parameter services
answer, no odometry is taken (so nothing is commanded) and /diagnostics says why; once the load
is let go the odometry subscription follows. A load that fails ends the node with status 1,
named on the log and /diagnostics.
"""
from __future__ import annotations

import signal
import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.srv import ListParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message

import anfitsmc_ros.nodes.controller as controller_module
import anfitsmc_ros.nodes.kernels as kernels_module
from anfitsmc_ros.nodes import messages, run_node
from anfitsmc_ros.nodes.controller import ControllerNode
from node_harness import CONFIG
from test_nodes_controller import _knots

FILES = ('vehicle.yaml', 'controller.yaml', 'fly.yaml')


@pytest.fixture(autouse=True)
def _private_domain(monkeypatch, ros_domain_id):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(ros_domain_id))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def _argv() -> list[str]:
    argv = ['controller', '--ros-args']
    for name in FILES:
        argv += ['--params-file', str(CONFIG / name)]
    return argv + ['-p', 'internals_subscribers:=0']


class _Captured:
    """Stands in for the diagnostics publisher: keeps what the node publishes."""

    def __init__(self) -> None:
        self.sent: list = []

    def publish(self, msg) -> None:
        self.sent.append(msg)


def _status(node: ControllerNode):
    captured = _Captured()
    node._diagnostics_pub = captured
    node._publish_diagnostics()
    return captured.sent[-1].status[0]


def _reference_bytes() -> bytes:
    times_ns, samples = _knots()
    return serialize_message(messages.knots_to_trajectory_msg(times_ns, samples))


def _spin_until(executor, condition, timeout_s: float = 20.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=0.05)
    return condition()


def test_parameters_answer_while_the_kernels_load_and_odometry_waits_for_them(monkeypatch):
    release = threading.Event()
    loads = []

    def held_load(parts, log, laws=None):
        loads.append((tuple(parts), tuple(laws)))
        assert release.wait(60.0), 'the test never let the load go'
    monkeypatch.setattr(kernels_module, 'compile_kernels', held_load)
    seen = {}

    def run(node: ControllerNode) -> int:
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        client_node = rclpy.create_node('kernel_load_probe', context=node.context)
        executor.add_node(client_node)
        try:
            client = client_node.create_client(ListParameters, '/controller/list_parameters')
            assert _spin_until(executor, lambda: client.service_is_ready())
            future = client.call_async(ListParameters.Request())
            assert _spin_until(executor, future.done)
            seen['names'] = list(future.result().result.names)
            seen['loaded_when_answered'] = node.kernels.done
            node._on_reference(_reference_bytes())
            executor.spin_once(timeout_sec=0.2)
            seen['odometry_before'] = node._odom_sub is not None
            seen['status_before'] = _status(node)
            release.set()
            assert node.kernels.wait(30.0)
            seen['odometry_after'] = _spin_until(executor, lambda: node._odom_sub is not None)
            seen['status_after'] = _status(node)
        finally:
            release.set()
            executor.remove_node(client_node)
            client_node.destroy_node()
        return 0

    argv = _argv()
    assert run_node('controller', lambda: ControllerNode(argv), run, argv) == 0
    assert loads == [(('controller',), ('anfitsmc',))]
    assert 'controller_type' in seen['names']
    assert seen['loaded_when_answered'] is False
    assert seen['odometry_before'] is False
    before = seen['status_before']
    assert before.level == DiagnosticStatus.WARN
    assert before.message.startswith('not commanding: loading the kernels of controller '
                                     '(anfitsmc)'), before.message
    assert seen['odometry_after'] is True
    assert 'kernels' not in seen['status_after'].message


def test_a_load_that_fails_ends_the_node_with_status_1_and_says_why(monkeypatch, capfd):
    def failing_load(parts, log, laws=None):
        raise RuntimeError('the cache folder is not readable')
    monkeypatch.setattr(kernels_module, 'compile_kernels', failing_load)
    handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        code = controller_module.main(_argv())
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
    assert code == 1
    err = capfd.readouterr().err
    assert 'the kernels of controller (anfitsmc) could not be loaded: RuntimeError: the ' \
           'cache folder is not readable; exiting' in err, err


def test_a_failed_load_is_an_error_on_diagnostics(monkeypatch):
    def failing_load(parts, log, laws=None):
        raise RuntimeError('no space left on the device')
    monkeypatch.setattr(kernels_module, 'compile_kernels', failing_load)

    def run(node: ControllerNode) -> int:
        node.kernels.wait(30.0)
        status = _status(node)
        assert status.level == DiagnosticStatus.ERROR
        assert status.message.startswith(
            'not commanding: the kernels of controller (anfitsmc) could not be loaded: '
            'RuntimeError: no space left on the device'), status.message
        return 0

    argv = _argv()
    assert run_node('controller', lambda: ControllerNode(argv), run, argv) == 0
