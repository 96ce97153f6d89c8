# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The companion link's settings: :class:`LinkConfig`, validated from the bridge's parameters."""
from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError, ParamReader, dataclass_defaults
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.endpoint import parse_udp_address
from anfitsmc_ros.mavlink.failsafe import HandbackBounds
from anfitsmc_ros.mavlink.setpoints import SetpointConfig
from anfitsmc_ros.mavlink.telemetry import SOURCES

FAILSAFE_ACTIONS = ('land', 'hold')
AUTOPILOTS = ('auto', modes.PX4, modes.ARDUPILOT)


@dataclass(frozen=True)
class LinkConfig:
    """Validated link settings (config/mavlink_bridge.yaml, see its comments for units)."""

    connection: str
    peer_address: str = ''               # udpin: the one peer (HOST:PORT); '' = first valid
    baud: int = 921600
    system_id: int = 0                   # 0: take it from the first autopilot heartbeat
    autopilot_component_id: int = 1
    component_id: int = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
    autopilot: str = 'auto'
    ardupilot_mode: str = 'guided'
    telemetry_source: str = 'local_position'
    telemetry_rate_hz: float = 250.0
    telemetry_max_age_s: float = 0.1     # a state's position older than its attitude by this
    stream_before_mode_s: float = 1.2
    mode_attempts: int = 3
    setpoint_timeout_s: float = 0.3
    failsafe_action: str = 'land'
    handback_action: str = 'hold'        # when the companion cannot keep up (failsafe.py)
    heartbeat_period_s: float = 1.0
    heartbeat_timeout_s: float = 5.0
    command_timeout_s: float = 0.5
    command_retries: int = 3
    signing_key_file: str = ''
    signing_link_id: int = 1
    arm_on_start: bool = False
    offboard_on_start: bool = False
    check_guid_options: bool = True       # ArduPilot: refuse GUIDED unless GUID_OPTIONS bit 3
    setpoint: SetpointConfig = field(default_factory=SetpointConfig)
    handback: HandbackBounds = field(default_factory=HandbackBounds)

    @classmethod
    def from_params(cls, params: dict, mass_kg: float, gravity_mps2: float,
                    source: str = '<mavlink_bridge>') -> 'LinkConfig':
        """Validate the bridge's parameters (nested as in the param file)."""
        read = ParamReader(params, source, {**dataclass_defaults(cls), 'connection': ''})
        connection = read.text('connection', 'must be a pymavlink connection string '
                               '(/dev/ttyAMA0, udpin:127.0.0.1:14540, udpout:HOST:PORT, '
                               'tcp:HOST:PORT)', allow_empty=False)
        # signing.* is nested in the param file: read it with its dotted names in errors.
        signing = ParamReader(
            {f'signing.{k}': v for k, v in params.get('signing', {}).items()}, source,
            {'signing.key_file': cls.signing_key_file, 'signing.link_id': cls.signing_link_id})
        key_file = signing.text('signing.key_file', 'must be a file path (or empty: off)')
        link_id = signing.integer('signing.link_id', 0, 255)
        heartbeat_period = read.number('heartbeat_period_s', positive=True)
        heartbeat_timeout = read.number('heartbeat_timeout_s', positive=True)
        if heartbeat_timeout <= 2 * heartbeat_period:
            raise ConfigError(source, 'heartbeat_timeout_s', 'must exceed two heartbeat periods')
        peer_address = read.text('peer_address', 'must be HOST:PORT (udpin only) or empty')
        if peer_address:
            try:
                parse_udp_address(peer_address)
            except ValueError as err:
                raise ConfigError(source, 'peer_address', f'must be HOST:PORT ({err})') from err
            if not connection.startswith('udpin:'):
                raise ConfigError(source, 'peer_address', 'applies to udpin connections only')
        return cls(
            connection=connection,
            peer_address=peer_address,
            baud=read.integer('baud', 1200, 12_000_000),
            system_id=read.integer('system_id', 0, 255),
            autopilot_component_id=read.integer('autopilot_component_id', 0, 255),
            component_id=read.integer('component_id', 1, 255),
            autopilot=read.choice('autopilot', AUTOPILOTS),
            ardupilot_mode=read.choice('ardupilot_mode', tuple(modes.APM_OFFBOARD_MODES)),
            telemetry_source=read.choice('telemetry_source', SOURCES),
            telemetry_rate_hz=read.number('telemetry_rate_hz', positive=True, maximum=1000.0),
            telemetry_max_age_s=read.number('telemetry_max_age_s', positive=True,
                                            maximum=60.0),
            stream_before_mode_s=read.number('stream_before_mode_s', minimum=0.0),
            mode_attempts=read.integer('mode_attempts', 1, 100),
            setpoint_timeout_s=read.number('setpoint_timeout_s', positive=True),
            failsafe_action=read.choice('failsafe_action', FAILSAFE_ACTIONS),
            handback_action=read.choice('handback_action', FAILSAFE_ACTIONS),
            heartbeat_period_s=heartbeat_period,
            heartbeat_timeout_s=heartbeat_timeout,
            command_timeout_s=read.number('command_timeout_s', positive=True),
            command_retries=read.integer('command_retries', 0, 20),
            signing_key_file=key_file,
            signing_link_id=link_id,
            arm_on_start=read.flag('arm_on_start'),
            offboard_on_start=read.flag('offboard_on_start'),
            check_guid_options=read.flag('check_guid_options'),
            setpoint=SetpointConfig.from_params(params.get('setpoint', {}), mass_kg, gravity_mps2,
                                                source),
            handback=HandbackBounds.from_params(params.get('handback', {}), source),
        )
