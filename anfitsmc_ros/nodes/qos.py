# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The QoS profile of every topic of the package, in one place.

Every publisher and subscriber (controller, plant_sim, reference, mavlink_bridge, recorder) takes
its profile from here, so a topic's two ends always match. See docs/NODES.md for the reasons.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def _reliable(depth: int, durability: DurabilityPolicy = DurabilityPolicy.VOLATILE) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


#: History of the per-step topics. A reliable KEEP_LAST writer overwrites samples a slow reader
#: has not acknowledged yet; 1000 samples are 4 s at 250 Hz (about 1 s of a lockstep flight at
#: 4x real time) of slack for the recorder before anything could be lost.
PER_STEP_DEPTH = 1000

#: ``odom``: every state matters in lockstep (a lost one would stall the loop), so reliable.
ODOM_QOS = _reliable(PER_STEP_DEPTH)
#: ``reference``: published once; transient local so a node that starts late still gets it.
REFERENCE_QOS = _reliable(1, DurabilityPolicy.TRANSIENT_LOCAL)
#: ``cmd_wrench`` / ``cmd_attitude``: one per odometry message, none may be lost.
COMMAND_QOS = _reliable(PER_STEP_DEPTH)
#: ``controller/internals``: at the control rate, what every metric is computed from.
INTERNALS_QOS = _reliable(PER_STEP_DEPTH)
#: ``plant/disturbance``, ``plant/motor_speeds`` and ``plant/motor_faults``.
PLANT_DATA_QOS = _reliable(PER_STEP_DEPTH)
#: ``/clock``: reliable, one per step as well.
CLOCK_QOS = _reliable(PER_STEP_DEPTH)
#: ``/diagnostics``: about 1 Hz per node.
DIAGNOSTICS_QOS = _reliable(10)

#: Topic (relative name as the nodes use it) -> profile, for generic subscribers such as the
#: recorder. ``reference`` is transient local: a recorder started late still records it.
TOPIC_QOS: dict[str, QoSProfile] = {
    'odom': ODOM_QOS,
    'reference': REFERENCE_QOS,
    'cmd_wrench': COMMAND_QOS,
    'cmd_attitude': COMMAND_QOS,
    'controller/internals': INTERNALS_QOS,
    'plant/disturbance': PLANT_DATA_QOS,
    'plant/motor_speeds': PLANT_DATA_QOS,
    'plant/motor_faults': PLANT_DATA_QOS,
    '/clock': CLOCK_QOS,
    '/diagnostics': DIAGNOSTICS_QOS,
}

#: Topic -> message type (``package/msg/Name``), the package's topic table as data.
TOPIC_TYPES: dict[str, str] = {
    'odom': 'nav_msgs/msg/Odometry',
    'reference': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    'cmd_wrench': 'geometry_msgs/msg/WrenchStamped',
    'cmd_attitude': 'geometry_msgs/msg/QuaternionStamped',
    'controller/internals': 'std_msgs/msg/Float64MultiArray',
    'plant/disturbance': 'geometry_msgs/msg/AccelStamped',
    'plant/motor_speeds': 'std_msgs/msg/Float64MultiArray',
    'plant/motor_faults': 'std_msgs/msg/Float64MultiArray',
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}


def qos_for(topic: str) -> QoSProfile:
    """Return the profile of ``topic`` (a relative name as above, with or without a namespace).

    Unknown topics get the command profile (reliable, volatile, per-step depth).
    """
    if topic in TOPIC_QOS:
        return TOPIC_QOS[topic]
    for name, profile in TOPIC_QOS.items():
        if not name.startswith('/') and topic.endswith('/' + name):
            return profile
    return COMMAND_QOS


def no_events_publisher():
    """Build publisher event callbacks that install no handlers.

    rclpy's default handlers (incompatible QoS/type warnings) add waitables to every wait of the
    executor: for the per-step topics that costs more than the control law itself. Both ends of
    every topic take their profile from this module, so they cannot be incompatible.
    """
    from rclpy.event_handler import PublisherEventCallbacks
    return PublisherEventCallbacks(use_default_callbacks=False)


def no_events_subscription():
    """Subscription event callbacks that install no handlers (see :func:`no_events_publisher`)."""
    from rclpy.event_handler import SubscriptionEventCallbacks
    return SubscriptionEventCallbacks(use_default_callbacks=False)
