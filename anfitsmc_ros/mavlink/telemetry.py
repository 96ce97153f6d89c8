# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Autopilot telemetry (NED/FRD) -> ``core.types.VehicleState`` (ENU/FLU).

From LOCAL_POSITION_NED + ATTITUDE_QUATERNION (with the position's age, :class:`PartAges`) or
from ODOMETRY; which frames are taken and what is rejected: docs/HARDWARE.md, section 5.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.frames import quat_to_rotation_matrix
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.mavlink.frames import frd_to_flu, ned_to_enu, quat_ned_frd_to_enu_flu

SOURCES = ('local_position', 'odometry')
_WORLD_FRAMES = (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_FRD)
_BODY_FRAMES = (mavlink.MAV_FRAME_BODY_FRD,)

#: Message ids to request for each source (SET_MESSAGE_INTERVAL).
SOURCE_MESSAGES = {
    'local_position': (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                       mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION),
    'odometry': (mavlink.MAVLINK_MSG_ID_ODOMETRY,),
}


class TelemetryError(ValueError):
    """A telemetry message that cannot become a state (the message says why)."""


@dataclass(frozen=True)
class PartAges:
    """How old each part of the last state is (s) at the stamp of the message completing it.

    On the autopilot's own clock (``time_boot_ms`` / ``time_usec``), so neither the link's
    delay nor the companion's load changes it: ``attitude_s`` is 0 (the attitude completes a
    state), ``position_s`` is how long before it the position and velocity were measured.
    An ODOMETRY carries both parts at once: both 0.
    """

    attitude_s: float = 0.0
    position_s: float = 0.0

    def oldest(self) -> tuple[str, float]:
        """(part name, age in s) of the older part."""
        if self.position_s > self.attitude_s:
            return 'position/velocity (LOCAL_POSITION_NED)', self.position_s
        return 'attitude', self.attitude_s


def odometry_to_state(msg) -> VehicleState:
    """VehicleState (ENU/FLU) of an ODOMETRY message; raises TelemetryError naming the problem."""
    if msg.frame_id not in _WORLD_FRAMES:
        raise TelemetryError(f'ODOMETRY frame_id {msg.frame_id} is not a local NED/FRD frame')
    q_enu = _quaternion(msg.q, 'ODOMETRY.q')
    velocity = _finite(np.array([msg.vx, msg.vy, msg.vz]), 'ODOMETRY velocity')
    if msg.child_frame_id in _BODY_FRAMES:
        velocity_enu = quat_to_rotation_matrix(q_enu) @ frd_to_flu(velocity)
    elif msg.child_frame_id in _WORLD_FRAMES:
        velocity_enu = ned_to_enu(velocity)
    else:
        raise TelemetryError(f'ODOMETRY child_frame_id {msg.child_frame_id} is neither '
                             'MAV_FRAME_BODY_FRD nor a local frame')
    return VehicleState(
        position_m=ned_to_enu(_finite(np.array([msg.x, msg.y, msg.z]), 'ODOMETRY position')),
        velocity_mps=velocity_enu,
        quaternion_wxyz=q_enu,
        body_rates_radps=frd_to_flu(_finite(
            np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed]), 'ODOMETRY body rates')),
    )


def _finite(values: np.ndarray, name: str) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(values)):
        raise TelemetryError(f'{name} is not finite: {values.tolist()}')
    return values


def _quaternion(values, name: str) -> np.ndarray:
    q = _finite(np.asarray(values, dtype=float), name)
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > 1e-2:
        raise TelemetryError(f'{name} is not a unit quaternion (norm {norm:.4f})')
    return quat_ned_frd_to_enu_flu(q)


class TelemetryAssembler:
    """Turns the telemetry stream into states; one instance per link.

    Parameters
    ----------
    source : str
        ``'local_position'`` or ``'odometry'`` (see the module docstring).
    """

    def __init__(self, source: str = 'local_position'):
        if source not in SOURCES:
            raise ValueError(f'telemetry source must be one of {SOURCES}, got {source!r}')
        self.source = source
        self.rejected = 0               # messages that could not become a state
        self.last_error = ''
        self.state: VehicleState | None = None
        #: the autopilot's stamp (us since boot) of the message that completed ``state``
        self.stamp_us: int | None = None
        #: how old each part of ``state`` is (autopilot clock)
        self.ages = PartAges()
        self._position_ned: np.ndarray | None = None
        self._velocity_ned: np.ndarray | None = None
        self._position_ms: int | None = None

    def update(self, msg) -> VehicleState | None:
        """Feed one message; returns a new state when this message completes one."""
        kind = msg.get_type()
        try:
            if self.source == 'odometry':
                if kind != 'ODOMETRY':
                    return None
                state = odometry_to_state(msg)
                stamp_us = int(msg.time_usec)
                ages = PartAges()
            elif kind == 'LOCAL_POSITION_NED':
                # Both checked before either is kept: a position never pairs with an older
                # velocity.
                position = _finite(np.array([msg.x, msg.y, msg.z]), 'LOCAL_POSITION_NED position')
                velocity = _finite(np.array([msg.vx, msg.vy, msg.vz]),
                                   'LOCAL_POSITION_NED velocity')
                self._position_ned, self._velocity_ned = position, velocity
                self._position_ms = int(msg.time_boot_ms)
                return None
            elif kind == 'ATTITUDE_QUATERNION':
                if self._position_ned is None:
                    return None
                q_enu = _quaternion([msg.q1, msg.q2, msg.q3, msg.q4], 'ATTITUDE_QUATERNION')
                rates = _finite(np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed]),
                                'ATTITUDE_QUATERNION body rates')
                state = VehicleState(position_m=ned_to_enu(self._position_ned),
                                     velocity_mps=ned_to_enu(self._velocity_ned),
                                     quaternion_wxyz=q_enu, body_rates_radps=frd_to_flu(rates))
                stamp_us = int(msg.time_boot_ms) * 1000
                # A position stamped after the attitude is no older than it: age 0.
                ages = PartAges(position_s=max(int(msg.time_boot_ms) - self._position_ms, 0)
                                * 1e-3)
            else:
                return None
        except TelemetryError as err:
            self.rejected += 1
            self.last_error = str(err)
            return None
        self.state, self.stamp_us, self.ages = state, stamp_us, ages
        return state
