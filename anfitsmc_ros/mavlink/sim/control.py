"""The simulated autopilot's own loops: position -> attitude -> body rates -> torques, thrust.

A cascade of proportional loops (gains in :class:`~anfitsmc_ros.mavlink.sim.config.SimConfig`).
What the rotors can do is the core's: thrust and tilt go through
:func:`~anfitsmc_ros.core.controllers.allocation.allocate`, the torques through
:func:`~anfitsmc_ros.core.controllers.allocation.limit_torques` (what the four rotors can add
to the thrust within their speed limits), as the controllers' own outputs do.
"""
from __future__ import annotations

import numpy as np

from anfitsmc_ros.core.controllers.allocation import allocate, limit_torques
from anfitsmc_ros.core.frames import euler_to_quat, quat_to_rotation_matrix
from anfitsmc_ros.core.mixer import input_limits, rotor_coefficients
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import VehicleParams
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.setpoints import attitude_error_flu
from anfitsmc_ros.mavlink.sim.config import SimConfig

#: The vertical acceleration (with g) the position hold never goes below, in g: no inverted
#: flight, however fast it is asked to descend.
VERTICAL_FLOOR_G = 0.2
#: The smallest cos(tilt) a thrust is divided by (60 degrees), so near-horizontal attitudes do
#: not ask for unbounded thrust.
COS_TILT_FLOOR = 0.5


class InnerLoops:
    """The autopilot's loops for one vehicle; every method returns the inputs ``[U1..U4]``.

    Parameters
    ----------
    config : SimConfig
    vehicle : VehicleParams
        Vehicle parameters (``config/vehicle.yaml``).
    """

    def __init__(self, config: SimConfig, vehicle: VehicleParams):
        self.config = config
        self.vehicle = vehicle
        self.weight_n = vehicle.mass_kg * vehicle.gravity_mps2
        self.inertia = np.asarray(vehicle.inertia_kgm2)
        limits = input_limits(vehicle)
        self.thrust_min_n = limits['thrust_min_n']
        self.thrust_max_n = limits['thrust_max_n']
        self._rotor = (*rotor_coefficients(vehicle), vehicle.motor_speed_min_radps ** 2,
                       vehicle.motor_speed_max_radps ** 2)

    def thrust_from_norm(self, norm: float) -> float:
        """Thrust (N) of a normalised thrust: ``hover_thrust`` carries the weight."""
        return float(norm) / self.config.hover_thrust * self.weight_n

    def attitude_target_thrust(self, st: VehicleState, thrust_field: float) -> float:
        """Thrust (N) of SET_ATTITUDE_TARGET.thrust, as the autopilot's profile reads it."""
        cfg = self.config
        thrust_field = min(max(float(thrust_field), 0.0), 1.0)
        if cfg.profile == modes.ARDUPILOT and not cfg.guid_options & modes.GUID_OPTIONS_THRUST:
            # Climb-rate semantics: 0.5 holds altitude, 1 climbs at the maximum rate.
            if thrust_field >= 0.5:
                climb = (thrust_field - 0.5) * 2.0 * cfg.climb_rate_up_mps
            else:
                climb = (thrust_field - 0.5) * 2.0 * cfg.climb_rate_down_mps
            return self.climb_rate_thrust(st, climb)
        thrust_n = self.thrust_from_norm(thrust_field)
        if cfg.profile == modes.ARDUPILOT and cfg.angle_boost:
            thrust_n /= max(cos_tilt(st), COS_TILT_FLOOR)
        return thrust_n

    def climb_rate_thrust(self, st: VehicleState, climb_rate_mps: float) -> float:
        """Thrust (N) that holds a climb rate (m/s, ENU up) at the present tilt."""
        accel = self.config.velocity_gain_per_s[2] * (climb_rate_mps - st.velocity_mps[2])
        return (self.vehicle.mass_kg * (self.vehicle.gravity_mps2 + accel)
                / max(cos_tilt(st), COS_TILT_FLOOR))

    def position(self, st: VehicleState, target_m: np.ndarray, velocity_sp: np.ndarray,
                 yaw_rad: float, landing: bool) -> list[float]:
        """Hold ``target_m`` (landing: descend at ``velocity_sp[2]``, no height hold)."""
        cfg = self.config
        accel = (np.asarray(cfg.position_gain_per_s2) * (target_m - st.position_m)
                 + np.asarray(cfg.velocity_gain_per_s) * (velocity_sp - st.velocity_mps))
        if landing:
            accel[2] = cfg.velocity_gain_per_s[2] * (velocity_sp[2] - st.velocity_mps[2])
        g = self.vehicle.gravity_mps2
        m = self.vehicle.mass_kg
        thrust_n, roll, pitch, _, _ = allocate(
            float(accel[0]), float(accel[1]), float(accel[2]), yaw_rad, m, g,
            self.thrust_min_n, self.thrust_max_n, cfg.max_tilt_rad, VERTICAL_FLOOR_G * g)
        return self.attitude(st, euler_to_quat(roll, pitch, yaw_rad), thrust_n)

    def attitude(self, st: VehicleState, q_desired: np.ndarray, thrust_n: float) -> list[float]:
        """Track an attitude (ENU<-FLU): rate setpoints from the attitude error, clamped."""
        error = attitude_error_flu(st.quaternion_wxyz, q_desired)
        rates = np.asarray(self.config.attitude_gain_per_s) * error
        limit = np.asarray(self.config.max_rate_radps)
        return self.rates(st, np.clip(rates, -limit, limit), thrust_n)

    def rates(self, st: VehicleState, rates_flu: np.ndarray, thrust_n: float) -> list[float]:
        """Track body rates (FLU): torques from the rate error plus the gyroscopic term."""
        omega = np.asarray(st.body_rates_radps)
        torque = (self.inertia * np.asarray(self.config.rate_gain_per_s) * (rates_flu - omega)
                  + np.cross(omega, self.inertia * omega))
        return self.output(thrust_n, torque)

    def output(self, thrust_n: float, torque_nm) -> list[float]:
        """``[U1..U4]`` within what the rotors can do: thrust limits, then the torques left."""
        thrust_n = min(max(float(thrust_n), self.thrust_min_n), self.thrust_max_n)
        roll, pitch, yaw, _, _, _ = limit_torques(thrust_n, float(torque_nm[0]),
                                                  float(torque_nm[1]), float(torque_nm[2]),
                                                  *self._rotor)
        return [thrust_n, roll, pitch, yaw]


def cos_tilt(st: VehicleState) -> float:
    """cos of the angle between the body z axis and the vertical."""
    return float(quat_to_rotation_matrix(st.quaternion_wxyz)[2, 2])
