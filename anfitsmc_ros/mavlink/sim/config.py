# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated vehicle's settings: :class:`SimConfig` (config/vehicle_sim.yaml).

The inner loops' gains are the firmware's own parameters, under their firmware names and in the
firmware's units (:data:`PX4_DEFAULTS`, :data:`ARDUPILOT_DEFAULTS`: the published defaults), so a
parameter dump of a real vehicle can be pasted into ``config/vehicle_sim.yaml``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega

from anfitsmc_ros.core.config import ConfigError, ParamReader, dataclass_defaults
from anfitsmc_ros.mavlink import modes

#: The messages the vehicle can stream, in the order it sends them when several are due at once
#: (position before attitude: the bridge pairs each attitude with the latest position).
#: EKF_STATUS_REPORT is ArduPilot's own (its dialect); the others are common messages.
TELEMETRY_IDS = {name: getattr(ardupilotmega, f'MAVLINK_MSG_ID_{name}') for name in (
    'SYS_STATUS', 'GPS_RAW_INT', 'EKF_STATUS_REPORT', 'EXTENDED_SYS_STATE', 'HOME_POSITION',
    'BATTERY_STATUS', 'VFR_HUD', 'GLOBAL_POSITION_INT',
    'LOCAL_POSITION_NED', 'ODOMETRY', 'ATTITUDE', 'ATTITUDE_QUATERNION')}

#: PX4 mc_att_control and mc_rate_control (v1.14+ defaults; gains in normalised torque per
#: rad/s, rate limits in deg/s, cutoffs in Hz). IMU_DGYRO_CUTOFF filters the measured angular
#: acceleration the D term acts on (PX4's vehicle_angular_velocity).
PX4_DEFAULTS = {
    'MC_ROLL_P': 6.5, 'MC_PITCH_P': 6.5, 'MC_YAW_P': 2.8, 'MC_YAW_WEIGHT': 0.4,
    'MC_ROLLRATE_MAX': 220.0, 'MC_PITCHRATE_MAX': 220.0, 'MC_YAWRATE_MAX': 200.0,
    'MC_ROLLRATE_P': 0.15, 'MC_ROLLRATE_I': 0.2, 'MC_ROLLRATE_D': 0.003,
    'MC_ROLLRATE_FF': 0.0, 'MC_ROLLRATE_K': 1.0, 'MC_RR_INT_LIM': 0.3,
    'MC_PITCHRATE_P': 0.15, 'MC_PITCHRATE_I': 0.2, 'MC_PITCHRATE_D': 0.003,
    'MC_PITCHRATE_FF': 0.0, 'MC_PITCHRATE_K': 1.0, 'MC_PR_INT_LIM': 0.3,
    'MC_YAWRATE_P': 0.2, 'MC_YAWRATE_I': 0.1, 'MC_YAWRATE_D': 0.0,
    'MC_YAWRATE_FF': 0.0, 'MC_YAWRATE_K': 1.0, 'MC_YR_INT_LIM': 0.3,
    'MC_YAW_TQ_CUTOFF': 2.0, 'IMU_DGYRO_CUTOFF': 30.0,
}
#: ArduPilot Copter AC_AttitudeControl_Multi (4.5 defaults; angle P in 1/s, accelerations in
#: cdeg/s^2 (0: no limit), rate limits in deg/s (0: none), ATC_INPUT_TC in s, rate PID in
#: normalised motor output per rad/s, filters in Hz (0: off)).
ARDUPILOT_DEFAULTS = {
    'ATC_ANG_RLL_P': 4.5, 'ATC_ANG_PIT_P': 4.5, 'ATC_ANG_YAW_P': 4.5,
    'ATC_ACCEL_R_MAX': 110000.0, 'ATC_ACCEL_P_MAX': 110000.0, 'ATC_ACCEL_Y_MAX': 27000.0,
    'ATC_RATE_R_MAX': 0.0, 'ATC_RATE_P_MAX': 0.0, 'ATC_RATE_Y_MAX': 0.0,
    'ATC_INPUT_TC': 0.15, 'ATC_RATE_FF_ENAB': 1.0,
    'ATC_RAT_RLL_P': 0.135, 'ATC_RAT_RLL_I': 0.135, 'ATC_RAT_RLL_D': 0.0036,
    'ATC_RAT_RLL_FF': 0.0, 'ATC_RAT_RLL_IMAX': 0.5,
    'ATC_RAT_RLL_FLTT': 20.0, 'ATC_RAT_RLL_FLTE': 0.0, 'ATC_RAT_RLL_FLTD': 20.0,
    'ATC_RAT_PIT_P': 0.135, 'ATC_RAT_PIT_I': 0.135, 'ATC_RAT_PIT_D': 0.0036,
    'ATC_RAT_PIT_FF': 0.0, 'ATC_RAT_PIT_IMAX': 0.5,
    'ATC_RAT_PIT_FLTT': 20.0, 'ATC_RAT_PIT_FLTE': 0.0, 'ATC_RAT_PIT_FLTD': 20.0,
    'ATC_RAT_YAW_P': 0.18, 'ATC_RAT_YAW_I': 0.018, 'ATC_RAT_YAW_D': 0.0,
    'ATC_RAT_YAW_FF': 0.0, 'ATC_RAT_YAW_IMAX': 0.5,
    'ATC_RAT_YAW_FLTT': 20.0, 'ATC_RAT_YAW_FLTE': 2.5, 'ATC_RAT_YAW_FLTD': 20.0,
}
#: Parameters that are weights or switches in [0, 1]; every other one is >= 0 (gains, limits).
_UNIT_INTERVAL = ('MC_YAW_WEIGHT', 'ATC_RATE_FF_ENAB')


