# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Building the setpoint messages the autopilot takes, from the controller's command (ENU/FLU).

The modes (attitude, rates, actuator: docs/SYSTEM_RULES.md#mavlink-bridge) and the normalisation
of thrust and torques (docs/HARDWARE.md, section 5); every value is clamped and checked finite.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError, ParamReader
from anfitsmc_ros.core.frames import quat_conjugate, quat_multiply, quat_normalize
from anfitsmc_ros.mavlink.frames import flu_to_frd, quat_enu_flu_to_ned_frd

MODES = ('attitude', 'rates', 'actuator')
NORMALISATIONS = ('hover', 'max')

#: type_mask of each SET_ATTITUDE_TARGET mode (the bits say what the autopilot must ignore).
TYPE_MASK_ATTITUDE = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                      | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                      | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
TYPE_MASK_RATES = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
#: SET_ACTUATOR_CONTROL_TARGET group of the flight controls (roll, pitch, yaw, thrust).
ACTUATOR_GROUP_FLIGHT = 0

_IDENTITY_Q = np.array([1.0, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class SetpointConfig:
    """How commands become setpoints (the ``setpoint`` section of config/mavlink_bridge.yaml)."""

    mode: str = 'attitude'
    normalisation: str = 'hover'
    hover_thrust: float = 0.5             # normalised thrust that holds hover (MPC_THR_HOVER)
    mass_kg: float = 2.0
    gravity_mps2: float = 9.81
    max_thrust_n: float = 60.0            # thrust that maps to 1 with normalisation 'max'
    thrust_min: float = 0.0               # clamp range of the normalised thrust
    thrust_max: float = 1.0
    max_torque_nm: tuple = (1.0, 1.0, 0.2)       # roll, pitch, yaw torque that maps to +-1
    rate_gain_per_s: tuple = (6.0, 6.0, 4.0)     # rates mode: rate = gain * attitude error
    max_rate_radps: tuple = (3.5, 3.5, 2.0)      # rates mode clamp, FRD roll, pitch, yaw

    @classmethod
    def from_params(cls, params: dict, mass_kg: float, gravity_mps2: float,
                    source: str = '<mavlink_bridge>') -> 'SetpointConfig':
        """Validate the ``setpoint`` mapping; ConfigError names the key and the rule."""
        read = ParamReader({f'setpoint.{k}': v for k, v in params.items()}, source,
                           {'setpoint.mode': 'attitude', 'setpoint.normalisation': 'hover'})
        mode = read.choice('setpoint.mode', MODES)
        normalisation = read.choice('setpoint.normalisation', NORMALISATIONS)
        thrust_min = read.number('setpoint.thrust_min', minimum=0.0, maximum=1.0)
        thrust_max = read.number('setpoint.thrust_max', minimum=0.0, maximum=1.0)
        if thrust_max <= thrust_min:
            raise ConfigError(source, 'setpoint.thrust_max', 'must be > setpoint.thrust_min')
        return cls(
            mode=mode, normalisation=normalisation,
            hover_thrust=read.number('setpoint.hover_thrust', minimum=0.05, maximum=0.95),
            mass_kg=float(mass_kg), gravity_mps2=float(gravity_mps2),
            max_thrust_n=read.number('setpoint.max_thrust_n', positive=True),
            thrust_min=thrust_min, thrust_max=thrust_max,
            max_torque_nm=read.vector('setpoint.max_torque_nm', 3, positive=True),
            rate_gain_per_s=read.vector('setpoint.rate_gain_per_s', 3, minimum=0.0),
            max_rate_radps=read.vector('setpoint.max_rate_radps', 3, positive=True),
        )


def _finite(name: str, values) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name} is not finite: {array!r}')
    return array


def normalise_thrust(thrust_n: float, config: SetpointConfig) -> float:
    """Normalise collective thrust (N) for the autopilot, clamped to the config range."""
    thrust_n = float(_finite('thrust', thrust_n))
    if config.normalisation == 'hover':
        norm = config.hover_thrust * thrust_n / (config.mass_kg * config.gravity_mps2)
    else:
        norm = thrust_n / config.max_thrust_n
    return min(max(norm, config.thrust_min), config.thrust_max)


def normalise_torque_frd(torque_flu_nm: np.ndarray, config: SetpointConfig) -> np.ndarray:
    """Body torques (N*m, FLU) -> normalised FRD torques, each clamped to [-1, 1]."""
    torque_frd = flu_to_frd(_finite('torque', torque_flu_nm))
    return np.clip(torque_frd / np.asarray(config.max_torque_nm), -1.0, 1.0)


def attitude_error_flu(q_current: np.ndarray, q_desired: np.ndarray) -> np.ndarray:
    """Rotation vector (rad, body FLU) that turns the current attitude into the desired one."""
    q_err = quat_multiply(quat_conjugate(quat_normalize(q_current)), quat_normalize(q_desired))
    if q_err[0] < 0.0:          # the short way round
        q_err = -q_err
    sin_half = float(np.linalg.norm(q_err[1:]))
    if sin_half < 1e-12:
        return np.zeros(3)
    angle = 2.0 * math.atan2(sin_half, q_err[0])
    return q_err[1:] / sin_half * angle


def rates_setpoint_frd(q_current: np.ndarray, q_desired: np.ndarray,
                       config: SetpointConfig) -> np.ndarray:
    """Body-rate setpoint (rad/s, FRD) of the rates mode, clamped per axis."""
    error = attitude_error_flu(_finite('current attitude', q_current),
                               _finite('desired attitude', q_desired))
    rates_frd = flu_to_frd(np.asarray(config.rate_gain_per_s) * error)
    limit = np.asarray(config.max_rate_radps)
    return np.clip(rates_frd, -limit, limit)


def attitude_target(q_desired_enu_flu: np.ndarray, thrust_n: float, config: SetpointConfig,
                    time_boot_ms: int, target_system: int, target_component: int,
                    q_current_enu_flu: np.ndarray | None = None
                    ) -> mavlink.MAVLink_set_attitude_target_message:
    """SET_ATTITUDE_TARGET for the ``attitude`` or ``rates`` mode.

    ``q_current_enu_flu`` (the last telemetry attitude) is needed by the rates mode only.
    Raises ValueError for a non-finite input or a rates request without a current attitude.
    """
    thrust = normalise_thrust(thrust_n, config)
    if config.mode == 'attitude':
        q_ned = quat_enu_flu_to_ned_frd(_finite('desired attitude', q_desired_enu_flu))
        rates = np.zeros(3)
        mask = TYPE_MASK_ATTITUDE
    elif config.mode == 'rates':
        if q_current_enu_flu is None:
            raise ValueError('rates mode needs the vehicle attitude: no telemetry yet')
        q_ned = _IDENTITY_Q
        rates = rates_setpoint_frd(q_current_enu_flu, q_desired_enu_flu, config)
        mask = TYPE_MASK_RATES
    else:
        raise ValueError(f'SET_ATTITUDE_TARGET is not used in mode {config.mode!r}')
    return mavlink.MAVLink_set_attitude_target_message(
        int(time_boot_ms) & 0xFFFFFFFF, int(target_system), int(target_component), mask,
        [float(v) for v in q_ned], float(rates[0]), float(rates[1]), float(rates[2]),
        float(thrust))


def actuator_target(thrust_n: float, torque_flu_nm: np.ndarray, config: SetpointConfig,
                    time_usec: int, target_system: int, target_component: int
                    ) -> mavlink.MAVLink_set_actuator_control_target_message:
    """SET_ACTUATOR_CONTROL_TARGET group 0: ``[roll, pitch, yaw, thrust, 0, 0, 0, 0]``."""
    torque = normalise_torque_frd(torque_flu_nm, config)
    thrust = normalise_thrust(thrust_n, config)
    controls = [float(torque[0]), float(torque[1]), float(torque[2]), float(thrust),
                0.0, 0.0, 0.0, 0.0]
    return mavlink.MAVLink_set_actuator_control_target_message(
        int(time_usec), ACTUATOR_GROUP_FLIGHT, int(target_system), int(target_component), controls)


def build_setpoint(config: SetpointConfig, thrust_n: float, torque_flu_nm: np.ndarray,
                   q_desired_enu_flu: np.ndarray, time_us: int, target_system: int,
                   target_component: int, q_current_enu_flu: np.ndarray | None = None):
    """Build the message of the configured mode for one controller command."""
    if config.mode == 'actuator':
        return actuator_target(thrust_n, torque_flu_nm, config, time_us, target_system,
                               target_component)
    return attitude_target(q_desired_enu_flu, thrust_n, config, time_us // 1000, target_system,
                           target_component, q_current_enu_flu)
