# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The ``mavlink_bridge`` node's parameters as data: name, type, range and description.

The defaults are ``config/mavlink_bridge.yaml``'s; every entry is described to ROS read-only.
"""
from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor, ParameterType

from anfitsmc_ros.nodes import float_range, integer_range

S, INT, D, B, DA = (ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_INTEGER,
                    ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_BOOL,
                    ParameterType.PARAMETER_DOUBLE_ARRAY)
#: Every parameter of the bridge: (name, type, (low, high) or None, description). The defaults
#: are config/mavlink_bridge.yaml's; LinkConfig checks the rules a range cannot say.
PARAMETERS = (
    ('connection', S, None, 'pymavlink connection: /dev/ttyAMA0 (serial), udpin:ADDR:PORT, '
     'udpout:HOST:PORT, tcp:HOST:PORT'),
    ('peer_address', S, None, "udpin: the one autopilot address (HOST:PORT) accepted; '' = the "
     'first sender of a valid frame'),
    ('baud', INT, (1200, 12_000_000),
     'serial links only (TELEM2 at MAV_1_CONFIG / SER_TEL2_BAUD)'),
    ('system_id', INT, (0, 255), "autopilot system id; 0 = the first autopilot heartbeat's"),
    ('autopilot_component_id', INT, (0, 255),
     'component of the autopilot the commands go to (1 = MAV_COMP_ID_AUTOPILOT1)'),
    ('component_id', INT, (1, 255),
     "this companion's component (191 = MAV_COMP_ID_ONBOARD_COMPUTER); its system id is the "
     "vehicle's"),
    ('autopilot', S, None, 'auto | px4 | ardupilot (a mismatch is refused)'),
    ('ardupilot_mode', S, None, 'guided (4) | guided_nogps (20)'),
    ('check_guid_options', B, None,
     'ArduPilot: refuse GUIDED unless GUID_OPTIONS bit 3 (thrust is thrust)'),
    ('telemetry_source', S, None, 'local_position (LOCAL_POSITION_NED + ATTITUDE_QUATERNION) | '
     'odometry (331)'),
    ('telemetry_rate_hz', D, (0.0, 1000.0), 'requested with MAV_CMD_SET_MESSAGE_INTERVAL (Hz)'),
    ('telemetry_max_age_s', D, (0.0, 60.0),
     'a state whose position is older than its attitude by more than this (s, autopilot clock) '
     'is not published; the commands stop (handback_action in control) and the rates are '
     'asked for again'),
    ('stream_before_mode_s', D, (0.0, 3600.0),
     'setpoints stream this long (s) before OFFBOARD / GUIDED is asked'),
    ('mode_attempts', INT, (1, 100),
     'a refused mode request is retried after another stream interval, this many times in all'),
    ('setpoint_timeout_s', D, None,
     'setpoints older than this (s): stop forwarding, failsafe_action'),
    ('failsafe_action', S, None, 'land | hold'),
    ('handback_action', S, None, 'land | hold: asked for when the companion cannot keep up or '
     'the telemetry is stale (hold: PX4 AUTO.LOITER, ArduPilot LOITER / ALT_HOLD)'),
    ('handback.enabled', B, None, 'real time: hand back when a bound below is passed'),
    ('handback.window_s', D, (0.0, 3600.0), 'the fractions are over this much time (s)'),
    ('handback.telemetry_gap_s', D, (0.0, 3600.0), 'no telemetry state for this long (s)'),
    ('handback.telemetry_lag_s', D, (0.0, 3600.0),
     'a state arriving this much (s) later behind the autopilot clock than the least lag seen'),
    ('handback.answer_late_s', D, (0.0, 3600.0),
     'a command later than this (s) after its odometry is a missed control period'),
    ('handback.missed_fraction', D, (0.0, 1.0), 'missed periods over the states of the window'),
    ('handback.lost_fraction', D, (0.0, 1.0),
     'autopilot messages lost in the window (MAVLink sequence numbers)'),
    ('handback.heartbeat_gap_s', D, (0.0, 3600.0), 'no autopilot heartbeat for this long (s)'),
    ('handback.min_samples', INT, (1, 1_000_000),
     'a fraction counts once its window holds this many samples'),
    ('heartbeat_period_s', D, None, 'companion HEARTBEAT period (s; type 18, autopilot 8)'),
    ('heartbeat_timeout_s', D, None,
     'no autopilot heartbeat this long (s, > 2 periods): link lost, streaming stops'),
    ('command_timeout_s', D, None, 'wait for COMMAND_ACK (s) before re-sending'),
    ('command_retries', INT, (0, 20), 're-sends of a COMMAND_LONG without COMMAND_ACK'),
    ('arm_on_start', B, None, 'arm as soon as the autopilot is found (never by default)'),
    ('offboard_on_start', B, None, 'request the offboard mode once the stream has run'),
    ('wait_for_subscribers', INT, (0, 100),
     'offboard_on_start waits for this many odom subscribers (controller, recorder)'),
    ('stamp_source', S, None, 'odom stamps: offboard (flight time, 0 when the mode is accepted; '
     'negative before) | ros (node clock)'),
    ('vehicle_file', S, None, "'' = config/vehicle.yaml: mass and gravity for the normalisation"),
    ('diagnostics_period_s', D, (0.01, 3600.0), '/diagnostics period (s)'),
    ('signing.key_file', S, None,
     "file with the 32-byte key (raw or 64 hex digits); '' = signing off"),
    ('signing.link_id', INT, (0, 255), 'MAVLink 2 signing link id of this companion'),
    ('lockstep', B, None, 'against a lockstep vehicle: sim time from the telemetry, /clock, '
     'the answered stamp in each setpoint'),
    ('setpoint.mode', S, None, 'attitude | rates | actuator (PX4 <= v1.13 only)'),
    ('setpoint.normalisation', S, None, 'hover: norm = hover_thrust * U1 / (m g) | '
     'max: norm = U1 / max_thrust_n'),
    ('setpoint.hover_thrust', D, (0.05, 0.95),
     "the autopilot's hover throttle (PX4 MPC_THR_HOVER, ArduPilot MOT_THST_HOVER)"),
    ('setpoint.max_thrust_n', D, None, 'normalisation max: thrust (N) of a normalised 1.0'),
    ('setpoint.thrust_min', D, (0.0, 1.0), 'lower clamp of the normalised thrust'),
    ('setpoint.thrust_max', D, (0.0, 1.0), 'upper clamp of the normalised thrust'),
    ('setpoint.max_torque_nm', DA, None, 'actuator mode: torque (N*m) of a normalised +-1, '
     'roll pitch yaw'),
    ('setpoint.rate_gain_per_s', DA, None,
     'rates mode: body rate (rad/s) per rad of attitude error, roll pitch yaw'),
    ('setpoint.max_rate_radps', DA, None, 'rates mode clamp (rad/s), roll pitch yaw'),
)


def parameter_descriptor(name: str, kind: int, bounds: tuple | None,
                         description: str) -> ParameterDescriptor:
    """Build the read-only descriptor of one :data:`PARAMETERS` entry (with its range, if any)."""
    descriptor = ParameterDescriptor(name=name, type=kind, description=description,
                                     read_only=True)
    if bounds is not None and kind == ParameterType.PARAMETER_INTEGER:
        descriptor.integer_range = integer_range(*bounds)
    elif bounds is not None:
        descriptor.floating_point_range = float_range(*bounds)
    return descriptor
