# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The controller node as a real process over DDS, driven by a test node playing the plant.

Checks: one command of the odometry's stamp per odometry, equal to the core controller fed the
same states; NaN odometry never gives a NaN command; odometry from the future is rejected and
never blocks the next; stale odometry stops the commands and /diagnostics says why, with the age
of now; the plant's end of flight is no error; refused parameter changes (at start-up and at run
time) name the rule and leave the old value in force; only a change the active law uses restarts
it; repeated warnings are throttled; bad references are rejected.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import QuaternionStamped, WrenchStamped
from nav_msgs.msg import Odometry
from numpy.testing import assert_allclose
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from anfitsmc_ros.core.config import flatten
from anfitsmc_ros.core.controllers import load_gains, make_controller
from anfitsmc_ros.core.frames import euler_to_quat
from anfitsmc_ros.core.internals import INTERNALS_SLICES, pack
from anfitsmc_ros.core.reference import PiecewiseTrajectory, trajectory_knots
from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.core.timebase import control_step_s, ns_to_s
from anfitsmc_ros.nodes.controller import WARN_REPEAT_S
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import VEHICLE_KEYS, load_vehicle
from anfitsmc_ros.nodes import messages
from anfitsmc_ros.nodes.qos import CLOCK_QOS, COMMAND_QOS, DIAGNOSTICS_QOS, INTERNALS_QOS, \
    ODOM_QOS, REFERENCE_QOS
from node_harness import CONFIG, PERIOD_NS, RosPeer, node_argv, start, stop

CONTROLLER_FILES = ['vehicle.yaml', 'controller.yaml', 'fly.yaml']


class PlantPeer(RosPeer):
    """Publishes reference and odometry, records what the controller answers."""

    def __init__(self, domain_id: int):
        super().__init__(domain_id)
        node = self.node
        self.reference_pub = node.create_publisher(MultiDOFJointTrajectory, 'reference',
                                                   REFERENCE_QOS)
        self.odom_pub = node.create_publisher(Odometry, 'odom', ODOM_QOS)
        self.wrenches: list[WrenchStamped] = []
        self.attitudes: list[QuaternionStamped] = []
        self.internals: list[Float64MultiArray] = []
        self.statuses: list[DiagnosticStatus] = []
        self.wrench_sub = node.create_subscription(WrenchStamped, 'cmd_wrench',
                                                   self.wrenches.append, COMMAND_QOS)
        node.create_subscription(QuaternionStamped, 'cmd_attitude', self.attitudes.append,
                                 COMMAND_QOS)
        node.create_subscription(Float64MultiArray, 'controller/internals', self.internals.append,
                                 INTERNALS_QOS)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 DIAGNOSTICS_QOS)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.statuses.extend(s for s in msg.status if 'controller' in s.name)

    def wait_for_controller(self) -> None:
        """Until the controller reads the reference and odometry and publishes commands."""
        assert self.spin_until(lambda: self.reference_pub.get_subscription_count() >= 1)
        assert self.spin_until(lambda: self.odom_pub.get_subscription_count() >= 1), \
            'the controller did not subscribe to odom (no valid reference?)'
        assert self.spin_until(lambda: self.wrench_sub.get_publisher_count() >= 1)
        self.spin_for(0.3)

    def send(self, state: VehicleState, t_ns: int, answered: bool = True) -> None:
        """Publish one odometry message; with ``answered``, wait for the wrench of that stamp."""
        count = len(self.wrenches)
        self.odom_pub.publish(messages.state_to_odometry(state, t_ns))
        if answered:
            assert self.spin_until(lambda: len(self.wrenches) > count), \
                f'no cmd_wrench answering odometry {t_ns} ns'


def _knots(duration_s: float = 2.0):
    scenario = load_scenario(CONFIG / 'scenarios' / 'paper.yaml')
    times_s, samples = trajectory_knots(scenario.trajectory, duration_s, PERIOD_NS)
    times_ns = [k * PERIOD_NS for k in range(len(times_s))]
    return times_ns, samples


