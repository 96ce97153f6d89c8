# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""What the simulated vehicle sends: its HEARTBEAT and its telemetry of a state (NED/FRD)."""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega, common as mavlink

from anfitsmc_ros.core.frames import quat_to_rotation_matrix
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.frames import enu_to_ned, flu_to_frd, quat_enu_flu_to_ned_frd


def heartbeat(profile: str, armed: bool, custom_mode: int):
    """Return the vehicle's HEARTBEAT: base_mode flags, custom_mode of the profile."""
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    autopilot = (mavlink.MAV_AUTOPILOT_PX4 if profile == modes.PX4
                 else mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    status = mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, autopilot, base,
                                             custom_mode, status, 3)


def telemetry_message(msg_id: int, st: VehicleState, t_ms: int, odometry_child_frame: str):
    """LOCAL_POSITION_NED, ATTITUDE_QUATERNION or ODOMETRY of a state (NED/FRD).

    ``odometry_child_frame`` (``body_frd`` or ``local_ned``) is the frame of ODOMETRY's velocity.
    """
    # Only the conversions the message needs: this runs for every message sent.
    p = enu_to_ned(st.position_m)
    if msg_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        v = enu_to_ned(st.velocity_mps)
        return mavlink.MAVLink_local_position_ned_message(t_ms, *(float(x) for x in p),
                                                          *(float(x) for x in v))
    q = quat_enu_flu_to_ned_frd(st.quaternion_wxyz)
    w = flu_to_frd(st.body_rates_radps)
    if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
        return mavlink.MAVLink_attitude_quaternion_message(
            t_ms, *(float(x) for x in q), *(float(x) for x in w), [0.0, 0.0, 0.0, 0.0])
    if odometry_child_frame == 'body_frd':
        child = mavlink.MAV_FRAME_BODY_FRD
        v = flu_to_frd(quat_to_rotation_matrix(st.quaternion_wxyz).T @ st.velocity_mps)
    else:
        child = mavlink.MAV_FRAME_LOCAL_NED
        v = enu_to_ned(st.velocity_mps)
    nan21 = [math.nan] * 21
    return mavlink.MAVLink_odometry_message(
        t_ms * 1000, mavlink.MAV_FRAME_LOCAL_NED, child, *(float(x) for x in p),
        [float(x) for x in q], *(float(x) for x in v), *(float(x) for x in w),
        nan21, nan21, 0, mavlink.MAV_ESTIMATOR_TYPE_NAIVE, 100)


#: Mean Earth radius (m) of the local tangent-plane conversion (PX4's map projection uses it).
EARTH_RADIUS_M = 6371000.0
#: The subsystems SYS_STATUS reports present, enabled and healthy (PREARM_CHECK: the checks pass).
SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
           | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
           | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
           | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mavlink.MAV_SYS_STATUS_AHRS
           | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
#: ... and these too while the vehicle has a position estimate.
POSITION_SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_GPS
                    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL)


def enu_to_geodetic(position_m, home: tuple) -> tuple[float, float, float]:
    """(lat deg, lon deg, alt m AMSL) of a local ENU position; ``home`` is the frame's origin."""
    lat0, lon0, alt0 = home
    lat = lat0 + math.degrees(float(position_m[1]) / EARTH_RADIUS_M)
    lon = lon0 + math.degrees(float(position_m[0])
                              / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return lat, lon, alt0 + float(position_m[2])


def attitude(st: VehicleState, t_ms: int):
    """ATTITUDE: NED/FRD Euler angles (rad) and body rates (rad/s)."""
    q = quat_enu_flu_to_ned_frd(st.quaternion_wxyz)
    w, x, y, z = (float(v) for v in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    rates = flu_to_frd(st.body_rates_radps)
    return mavlink.MAVLink_attitude_message(t_ms, roll, pitch, yaw, *(float(r) for r in rates))


def global_position_int(st: VehicleState, t_ms: int, home: tuple, ground_z_m: float):
    """GLOBAL_POSITION_INT of a local state (degE7, mm, cm/s; relative_alt above the ground)."""
    lat, lon, alt = enu_to_geodetic(st.position_m, home)
    v = enu_to_ned(st.velocity_mps)
    north, east = _heading_ne(st)
    yaw_cdeg = int(round(math.degrees(math.atan2(east, north)) * 100.0)) % 36000
    return mavlink.MAVLink_global_position_int_message(
        t_ms, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000.0)),
        int(round((float(st.position_m[2]) - ground_z_m) * 1000.0)),
        *(int(round(float(c) * 100.0)) for c in v), yaw_cdeg)


def _heading_ne(st: VehicleState) -> tuple[float, float]:
    # The body x axis in ENU, as (north, east): atan2(east, north) is the NED heading.
    forward = quat_to_rotation_matrix(st.quaternion_wxyz)[:, 0]
    return float(forward[1]), float(forward[0])