def _firmware_params(params: dict, key: str, defaults: dict, source: str) -> dict:
    """``params[key]`` (a mapping of firmware parameter names) over ``defaults``, checked."""
    given = params.get(key, {})
    if not isinstance(given, dict) or set(given) - set(defaults):
        unknown = sorted(set(given) - set(defaults)) if isinstance(given, dict) else given
        raise ConfigError(source, key, f'must map firmware parameter names ({len(defaults)} '
                          f'known) to numbers; unknown: {unknown}')
    read = ParamReader(given, source, defaults)
    return {name: read.number(name, minimum=0.0,
                              maximum=1.0 if name in _UNIT_INTERVAL else None)
            for name in defaults}


@dataclass
class SimConfig:
    """The simulated vehicle's settings (config/vehicle_sim.yaml documents each one)."""

    # Sends to the bridge's listening port, as PX4 SITL does (config/vehicle_sim.yaml).
    connection: str = 'udpout:127.0.0.1:14540'
    peer_address: str = ''
    peer_timeout_s: float = 3.0
    profile: str = modes.PX4
    system_id: int = 1
    component_id: int = 1
    scenario: str = 'hover'
    rate_hz: float = 250.0
    heartbeat_period_s: float = 1.0
    #: (message name, Hz) pairs that replace the firmware's default rate (0 = off); the
    #: defaults are in :mod:`.streams`
    telemetry_rates_hz: tuple = ()
    odometry_child_frame: str = 'body_frd'
    offboard_stream_s: float = 1.0
    offboard_loss_timeout_s: float = 1.0
    offboard_loss_action: str = 'land'
    hover_thrust: float = 0.5
    max_torque_nm: tuple = (1.0, 1.0, 0.2)
    #: PX4 inner-loop parameters by firmware name (:data:`PX4_DEFAULTS`)
    px4: dict = field(default_factory=lambda: dict(PX4_DEFAULTS))
    #: ArduPilot inner-loop parameters by firmware name (:data:`ARDUPILOT_DEFAULTS`)
    ardupilot: dict = field(default_factory=lambda: dict(ARDUPILOT_DEFAULTS))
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
    #: Geodetic origin of the local ENU frame, also the home position (deg, deg, m AMSL)
    home_lat_deg: float = 47.397742
    home_lon_deg: float = 8.545594
    home_alt_m: float = 488.0
    #: The battery: cells in series, capacity, current drawn while armed (a constant)
    battery_cells: int = 4
    battery_capacity_mah: float = 5000.0
    battery_current_a: float = 15.0
    #: RTL climbs to this height above home (if lower) before it returns and lands (m)
    rtl_altitude_m: float = 10.0
    #: False: no position estimate (no GPS / vision): position modes are refused
    position_estimate: bool = True

    @classmethod
    def from_params(cls, params: dict, source: str = '<vehicle_sim>') -> 'SimConfig':
        """Validate the sim's parameters; ConfigError names the key and the rule."""
        defaults = dataclass_defaults(cls)
        nested = ('telemetry_rates_hz', 'px4', 'ardupilot')
        read = ParamReader({k: v for k, v in params.items() if k not in nested},
                           source, defaults)
        rates = params.get('telemetry_rates_hz', {})
        if not isinstance(rates, dict) or set(rates) - set(TELEMETRY_IDS):
            raise ConfigError(source, 'telemetry_rates_hz',
                              f'must map some of {tuple(TELEMETRY_IDS)} to rates (Hz)')
        rate = ParamReader(rates, source, {})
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
            telemetry_rates_hz=tuple((k, rate.number(k, minimum=0.0, maximum=1000.0))
                                     for k in TELEMETRY_IDS if k in rates),
            odometry_child_frame=read.choice('odometry_child_frame', ('body_frd', 'local_ned')),
            offboard_stream_s=read.number('offboard_stream_s', minimum=0.0),
            offboard_loss_timeout_s=read.number('offboard_loss_timeout_s', positive=True),
            offboard_loss_action=read.choice('offboard_loss_action', ('land', 'hold')),
            hover_thrust=read.number('hover_thrust', minimum=0.05, maximum=0.95),
            max_torque_nm=read.vector('max_torque_nm', 3, positive=True),
            px4=_firmware_params(params, 'px4', PX4_DEFAULTS, source),
            ardupilot=_firmware_params(params, 'ardupilot', ARDUPILOT_DEFAULTS, source),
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
            home_lat_deg=read.number('home_lat_deg', minimum=-90.0, maximum=90.0),
            home_lon_deg=read.number('home_lon_deg', minimum=-180.0, maximum=180.0),
            home_alt_m=read.number('home_alt_m', minimum=-1000.0, maximum=10000.0),
            battery_cells=read.integer('battery_cells', 1, 14),
            battery_capacity_mah=read.number('battery_capacity_mah', positive=True),
            battery_current_a=read.number('battery_current_a', minimum=0.0, maximum=500.0),
            rtl_altitude_m=read.number('rtl_altitude_m', positive=True, maximum=500.0),
            position_estimate=read.flag('position_estimate'),
        )