def _states(count: int, seed: int = 7) -> list[VehicleState]:
    """States near the helix start, each a little different (an independent test input)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        roll, pitch, yaw = rng.normal(0.0, 0.05, 3) + np.array([0.0, 0.0, 0.4])
        out.append(VehicleState(position_m=np.array([3.0, 0.0, 2.0]) + rng.normal(0, 0.1, 3),
                                velocity_mps=rng.normal(0, 0.2, 3),
                                quaternion_wxyz=euler_to_quat(roll, pitch, yaw),
                                body_rates_radps=rng.normal(0, 0.1, 3)))
    return out


def _reference_controller(times_ns, samples, gains=None):
    """Build the core controller and trajectory as the node does, in the test process."""
    controller = make_controller('anfitsmc', load_vehicle(), gains or load_gains(),
                                 ns_to_s(PERIOD_NS))
    trajectory = PiecewiseTrajectory([ns_to_s(t) for t in times_ns], samples)
    return controller, trajectory


def _expected(controller, trajectory, state, t_ns, dt_s=None):
    # What the node computes: the state as it arrives over odometry, the stamp in seconds.
    seen = messages.odometry_to_state(messages.state_to_odometry(state, t_ns))
    t_s = ns_to_s(t_ns)
    reference = trajectory.sample(t_s)
    command = controller.update(t_s, seen, reference, dt_s)
    return command, pack(t_s, reference, command)


@pytest.fixture
def peer(ros_domain_id):
    harness = PlantPeer(ros_domain_id)
    yield harness
    harness.close()


@pytest.fixture
def controller_process(ros_env, tmp_path):
    started = []

    def launch(*params: str):
        process = start(node_argv('controller', CONTROLLER_FILES, 'use_sim_time:=true', *params),
                        ros_env, tmp_path / f'controller{len(started)}.log')
        started.append(process)
        return process
    yield launch
    for process in started:
        stop(process)


def _set_parameter(peer: PlantPeer, parameter: Parameter):
    client = peer.node.create_client(SetParameters, '/controller/set_parameters')
    assert peer.spin_until(lambda: client.service_is_ready())
    future = client.call_async(SetParameters.Request(parameters=[parameter.to_parameter_msg()]))
    assert peer.spin_until(future.done)
    return future.result().results[0]


def _get_parameter(peer: PlantPeer, name: str):
    client = peer.node.create_client(GetParameters, '/controller/get_parameters')
    assert peer.spin_until(lambda: client.service_is_ready())
    future = client.call_async(GetParameters.Request(names=[name]))
    assert peer.spin_until(future.done)
    return Parameter.from_parameter_msg(
        ParameterMsg(name=name, value=future.result().values[0])).value


def test_every_odometry_gets_one_command_of_its_stamp_equal_to_the_core(peer, controller_process):
    times_ns, samples = _knots()
    controller_process()
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    core, trajectory = _reference_controller(times_ns, samples)
    states = _states(40)
    expected_inputs, expected_internals = [], []
    for k, state in enumerate(states):
        peer.send(state, k * PERIOD_NS)
        command, internals = _expected(core, trajectory, state, k * PERIOD_NS)
        expected_inputs.append(command.inputs())
        expected_internals.append(internals)
    # Every topic's answers there (the topics are not ordered among themselves), then a
    # moment for any answer too many.
    assert peer.spin_until(lambda: min(len(peer.wrenches), len(peer.attitudes),
                                       len(peer.internals)) >= len(states))
    peer.spin_for(0.2)
    stamps = [k * PERIOD_NS for k in range(len(states))]
    assert [messages.time_ns(m.header.stamp) for m in peer.wrenches] == stamps
    assert [messages.time_ns(m.header.stamp) for m in peer.attitudes] == stamps
    assert all(m.header.frame_id == 'base_link' for m in peer.wrenches)
    assert all(m.header.frame_id == 'odom' for m in peer.attitudes)
    assert_allclose([messages.wrench_to_inputs(m) for m in peer.wrenches], expected_inputs,
                    rtol=1e-12, atol=1e-12)
    assert_allclose([messages.msg_to_internals(m)[0] for m in peer.internals],
                    expected_internals, rtol=1e-12, atol=1e-12)


def test_refused_gain_change_names_the_rule_and_keeps_the_old_value(peer, controller_process):
    times_ns, samples = _knots()
    controller_process()
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    old_n = list(load_gains()['anfitsmc']['n'])
    result = _set_parameter(peer, Parameter('anfitsmc.n', Parameter.Type.DOUBLE_ARRAY,
                                            [2.5] + old_n[1:]))
    assert not result.successful
    assert 'anfitsmc.n[0]' in result.reason and '1 < n < 2' in result.reason
    result = _set_parameter(peer, Parameter('anfitsmc.p', Parameter.Type.DOUBLE_ARRAY,
                                            [1.4] * 6))     # below n = 1.45: breaks n < p
    assert not result.successful and 'n < p' in result.reason
    assert list(_get_parameter(peer, 'anfitsmc.n')) == old_n
    # The law still runs on the old gains: its commands equal the core's with the file's gains.
    core, trajectory = _reference_controller(times_ns, samples)
    for k, state in enumerate(_states(10, seed=3)):
        peer.send(state, k * PERIOD_NS)
        command, _ = _expected(core, trajectory, state, k * PERIOD_NS)
        assert_allclose(messages.wrench_to_inputs(peer.wrenches[-1]), command.inputs(),
                        rtol=1e-12, atol=1e-12)
    # An accepted change takes effect: the commands now follow the new gains, from the states
    # the flight had (h restarts nothing).
    gains = load_gains()
    gains['anfitsmc']['h'] = [8.0] * 6
    result = _set_parameter(peer, Parameter('anfitsmc.h', Parameter.Type.DOUBLE_ARRAY, [8.0] * 6))
    assert result.successful, result.reason
    changed, _ = _reference_controller(times_ns, samples, gains)
    changed.carry_over(core, {})
    core = changed
    for k, state in enumerate(_states(5, seed=4), start=10):
        peer.send(state, k * PERIOD_NS)
        command, _ = _expected(core, trajectory, state, k * PERIOD_NS)
        assert_allclose(messages.wrench_to_inputs(peer.wrenches[-1]), command.inputs(),
                        rtol=1e-12, atol=1e-12)


def _bad_odometry(state: VehicleState, t_ns: int, which: int) -> Odometry:
    """Odometry of ``state`` with one non-finite field (position, twist, quaternion, rates)."""
    msg = messages.state_to_odometry(state, t_ns)
    value = math.nan if which % 2 else math.inf
    if which % 4 == 0:
        msg.pose.pose.position.y = value
    elif which % 4 == 1:
        msg.twist.twist.linear.y = value
    elif which % 4 == 2:
        msg.pose.pose.orientation.x = value
    else:
        msg.twist.twist.angular.y = value
    return msg


def test_nan_odometry_never_gives_a_nan_command(peer, controller_process):
    times_ns, samples = _knots()
    controller_process('controller:odom_timeout_s:=0.5')
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    states = _states(6)
    for k, state in enumerate(states):
        peer.send(state, k * PERIOD_NS)
    good = messages.wrench_to_inputs(peer.wrenches[-1])
    # Non-finite odometry within the timeout: answered with the last good command, stamped
    # with the odometry that command answers (never the refused one's).
    k = len(states)
    for which in range(4):
        count = len(peer.wrenches)
        peer.odom_pub.publish(_bad_odometry(states[-1], k * PERIOD_NS, which))
        assert peer.spin_until(lambda: len(peer.wrenches) > count)
        answered_ns = (len(states) - 1) * PERIOD_NS
        assert messages.time_ns(peer.wrenches[-1].header.stamp) == answered_ns
        assert_allclose(messages.wrench_to_inputs(peer.wrenches[-1]), good, rtol=0, atol=0)
        k += 1
    # Only non-finite odometry for longer than odom_timeout_s: ERROR, and no command any more.

    def keep_sending_bad() -> bool:
        nonlocal k
        peer.odom_pub.publish(_bad_odometry(states[-1], k * PERIOD_NS, k))
        k += 1
        peer.spin_for(0.05)
        return any(s.level == DiagnosticStatus.ERROR for s in peer.statuses)
    assert peer.spin_until(keep_sending_bad)
    peer.spin_for(0.2)
    count = len(peer.wrenches)
    for _ in range(3):
        peer.odom_pub.publish(_bad_odometry(states[-1], k * PERIOD_NS, k))
        k += 1
    peer.spin_for(0.5)
    assert len(peer.wrenches) == count
    for m in peer.wrenches:
        assert np.all(np.isfinite(messages.wrench_to_inputs(m)))
    for m in peer.attitudes:
        q = m.quaternion
        assert np.all(np.isfinite([q.w, q.x, q.y, q.z]))
    error = [s for s in peer.statuses if s.level == DiagnosticStatus.ERROR][-1]
    assert 'odometry' in error.message and 'odom_timeout_s = 0.5' in error.message
    assert int(messages.diagnostic_values(error)['odometry_rejected']) >= 4


def test_huge_finite_odometry_is_refused_and_the_last_command_held(peer, controller_process):
    # Finite but absurd odometry (1e210 m; 1e300 m/s) is outside the envelope: the node holds
    # its last command (stamped with the odometry it answers) and lives on, and the law's
    # states are untouched, so the next valid odometry gets exactly what the core gives
    # without the absurd ones.
    times_ns, samples = _knots()
    controller_process('controller:odom_timeout_s:=5.0')
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    core, trajectory = _reference_controller(times_ns, samples)
    states = _states(4)
    for k, state in enumerate(states[:3]):
        peer.send(state, k * PERIOD_NS)
        _expected(core, trajectory, state, k * PERIOD_NS)
    good = messages.wrench_to_inputs(peer.wrenches[-1])
    far = VehicleState(np.array([1e210, 0.0, 1.0]), states[2].velocity_mps,
                       states[2].quaternion_wxyz, states[2].body_rates_radps)
    fast = VehicleState(states[2].position_m, np.array([1e300, 0.0, 0.0]),
                        states[2].quaternion_wxyz, states[2].body_rates_radps)
    for k, state in ((3, far), (4, fast)):
        count = len(peer.wrenches)
        peer.odom_pub.publish(messages.state_to_odometry(state, k * PERIOD_NS))
        assert peer.spin_until(lambda: len(peer.wrenches) > count)
        assert messages.time_ns(peer.wrenches[-1].header.stamp) == 2 * PERIOD_NS
        assert_allclose(messages.wrench_to_inputs(peer.wrenches[-1]), good, rtol=0, atol=0)
    peer.send(states[3], 5 * PERIOD_NS)
    # Without the absurd samples the core's last stamp is the third's: a step of 3 periods.
    command, _ = _expected(core, trajectory, states[3], 5 * PERIOD_NS,
                           control_step_s(5 * PERIOD_NS, 2 * PERIOD_NS, PERIOD_NS))
    assert_allclose(messages.wrench_to_inputs(peer.wrenches[-1]), command.inputs(), rtol=0,
                    atol=0)
    assert peer.spin_until(lambda: any(
        'outside the envelope' in s.message and
        int(messages.diagnostic_values(s)['odometry_outside_envelope']) == 2
        for s in peer.statuses))


def test_stale_odometry_stops_the_commands_and_diagnostics_say_why(peer, controller_process):
    times_ns, samples = _knots()
    controller_process('controller:odom_timeout_s:=0.3')
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    for k, state in enumerate(_states(5)):
        peer.send(state, k * PERIOD_NS)
    assert peer.spin_until(lambda: any(s.level == DiagnosticStatus.ERROR for s in peer.statuses))
    error = [s for s in peer.statuses if s.level == DiagnosticStatus.ERROR][0]
    assert 'stale' in error.message and 'odom_timeout_s = 0.3' in error.message
    assert float(messages.diagnostic_values(error)['odom_age_s']) > 0.3
    count = len(peer.wrenches)
    peer.spin_for(0.5)
    assert len(peer.wrenches) == count
    # Valid odometry again: the controller commands again and says so.
    peer.send(_states(1)[0], 10 * PERIOD_NS)
    assert messages.time_ns(peer.wrenches[-1].header.stamp) == 10 * PERIOD_NS


def test_invalid_gain_at_start_up_exits_naming_the_parameter_and_rule(ros_env, tmp_path):
    n = list(load_gains()['anfitsmc']['n'])
    n[3] = 2.0
    log = tmp_path / 'controller.log'
    process = start(node_argv('controller', CONTROLLER_FILES,
                              'controller:anfitsmc.n:=[' + ','.join(repr(v) for v in n) + ']'),
                    ros_env, log)
    assert process.wait(timeout=60) == 2
    text = log.read_text()
    assert 'anfitsmc.n[3]' in text and '1 < n < 2' in text


def test_vehicle_parameters_are_named_after_the_vehicle_fields(peer, controller_process):
    controller_process()
    declared = {key: _get_parameter(peer, f'vehicle.{key}') for key in VEHICLE_KEYS}
    expected = load_vehicle().to_mapping()
    # Floats and the layout name as they are; the vectors come back as arrays.
    assert {key: value if isinstance(value, (float, str)) else list(value)
            for key, value in declared.items()} == expected


def test_invalid_vehicle_parameter_at_start_up_exits_naming_it(ros_env, tmp_path):
    log = tmp_path / 'controller.log'
    process = start(node_argv('controller', CONTROLLER_FILES,
                              'controller:vehicle.motor_speed_max_radps:=100.0'), ros_env, log)
    assert process.wait(timeout=60) == 2
    text = log.read_text()
    assert 'parameter vehicle: vehicle.motor_speed_max_radps' in text and 'cannot hover' in text


def test_empty_and_non_monotonic_references_are_rejected(peer, controller_process):
    controller_process()
    assert peer.spin_until(lambda: peer.reference_pub.get_subscription_count() >= 1)
    times_ns, samples = _knots(0.1)
    peer.reference_pub.publish(MultiDOFJointTrajectory())
    # The reference topic keeps one sample: wait until the empty one was taken (and refused)
    # before replacing it, or a controller still completing discovery would only see the next.
    assert peer.spin_until(lambda: any(
        int(messages.diagnostic_values(s).get('reference_rejected', 0)) >= 1
        for s in peer.statuses))
    swapped = list(times_ns)
    swapped[3], swapped[4] = swapped[4], swapped[3]
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(swapped, samples))
    assert peer.spin_until(lambda: any(
        int(messages.diagnostic_values(s).get('reference_rejected', 0)) >= 2
        for s in peer.statuses))
    status = peer.statuses[-1]
    assert 'reference' in status.message and 'strictly increase' in status.message
    # Without a valid reference it does not take odometry at all.
    assert peer.odom_pub.get_subscription_count() == 0
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    assert peer.spin_until(lambda: peer.odom_pub.get_subscription_count() >= 1)


def _set_parameters(peer: PlantPeer, parameters: list[Parameter]) -> list:
    client = peer.node.create_client(SetParameters, '/controller/set_parameters')
    assert peer.spin_until(lambda: client.service_is_ready())
    future = client.call_async(SetParameters.Request(
        parameters=[p.to_parameter_msg() for p in parameters]))
    assert peer.spin_until(future.done)
    return future.result().results


def _latest_values(peer: PlantPeer) -> dict:
    return messages.diagnostic_values(peer.statuses[-1])


def test_late_odometry_is_counted_and_answered_for_its_real_step(peer, controller_process):
    times_ns, samples = _knots()
    controller_process()
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    core, trajectory = _reference_controller(times_ns, samples)
    # Periods between stamps: nominal, late by one, early, late within the cap (3), beyond
    # it (held: answered, states unchanged), nominal again, a repeated stamp (0: the same
    # answer, states untouched), nominal.
    gaps = [0, 1, 1, 2, 1, 0.5, 1.5, 3, 1, 5, 1, 1, 0, 1]
    late = sum(g > 1 for g in gaps)
    states = _states(len(gaps), seed=3)
    t_ns, last_ns = 0, None
    for state, gap in zip(states, gaps):
        t_ns += int(gap * PERIOD_NS)
        peer.send(state, t_ns)
        if t_ns != last_ns:
            command, _ = _expected(core, trajectory, state, t_ns,
                                   control_step_s(t_ns, last_ns, PERIOD_NS))
        assert messages.time_ns(peer.wrenches[-1].header.stamp) == t_ns
        assert_allclose(messages.wrench_to_inputs(peer.wrenches[-1]), command.inputs(),
                        rtol=1e-12, atol=1e-12)
        last_ns = t_ns
    assert core.steps_held == 1
    assert peer.spin_until(lambda: peer.statuses and
                           int(_latest_values(peer)['updates']) == len(gaps) - 1)
    values = _latest_values(peer)
    assert int(values['odometry_late']) == late and int(values['odometry_gap_held']) == 1
    assert int(values['odometry_out_of_order']) == 0


def _node_and_cores(peer: PlantPeer, controller_process, key: str, value: float) -> tuple:
    """Start the node with ``allocation.<key>`` = ``value``; the core given it, and the shipped."""
    times_ns, samples = _knots()
    controller_process(f'allocation.{key}:={value!r}')
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    gains = load_gains()
    gains['allocation'][key] = value
    core, trajectory = _reference_controller(times_ns, samples, gains)
    shipped, _ = _reference_controller(times_ns, samples)
    return core, shipped, trajectory


def _answers_as(peer: PlantPeer, core, other, trajectory, states) -> list[bool]:
    """Send ``states`` one period apart: the node must answer each as ``core`` does.

    Returns, per state, whether ``other`` (the same law without the setting under test) would
    have answered differently: a test that the setting changed nothing would prove little.
    """
    differs = []
    for k, state in enumerate(states):
        t_ns = k * PERIOD_NS
        peer.send(state, t_ns)
        command, _ = _expected(core, trajectory, state, t_ns)
        assert_allclose(messages.wrench_to_inputs(peer.wrenches[-1]), command.inputs(),
                        rtol=1e-12, atol=1e-12)
        differs.append(not np.allclose(_expected(other, trajectory, state, t_ns)[0].inputs(),
                                       command.inputs(), rtol=1e-9, atol=1e-12))
    return differs


def test_told_the_delay_the_node_predicts_as_the_core_and_reports_the_bias(peer,
                                                                           controller_process):
    core, blind, trajectory = _node_and_cores(peer, controller_process, 'odometry_delay_s',
                                              0.008)
    states = _states(12, seed=5)
    differs = _answers_as(peer, core, blind, trajectory, states)
    assert any(differs), 'the prediction never changed a command: the test would prove little'
    assert peer.spin_until(lambda: peer.statuses and
                           int(_latest_values(peer)['updates']) == len(states))
    values = _latest_values(peer)
    assert float(values['odometry_delay_s']) == 0.008
    for key, part in (('prediction_bias_body_radps2', slice(0, 3)),
                      ('prediction_bias_world_mps2', slice(3, 6))):
        assert_allclose([float(v) for v in values[key].split(',')],
                        core.prediction_bias[part], rtol=1e-3, atol=1e-9)
    assert core.prediction_bias.any()


def test_the_node_leads_the_heading_as_the_core_with_the_parameter_it_was_given(
        peer, controller_process):
    # A spinning vehicle (r = 20 rad/s, as with a stuck rotor): the lead turns the tilt by
    # tau r, so the node given 70 ms must answer as the core given 70 ms, not as the shipped.
    core, shipped, trajectory = _node_and_cores(peer, controller_process, 'heading_lead_s',
                                                0.07)
    states = _states(8, seed=11)
    for state in states:
        state.body_rates_radps = np.array([0.0, 0.0, 20.0])
    assert all(_answers_as(peer, core, shipped, trajectory, states))


def test_a_spinning_vehicle_is_reported_as_yaw_lost_and_a_steady_one_is_not(
        peer, controller_process):
    times_ns, samples = _knots()
    # The checks wait for /diagnostics after the last odometry: no timeout meanwhile.
    controller_process('odom_timeout_s:=60.0')
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    steady = _states(6, seed=13)     # yaw rates of about 0.1 rad/s
    for k, state in enumerate(steady):
        peer.send(state, k * PERIOD_NS)
    assert peer.spin_until(lambda: peer.statuses and
                           int(_latest_values(peer)['updates']) == len(steady))
    assert peer.statuses[-1].level == messages.LEVEL_OK
    assert float(_latest_values(peer)['yaw_rate_abs_mean_radps']) < 1.0
    spinning = _states(6, seed=17)
    for state in spinning:
        state.body_rates_radps = np.array([0.0, 0.0, -22.0])
    for k, state in enumerate(spinning, start=len(steady)):
        peer.send(state, k * PERIOD_NS)
    # The period that saw only the spin says so, and keeps saying so while nothing new comes.
    assert peer.spin_until(lambda: peer.statuses and
                           float(_latest_values(peer)['yaw_rate_abs_mean_radps']) == 22.0)
    status = peer.statuses[-1]
    assert status.level == messages.LEVEL_WARN
    assert 'yaw lost: spinning at 22.0 rad/s' in status.message


@pytest.mark.parametrize('sim_time', [True, False])
def test_future_stamped_odometry_is_rejected_and_never_blocks_the_next(peer, controller_process,
                                                                       sim_time):
    times_ns, samples = _knots()
    controller_process(f'use_sim_time:={"true" if sim_time else "false"}')
    clock_pub = peer.node.create_publisher(Clock, '/clock', CLOCK_QOS)
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    core, trajectory = _reference_controller(times_ns, samples)
    states = _states(12, seed=5)
    future_ns = [1_000_000 * 10 ** 9, 1_300_000_000]        # 1e6 s ahead, 1.3 s ahead
    for k, state in enumerate(states):
        clock_pub.publish(Clock(clock=messages.time_msg(k * PERIOD_NS)))
        if k in (4, 8):
            # From the future: answered with the held command of the stamp it answers.
            bad_ns = k * PERIOD_NS + future_ns[k // 8]
            peer.send(state, bad_ns)
            assert messages.time_ns(peer.wrenches[-1].header.stamp) == (k - 1) * PERIOD_NS
        peer.send(state, k * PERIOD_NS)
        command, _ = _expected(core, trajectory, state, k * PERIOD_NS)
        assert messages.time_ns(peer.wrenches[-1].header.stamp) == k * PERIOD_NS
        assert_allclose(messages.wrench_to_inputs(peer.wrenches[-1]), command.inputs(),
                        rtol=1e-12, atol=1e-12)
    # A status can come out between two odometry messages: wait for one that has seen them all.
    assert peer.spin_until(lambda: peer.statuses and
                           int(_latest_values(peer)['commands_published']) == len(states))
    values = _latest_values(peer)
    assert int(values['odometry_future']) == 2
    assert int(values['odometry_out_of_order']) == 0


def test_unchanged_values_and_other_laws_gains_do_not_restart_the_law(peer, controller_process):
    times_ns, samples = _knots()
    controller_process()
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    core, trajectory = _reference_controller(times_ns, samples)
    states = _states(16, seed=9)

    def fly(ks) -> None:
        for k in ks:
            peer.send(states[k], k * PERIOD_NS)
            command, _ = _expected(core, trajectory, states[k], k * PERIOD_NS)
            assert_allclose(messages.wrench_to_inputs(peer.wrenches[-1]), command.inputs(),
                            rtol=1e-12, atol=1e-12)
    fly(range(0, 6))
    # A `ros2 param load` of a dump: every gain as it is, plus a gain of a law not flying.
    dump = [Parameter(name, value=value) for name, value in flatten(load_gains()).items()
            if '.' in name]
    dump.append(Parameter('tsmc.k', value=[9.0] * 6))
    results = _set_parameters(peer, dump)
    assert all(r.successful for r in results), [r.reason for r in results]
    fly(range(6, 11))          # the same law, its integral and adaptive states kept
    assert peer.spin_until(lambda: peer.statuses and int(_latest_values(peer)['updates']) >= 11)
    assert int(_latest_values(peer)['law_restarts']) == 0
    # A value the active law uses: it goes on (bumpless), counted as a gain change.
    result = _set_parameter(peer, Parameter('anfitsmc.h', value=[6.0] * 6))
    assert result.successful, result.reason
    assert peer.spin_until(lambda: int(_latest_values(peer)['gain_changes']) == 1)
    assert int(_latest_values(peer)['law_restarts']) == 0
    # Another law: it starts afresh, and the count says so.
    result = _set_parameter(peer, Parameter('controller_type', value='pid'))
    assert result.successful, result.reason
    assert peer.spin_until(lambda: int(_latest_values(peer)['law_restarts']) == 1)


def _smooth_states(trajectory: PiecewiseTrajectory, count: int) -> list[VehicleState]:
    """States a little off the reference, changing smoothly.

    A flight whose commands move by a bounded step each period, so a jump at a gain change
    stands out.
    """
    out = []
    for k in range(count):
        t_s = ns_to_s(k * PERIOD_NS)
        reference = trajectory.sample(t_s)
        out.append(VehicleState(
            position_m=np.asarray(reference.position_m) + [0.05 * math.sin(3 * t_s),
                                                           0.05 * math.cos(2 * t_s),
                                                           -0.03 * t_s],
            velocity_mps=np.asarray(reference.velocity_mps) + [0.15 * math.cos(3 * t_s),
                                                               -0.1 * math.sin(2 * t_s), -0.03],
            quaternion_wxyz=euler_to_quat(0.02 * math.sin(4 * t_s), -0.02 * math.cos(4 * t_s),
                                          reference.yaw_rad + 0.03 * math.sin(2 * t_s)),
            body_rates_radps=np.array([0.08 * math.cos(4 * t_s), 0.08 * math.sin(4 * t_s),
                                       0.06 * math.cos(2 * t_s)])))
    return out


@pytest.mark.parametrize('gain, value, restarted', [
    ('eta', 1.1 * load_gains()['anfitsmc']['eta'][5], False),   # carries over
    ('sigma_hat_initial', 0.5, True)])                            # re-seeds sigma_hat
def test_a_gain_change_in_flight_is_bumpless_and_restarts_only_what_its_rule_names(
        peer, controller_process, gain, value, restarted):
    # One gain of the yaw channel changed at step 30 of 60, by the parameter service. Yaw
    # feeds no other channel here (no torque saturates): the other five channels' estimates
    # and surfaces (hence integrals) must go on exactly as in a flight without the change.
    times_ns, samples = _knots()
    controller_process()
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    plain, trajectory = _reference_controller(times_ns, samples)
    states = _smooth_states(trajectory, 60)
    expected = []
    for k, state in enumerate(states):
        if k == 30:
            values = list(load_gains()['anfitsmc'][gain])
            values[5] = value
            result = _set_parameter(peer, Parameter(f'anfitsmc.{gain}', value=values))
            assert result.successful, result.reason
        peer.send(state, k * PERIOD_NS)
        expected.append(_expected(plain, trajectory, state, k * PERIOD_NS)[1])
    assert peer.spin_until(lambda: len(peer.internals) == 60)
    flown = np.array([m.data for m in peer.internals])
    expected = np.array(expected)
    for name in ('k_hat', 'sigma_hat', 'surface'):
        part = INTERNALS_SLICES[name]
        assert_allclose(flown[:, part][:, :5], expected[:, part][:, :5], rtol=1e-12,
                        atol=1e-15, err_msg=f'{name} of a channel whose gains did not change')
    assert_allclose(flown[:30], expected[:30], rtol=1e-12, atol=1e-15)
    # The yaw channel: each estimate goes on from where it was, or restarts at its new
    # initial value; it then moves by no more than one of its own steps.
    sigma_yaw = flown[:, INTERNALS_SLICES['sigma_hat']][:, 5]
    k_yaw = flown[:, INTERNALS_SLICES['k_hat']][:, 5]
    sigma_from = value if restarted else sigma_yaw[29]
    for series, origin in ((k_yaw, k_yaw[29]), (sigma_yaw, sigma_from)):
        steps = np.abs(np.diff(series))
        normal = np.delete(steps, 29).max()
        assert abs(series[30] - origin) <= normal, (series[28:32], origin)
    # No torque jump beyond the flight's own step-to-step bound.
    torques = flown[:, INTERNALS_SLICES['inputs']][:, 1:]
    steps = np.abs(np.diff(torques, axis=0))
    assert np.all(steps[29] <= np.delete(steps, 29, axis=0).max(axis=0)), steps[29]
    assert peer.spin_until(lambda: peer.statuses and
                           int(_latest_values(peer)['updates']) == 60)
    values = _latest_values(peer)
    assert int(values['gain_changes']) == 1 and int(values['law_restarts']) == 0


def test_bad_values_at_run_time_are_refused_with_the_reason(peer, controller_process):
    controller_process()
    old_h = list(load_gains()['anfitsmc']['h'])
    for parameter, reason in [
            (Parameter('anfitsmc.h', value=[1e300] + old_h[1:]), 'at most 1e+06'),
            (Parameter('anfitsmc.h', value=[math.nan] + old_h[1:]), 'finite'),
            (Parameter('odom_timeout_s', value=math.nan), 'odom_timeout_s'),
            (Parameter('odom_timeout_s', value='abc'), 'type'),
            (Parameter('tsmc.k', value=[-1.0] * 6), 'tsmc.k[0]')]:
        result = _set_parameter(peer, parameter)
        assert not result.successful and reason in result.reason, (parameter.name,
                                                                   result.reason)
    assert list(_get_parameter(peer, 'anfitsmc.h')) == old_h
    assert list(_get_parameter(peer, 'tsmc.k')) == list(load_gains()['tsmc']['k'])
    # An integer for a double: taken, as the exact double (`ros2 param set ... 1`).
    result = _set_parameter(peer, Parameter('odom_timeout_s', value=1))
    assert result.successful, result.reason
    assert _get_parameter(peer, 'odom_timeout_s') == 1.0


def test_diagnostics_text_follows_the_odometry_age(peer, controller_process):
    times_ns, samples = _knots()
    controller_process('odom_timeout_s:=0.2', 'diagnostics_period_s:=0.2')
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    for k, state in enumerate(_states(3)):
        peer.send(state, k * PERIOD_NS)
    assert peer.spin_until(lambda: sum(s.level == DiagnosticStatus.ERROR
                                       for s in peer.statuses) >= 6)
    errors = [s for s in peer.statuses if s.level == DiagnosticStatus.ERROR]
    ages = []
    for status in errors[-3:]:
        # "...; no valid odometry for 1.234 s (odom_timeout_s = 0.2)" and odom_age_s agree.
        said = float(status.message.split('no valid odometry for ')[1].split(' s')[0])
        age = float(messages.diagnostic_values(status)['odom_age_s'])
        assert abs(said - age) < 1.5e-3, status.message
        ages.append(said)
    assert ages == sorted(ages) and ages[-1] > ages[0]


def test_the_plants_end_of_flight_is_not_an_error(peer, controller_process, tmp_path):
    times_ns, samples = _knots()
    # The end of the flight must come before the odometry is stale (1 s): the publisher is
    # matched before the flight, so only the delivery of one message counts against it.
    controller_process('odom_timeout_s:=1.0', 'diagnostics_period_s:=0.2')
    diagnostics_pub = peer.node.create_publisher(DiagnosticArray, '/diagnostics',
                                                 DIAGNOSTICS_QOS)
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    assert peer.spin_until(lambda: diagnostics_pub.get_subscription_count() >= 1)
    for k, state in enumerate(_states(3)):
        peer.send(state, k * PERIOD_NS)
    # What plant_sim publishes at the end of its flight (its fully qualified name).
    final = DiagnosticArray()
    final.status = [messages.diagnostic_status('/plant_sim: plant_sim', messages.LEVEL_OK,
                                               'finished', {'steps': 2})]
    diagnostics_pub.publish(final)
    assert peer.spin_until(lambda: any('flight ended' in s.message for s in peer.statuses))
    peer.spin_for(0.5)
    ours = [s for s in peer.statuses if s.name == '/controller: controller']
    assert ours and all(s.level != DiagnosticStatus.ERROR for s in ours)
    assert ours[-1].level == DiagnosticStatus.OK and 'flight ended' in ours[-1].message
    assert 'stopped commanding' not in (tmp_path / 'controller0.log').read_text()


def test_repeated_warnings_are_throttled_by_kind_not_text(peer, controller_process, tmp_path):
    times_ns, samples = _knots()
    controller_process('odom_timeout_s:=60.0')
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    state = _states(1)[0]
    far = VehicleState(np.array([2e4, 0.0, 1.0]), state.velocity_mps, state.quaternion_wxyz,
                       state.body_rates_radps)
    started = time.monotonic()
    peer.send(state, 0)
    for k in range(1, 101):       # each outside the envelope, each text different
        far.position_m[0] = 2e4 + k
        peer.send(far, k * PERIOD_NS)
    assert peer.spin_until(lambda: peer.statuses and
                           int(_latest_values(peer)['odometry_outside_envelope']) == 100)
    elapsed_s = time.monotonic() - started
    log = (tmp_path / 'controller0.log').read_text()
    warned = [line for line in log.splitlines() if 'outside the envelope' in line]
    # One line per WARN_REPEAT_S of the burst at most, however slow the machine (text
    # throttling would log all 100); each later line says how many it stood for.
    assert 1 <= len(warned) <= 1 + math.ceil(elapsed_s / WARN_REPEAT_S), (elapsed_s, warned)
    assert all('more like it' in line for line in warned[1:]), warned


def test_a_second_flight_from_stamp_zero_is_flown_by_a_fresh_law_and_said(peer,
                                                                          controller_process):
    # What plant_sim started twice does: a flight, its end, then stamps from 0 again. The
    # second flight is answered as a fresh law answers it; /diagnostics and the log say so.
    times_ns, samples = _knots()
    controller_process('odom_timeout_s:=0.2', 'diagnostics_period_s:=0.2')
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    diagnostics_pub = peer.node.create_publisher(DiagnosticArray, '/diagnostics',
                                                 DIAGNOSTICS_QOS)
    for k, state in enumerate(_states(30, seed=21)):
        peer.send(state, k * PERIOD_NS)
    final = DiagnosticArray()
    final.status = [messages.diagnostic_status('/plant_sim: plant_sim', messages.LEVEL_OK,
                                               'finished', {'steps': 30})]
    assert peer.spin_until(lambda: diagnostics_pub.get_subscription_count() >= 1)
    diagnostics_pub.publish(final)
    assert peer.spin_until(lambda: peer.statuses and 'flight ended' in peer.statuses[-1].message)
    core, trajectory = _reference_controller(times_ns, samples)
    for k, state in enumerate(_states(20, seed=22)):
        peer.send(state, k * PERIOD_NS)
        command, _ = _expected(core, trajectory, state, k * PERIOD_NS)
        assert messages.time_ns(peer.wrenches[-1].header.stamp) == k * PERIOD_NS
        assert_allclose(messages.wrench_to_inputs(peer.wrenches[-1]), command.inputs(),
                        rtol=1e-12, atol=1e-12)
    assert peer.spin_until(lambda: int(_latest_values(peer)['updates']) == 50)
    values = _latest_values(peer)
    assert int(values['new_flights']) == 1 and int(values['odometry_rejected']) == 0
    message = peer.statuses[-1].message
    assert 'odometry stamps jumped back from 0.116 s to 0 s' in message
    assert 'the law restarted' in message
    # Its end, then a refused sample: never OK while refusing.
    assert peer.spin_until(lambda: peer.statuses[-1].level == DiagnosticStatus.ERROR
                           and 'stale' in peer.statuses[-1].message)
    diagnostics_pub.publish(final)
    assert peer.spin_until(lambda: peer.statuses[-1].level == DiagnosticStatus.OK)
    peer.odom_pub.publish(_bad_odometry(_states(1)[0], 99 * PERIOD_NS, 1))
    assert peer.spin_until(lambda: peer.statuses[-1].level == DiagnosticStatus.ERROR
                           and 'refused since' in peer.statuses[-1].message)


def test_a_best_effort_odometry_publisher_is_reported_on_the_log_and_diagnostics(
        peer, controller_process, tmp_path):
    times_ns, samples = _knots()
    controller_process()
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    publisher = peer.node.create_publisher(Odometry, 'odom', best_effort)
    assert peer.spin_until(lambda: any('RELIABILITY' in s.message for s in peer.statuses))
    status = [s for s in peer.statuses if 'RELIABILITY' in s.message][-1]
    assert status.level == DiagnosticStatus.ERROR      # nothing commanded: waiting for odometry
    assert 'odom: a publisher offers a QoS (RELIABILITY policy)' in status.message
    assert int(messages.diagnostic_values(status)['qos_incompatible']) >= 1
    assert 'RELIABILITY policy' in (tmp_path / 'controller0.log').read_text()
    publisher.destroy()


def test_a_long_reference_is_refused_at_once_and_a_zero_quaternion_is_refused(
        peer, controller_process):
    controller_process()
    assert peer.spin_until(lambda: peer.reference_pub.get_subscription_count() >= 1)
    times_ns, samples = _knots(0.1)
    msg = messages.knots_to_trajectory_msg(times_ns, samples)
    msg.points[3].transforms[0].rotation.w = 0.0
    msg.points[3].transforms[0].rotation.z = 0.0
    peer.reference_pub.publish(msg)
    assert peer.spin_until(lambda: any('norm 0 differs from 1' in s.message
                                       for s in peer.statuses))
    many = 100_000
    knot = samples[0]
    long_msg = messages.knots_to_trajectory_msg([k * PERIOD_NS for k in range(many)],
                                                [knot] * many)
    peer.reference_pub.publish(long_msg)
    assert peer.spin_until(lambda: any('100000 points is more than' in s.message
                                       for s in peer.statuses), timeout_s=60.0)
    assert peer.odom_pub.get_subscription_count() == 0


@pytest.mark.parametrize('log_levels, rcl_debug', [(['debug'], False),
                                                   (['debug', 'rcl:=debug'], True)])
def test_debug_level_shows_the_packages_lines_and_rcls_only_when_asked(ros_env, tmp_path,
                                                                       log_levels, rcl_debug):
    argv = node_argv('controller', CONTROLLER_FILES)
    for level in log_levels:
        argv += ['--log-level', level]
    log = tmp_path / 'controller.log'
    process = start(argv, ros_env, log)
    try:
        # The loop's first turn says how it waits, at debug; a diagnostics period follows.
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and 'diagnostics: level' not in log.read_text():
            assert process.poll() is None, log.read_text()
            time.sleep(0.1)
    finally:
        stop(process)
    text = log.read_text()
    assert '[DEBUG]' in text and 'idle: waiting on events' in text, text[-2000:]
    assert ('[rcl]' in text) == rcl_debug, text[-2000:]


def test_the_anti_windup_switch_is_a_bool_parameter_taking_its_old_spelling(
        peer, ros_env, tmp_path):
    # A gain file of before, where the switch was a double: read as the flag it is.
    old_file = tmp_path / 'old_allocation.yaml'
    old_file.write_text('/**/controller:\n  ros__parameters:\n    allocation:\n'
                        '      anti_windup_per_channel: 1.0\n')
    node = start(node_argv('controller', [*CONTROLLER_FILES, str(old_file)]), ros_env,
                 tmp_path / 'controller.log')
    try:
        assert _get_parameter(peer, 'allocation.anti_windup_per_channel') is True
        for value, taken in ((False, False), (1.0, True), (0.0, False)):
            result = _set_parameter(peer, Parameter('allocation.anti_windup_per_channel',
                                                    value=value))
            assert result.successful, result.reason
            assert _get_parameter(peer, 'allocation.anti_windup_per_channel') is taken
        result = _set_parameter(peer, Parameter('allocation.anti_windup_per_channel',
                                                value=0.5))
        # Refused by rclpy's type check (a double is no bool), the old value kept.
        assert not result.successful and 'BOOL' in result.reason, result.reason
        assert _get_parameter(peer, 'allocation.anti_windup_per_channel') is False
    finally:
        stop(node)
    log = tmp_path / 'refused.log'
    process = start(node_argv('controller', CONTROLLER_FILES,
                              'allocation.anti_windup_per_channel:=0.5'), ros_env, log)
    assert process.wait(timeout=60) == 2
    text = log.read_text()
    assert 'allocation.anti_windup_per_channel = 0.5' in text and 'true or false' in text, text


def _faulty_hover_states(steps: int, motor: int, effectiveness: float, start_s: float):
    """Return the odometry of a hover whose motor loses effectiveness at start_s, and its knots.

    A core loop flown by the core controller with the observer on, as the node will fly it.
    """
    from anfitsmc_ros.core.batch import _SimulatedPlant, fly_steps
    from anfitsmc_ros.core.plant import make_plant
    from anfitsmc_ros.core.scenario import scenario_from_dict
    from anfitsmc_ros.core.sensing import OdometryModel
    data = {'name': 'hover_fault', 'duration_s': steps * PERIOD_NS * 1e-9, 'physics_dt_s': 0.001,
            'control_rate_hz': 1e9 / PERIOD_NS, 'model': 'rigid_body',
            'initial_state': {'position_m': [0.0, 0.0, 2.0]},
            'reference': {'type': 'hover', 'position_m': [0.0, 0.0, 2.0], 'yaw_rad': 0.3},
            'motor_faults': [{'start_s': start_s, 'motor': motor,
                              'effectiveness': effectiveness}]}
    scenario = scenario_from_dict(data)
    times_s, samples = trajectory_knots(scenario.trajectory, scenario.duration_s, PERIOD_NS)
    times_ns = [k * PERIOD_NS for k in range(len(times_s))]
    gains = load_gains()
    gains['allocation']['fault_tolerance'] = True
    core, trajectory = _reference_controller(times_ns, samples, gains)
    states = []

    class Recording:
        dt_s = core.dt_s

        def update(self, t_s, state, reference, dt_s=None):
            states.append(state)
            return core.update(t_s, state, reference, dt_s)
    plant = _SimulatedPlant(make_plant(scenario, load_vehicle()), OdometryModel(None),
                            times_ns)
    fly_steps(plant, Recording(), trajectory, steps, PERIOD_NS)
    return states, times_ns, samples


def test_a_degraded_motor_is_reported_on_diagnostics_and_the_log_naming_it(
        peer, controller_process, tmp_path):
    states, times_ns, samples = _faulty_hover_states(125, motor=2, effectiveness=0.5,
                                                     start_s=0.2)
    controller_process('odom_timeout_s:=60.0', 'allocation.fault_tolerance:=true')
    peer.reference_pub.publish(messages.knots_to_trajectory_msg(times_ns, samples))
    peer.wait_for_controller()
    for k, state in enumerate(states):
        peer.send(state, k * PERIOD_NS)
    assert peer.spin_until(lambda: peer.statuses and
                           int(_latest_values(peer)['updates']) == len(states))
    status = peer.statuses[-1]
    assert status.level == messages.LEVEL_WARN
    assert 'motor 2 degraded: estimated effectiveness 0.' in status.message
    values = _latest_values(peer)
    assert values['fault_decision'] == 'degraded' and int(values['fault_motor']) == 2
    estimate = float(values['rotor_effectiveness'].split(',')[1])
    assert abs(estimate - 0.5) < 0.1
    decisions = [messages.msg_to_internals(m)[0][INTERNALS_SLICES['fault_decision']][0]
                 for m in peer.internals]
    assert decisions[0] == 0.0 and decisions[-1] == 1.0
    log = (tmp_path / 'controller0.log').read_text()
    assert 'rotor fault observer: motor 2 degraded' in log
