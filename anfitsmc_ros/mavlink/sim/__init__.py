# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""A simulated vehicle behind a MAVLink endpoint: the rigid-body plant with its own autopilot.

The plant is ``core.plant`` (rigid-body model, the scenario's disturbances and faults). In front
of it sits a small autopilot that keeps the rules a companion computer meets on real firmware:

PX4 profile (HEARTBEAT autopilot 12, custom_mode = main << 16 | sub << 24)
    - OFFBOARD is accepted (MAV_CMD_DO_SET_MODE 1/6) only after setpoints have streamed for
      ``offboard_stream_s`` (else MAV_RESULT_TEMPORARILY_REJECTED, as PX4's commander does).
    - In OFFBOARD, no setpoint for ``offboard_loss_timeout_s`` (COM_OF_LOSS_T) -> the
      ``offboard_loss_action`` (COM_OBL_RC_ACT): AUTO.LAND or AUTO.LOITER, with a STATUSTEXT.
    - SET_ATTITUDE_TARGET (attitude or rates by type_mask) and SET_ACTUATOR_CONTROL_TARGET
      group 0 (normalised FRD torques + thrust, applied as torques).
ArduPilot profile (autopilot 3, custom_mode = Copter mode number)
    - GUIDED (4) and GUIDED_NOGPS (20) accept SET_ATTITUDE_TARGET; ``thrust`` is a thrust only
      with GUID_OPTIONS bit 3 (value 8), else a climb rate (0.5 = hold altitude).
    - ATC_ANGLE_BOOST: the thrust is divided by cos(tilt) (bounded) when it is on.
    - GUID_TIMEOUT: without an attitude target for that long the vehicle levels and holds its
      altitude. SET_ACTUATOR_CONTROL_TARGET is not supported (ignored).
    - PARAM_REQUEST_READ of GUID_OPTIONS and ATC_ANGLE_BOOST is answered with PARAM_VALUE.

Both: arming only on MAV_CMD_COMPONENT_ARM_DISARM; every command answered with COMMAND_ACK
addressed to its sender; telemetry (LOCAL_POSITION_NED, ATTITUDE_QUATERNION, ODOMETRY) at the
rates of MAV_CMD_SET_MESSAGE_INTERVAL; optional MAVLink 2 signing. The wire goes through
:class:`~anfitsmc_ros.mavlink.endpoint.Endpoint` (signatures checked first, one datagram at a
time, one UDP peer). No legal message stops it: NaN parameters read as "unused", infinite or
huge ones are refused, and an exception in a handler is counted (``handler_errors``) and
reported (``on_event``, a JSON line on stdout by default). Until it is armed the vehicle is held
at the scenario's initial state (as on a stand); its own position hold flies every non-offboard
mode, LAND descends and disarms on the ground.

Modules: :mod:`.config` (SimConfig), :mod:`.vehicle` (VehicleSim: connection, failsafe, the
period), :mod:`.commanding` (setpoints, commands, arming, modes), :mod:`.control` (the
autopilot's loops), :mod:`.mixing` (the firmware's motor mixing), :mod:`.telemetry` (what it
sends). The command line is :mod:`anfitsmc_ros.mavlink.vehicle_sim`.
"""
from anfitsmc_ros.mavlink.sim.config import TELEMETRY_IDS, SimConfig
from anfitsmc_ros.mavlink.sim.vehicle import VehicleSim

__all__ = ['SimConfig', 'VehicleSim', 'TELEMETRY_IDS']