def home_position(home: tuple, ground_z_m: float):
    """HOME_POSITION: home on the ground at the local origin (x, y, z in NED)."""
    lat, lon, alt = enu_to_geodetic((0.0, 0.0, ground_z_m), home)
    return mavlink.MAVLink_home_position_message(
        int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000.0)),
        0.0, 0.0, -ground_z_m, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0)


def extended_sys_state(landed_state: int):
    """EXTENDED_SYS_STATE of a multicopter (no VTOL) in ``landed_state``."""
    return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED,
                                                      landed_state)


def sys_status(battery, position_estimate: bool):
    """SYS_STATUS: the sensors (all healthy), the battery's voltage, current, remaining %."""
    sensors = SENSORS | (POSITION_SENSORS if position_estimate else 0)
    return mavlink.MAVLink_sys_status_message(
        sensors, sensors, sensors, 200, int(round(battery.voltage_v * 1000.0)),
        int(round(battery.current_a * 100.0)), int(round(battery.remaining_pct)),
        0, 0, 0, 0, 0, 0)


def battery_status(battery):
    """BATTERY_STATUS of the one pack: per-cell voltages (mV), current, consumed, remaining."""
    cell_mv = int(round(battery.voltage_v / battery.cells * 1000.0))
    cells = [cell_mv] * battery.cells + [65535] * (10 - battery.cells)
    return mavlink.MAVLink_battery_status_message(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, cells,
        int(round(battery.current_a * 100.0)), int(round(battery.consumed_mah)), -1,
        int(round(battery.remaining_pct)))


#: GPS_RAW_INT of a healthy receiver: a 3D fix, 1 m horizontal and vertical dilution (cm).
GPS_FIX = mavlink.GPS_FIX_TYPE_3D_FIX
GPS_DILUTION_CM = 100
GPS_SATELLITES = 12
#: EKF_STATUS_REPORT flags of an EKF with a position estimate (what DroneKit's is_armable and
#: ArduPilot's GUIDED need); without one only the attitude and vertical estimates are good.
EKF_POSITION_FLAGS = (ardupilotmega.EKF_ATTITUDE | ardupilotmega.EKF_VELOCITY_HORIZ
                      | ardupilotmega.EKF_VELOCITY_VERT | ardupilotmega.EKF_POS_HORIZ_REL
                      | ardupilotmega.EKF_POS_HORIZ_ABS | ardupilotmega.EKF_POS_VERT_ABS
                      | ardupilotmega.EKF_PRED_POS_HORIZ_REL
                      | ardupilotmega.EKF_PRED_POS_HORIZ_ABS)
EKF_ATTITUDE_FLAGS = (ardupilotmega.EKF_ATTITUDE | ardupilotmega.EKF_VELOCITY_VERT
                      | ardupilotmega.EKF_POS_VERT_ABS | ardupilotmega.EKF_CONST_POS_MODE)


def gps_raw_int(st: VehicleState, t_ms: int, home: tuple, position_estimate: bool):
    """GPS_RAW_INT: the state's position as a receiver reports it (no fix without a position)."""
    lat, lon, alt = enu_to_geodetic(st.position_m, home)
    north, east = float(st.velocity_mps[1]), float(st.velocity_mps[0])
    speed_cms = int(round(math.hypot(north, east) * 100.0))
    course_cdeg = int(round(math.degrees(math.atan2(east, north)) * 100.0)) % 36000
    fix = GPS_FIX if position_estimate else mavlink.GPS_FIX_TYPE_NO_FIX
    return mavlink.MAVLink_gps_raw_int_message(
        t_ms * 1000, fix, int(round(lat * 1e7)), int(round(lon * 1e7)),
        int(round(alt * 1000.0)), GPS_DILUTION_CM, GPS_DILUTION_CM, speed_cms, course_cdeg,
        GPS_SATELLITES if position_estimate else 0)


def vfr_hud(st: VehicleState, home: tuple, throttle_pct: int):
    """VFR_HUD: ground speed, heading (deg), throttle (%), altitude AMSL and climb rate."""
    north, east = _heading_ne(st)
    heading_deg = int(round(math.degrees(math.atan2(east, north)))) % 360
    speed = math.hypot(float(st.velocity_mps[0]), float(st.velocity_mps[1]))
    _, _, alt = enu_to_geodetic(st.position_m, home)
    return mavlink.MAVLink_vfr_hud_message(speed, speed, heading_deg, throttle_pct, alt,
                                           float(st.velocity_mps[2]))


def ekf_status_report(position_estimate: bool):
    """EKF_STATUS_REPORT (ArduPilot): healthy flags, small variances."""
    flags = EKF_POSITION_FLAGS if position_estimate else EKF_ATTITUDE_FLAGS
    return ardupilotmega.MAVLink_ekf_status_report_message(flags, 0.1, 0.1, 0.1, 0.1, 0.0)
