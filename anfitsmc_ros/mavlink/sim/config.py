"""The simulated vehicle's settings: :class:`SimConfig` (config/vehicle_sim.yaml)."""
from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError, ParamReader, dataclass_defaults
from anfitsmc_ros.mavlink import modes

#: The telemetry the vehicle streams, in the order it sends them (position before attitude).
TELEMETRY_IDS = {'LOCAL_POSITION_NED': mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                 'ATTITUDE_QUATERNION': mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                 'ODOMETRY': mavlink.MAVLINK_MSG_ID_ODOMETRY}


@dataclass
class SimConfig:
    """The simulated vehicle's settings (config/vehicle_sim.yaml documents each one)."""

    connection: str = 'udpin:127.0.0.1:14540'
    peer_address: str = ''
    peer_timeout_s: float = 3.0
    profile: str = modes.PX4
    system_id: int = 1
    component_id: int = 1
    scenario: str = 'hover'
    rate_hz: float = 250.0
    heartbeat_period_s: float = 1.0
    #: LOCAL_POSITION_NED, ATTITUDE_QUATERNION, ODOMETRY
    telemetry_rates_hz: tuple = (50.0, 50.0, 0.0)
    odometry_child_frame: str = 'body_frd'
    offboard_stream_s: float = 1.0
    offboard_loss_timeout_s: float = 1.0
    offboard_loss_action: str = 'land'
    hover_thrust: float = 0.5
    max_torque_nm: tuple = (1.0, 1.0, 0.2)
    attitude_gain_per_s: tuple = (10.0, 10.0, 5.0)
    rate_gain_per_s: tuple = (40.0, 40.0, 20.0)
    max_rate_radps: tuple = (6.0, 6.0, 3.0)
    position_gain_per_s2: tuple = (2.0, 2.0, 4.0)
    velocity_gain_per_s: tuple = (2.5, 2.5, 3.5)
    max_tilt_rad: float = 0.6
    land_speed_mps: float = 0.7
    ground_z_m: float = 0.0
    guid_options: int = modes.GUID_OPTIONS_THRUST
    guid_timeout_s: float = 3.0
    angle_boost: bool = False
    climb_rate_up_mps: float = 2.5
    climb_rate_down_mps: float = 1.5
    signing_key_file: str = ''

    @classmethod
    def from_params(cls, params: dict, source: str = '<vehicle_sim>') -> 'SimConfig':
        """Validate the sim's parameters; ConfigError names the key and the rule."""
        defaults = dataclass_defaults(cls)
        read = ParamReader({k: v for k, v in params.items() if k != 'telemetry_rates_hz'},
                           source, defaults)
        rates = params.get('telemetry_rates_hz', {})
        if not isinstance(rates, dict) or set(rates) - set(TELEMETRY_IDS):
            raise ConfigError(source, 'telemetry_rates_hz',
                              f'must map some of {tuple(TELEMETRY_IDS)} to rates (Hz)')
        rate = ParamReader(rates, source, dict(zip(TELEMETRY_IDS, defaults['telemetry_rates_hz'])))
        return cls(
            connection=read.text('connection', 'must be a pymavlink connection string',
                                 allow_empty=False),
            peer_address=read.text('peer_address', 'must be HOST:PORT (udpin only) or empty'),
            peer_timeout_s=read.number('peer_timeout_s', positive=True),
            profile=read.choice('profile', modes.PROFILES),
            system_id=read.integer('system_id', 1, 255),
            component_id=read.integer('component_id', 1, 255),
            scenario=read.text('scenario', 'must be a scenario name or file'),
            rate_hz=read.number('rate_hz', positive=True, maximum=2000.0),
            heartbeat_period_s=read.number('heartbeat_period_s', positive=True),
            telemetry_rates_hz=tuple(rate.number(k, minimum=0.0, maximum=1000.0)
                                     for k in TELEMETRY_IDS),
            odometry_child_frame=read.choice('odometry_child_frame', ('body_frd', 'local_ned')),
            offboard_stream_s=read.number('offboard_stream_s', minimum=0.0),
            offboard_loss_timeout_s=read.number('offboard_loss_timeout_s', positive=True),
            offboard_loss_action=read.choice('offboard_loss_action', ('land', 'hold')),
            hover_thrust=read.number('hover_thrust', minimum=0.05, maximum=0.95),
            max_torque_nm=read.vector('max_torque_nm', 3, positive=True),
            attitude_gain_per_s=read.vector('attitude_gain_per_s', 3, minimum=0.0),
            rate_gain_per_s=read.vector('rate_gain_per_s', 3, minimum=0.0),
            max_rate_radps=read.vector('max_rate_radps', 3, positive=True),
            position_gain_per_s2=read.vector('position_gain_per_s2', 3, minimum=0.0),
            velocity_gain_per_s=read.vector('velocity_gain_per_s', 3, minimum=0.0),
            max_tilt_rad=read.number('max_tilt_rad', positive=True, maximum=1.2),
            land_speed_mps=read.number('land_speed_mps', positive=True),
            ground_z_m=read.number('ground_z_m'),
            guid_options=read.integer('guid_options', 0, 0xFFFF),
            guid_timeout_s=read.number('guid_timeout_s', positive=True),
            angle_boost=read.flag('angle_boost'),
            climb_rate_up_mps=read.number('climb_rate_up_mps', positive=True),
            climb_rate_down_mps=read.number('climb_rate_down_mps', positive=True),
            signing_key_file=read.text('signing_key_file', 'must be a file path (or empty: off)'),
        )
