# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated autopilot's own loops: position -> attitude -> body rates -> torques, thrust.

The attitude and rate loops of PX4 and ArduPilot with their parameters, once per sim period,
then the firmware's mixing (:mod:`.mixing`); nothing is shared with the project's controllers.
What each loop does: docs/HARDWARE.md, "The simulated vehicle's inner loops".
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.frames import quat_to_rotation_matrix
from anfitsmc_ros.core.types import VehicleState
from anfitsmc_ros.core.vehicle import VehicleParams
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.sim.ardupilot_loops import ArduPilotLoops
from anfitsmc_ros.mavlink.sim.config import SimConfig
from anfitsmc_ros.mavlink.sim.loop_math import quat_of_rotation_matrix
from anfitsmc_ros.mavlink.sim.mixing import ArduPilotMixer, Px4Mixer, Rotors
from anfitsmc_ros.mavlink.sim.px4_loops import Px4Loops

#: The vertical acceleration (with g) the position hold never goes below, in g: no inverted
#: flight, however fast it is asked to descend.
VERTICAL_FLOOR_G = 0.2


#: The smallest cos(tilt) a thrust is divided by (60 degrees), so near-horizontal attitudes do
#: not ask for unbounded thrust.
COS_TILT_FLOOR = 0.5


#: ArduPilot's MOT_YAW_HEADROOM default (200 of 1000): the yaw always given, whatever it costs.
ARDUPILOT_YAW_HEADROOM = 0.2
#: ArduPilot's ATC_THR_MIX_MAX default: in automatic flight the throttle may rise halfway from
#: the demand towards hover to keep attitude authority.
ARDUPILOT_THROTTLE_MIX = 0.5


class InnerLoops:
    """The autopilot's loops for one vehicle; every method returns the inputs ``[U1..U4]``.

    The attitude and rate loops keep state (integrators, filters, a shaped target): call
    :meth:`reset` when the vehicle is put back on the ground or re-armed. The loop period is
    the sim's (``1 / config.rate_hz``).

    Parameters
    ----------
    config : SimConfig
    vehicle : VehicleParams
        Vehicle parameters (``config/vehicle.yaml``).
    """

    def __init__(self, config: SimConfig, vehicle: VehicleParams):
        self.config = config
        self.vehicle = vehicle
        self.dt_s = 1.0 / config.rate_hz
        self.weight_n = vehicle.mass_kg * vehicle.gravity_mps2
        rotors = Rotors.of_vehicle(vehicle)
        self.thrust_min_n = float(rotors.idle_inputs()[0])
        self.thrust_max_n = float(rotors.inputs(np.ones(rotors.count))[0])
        if config.profile == modes.PX4:
            self.mixer = Px4Mixer(rotors)
            self.law = Px4Loops(self._firmware_params(), self.dt_s)
        else:
            self.mixer = ArduPilotMixer(rotors, rotors.throttle(self.weight_n),
                                        ARDUPILOT_THROTTLE_MIX, ARDUPILOT_YAW_HEADROOM)
            self.law = ArduPilotLoops(self._firmware_params(), self.dt_s)
        self.torque_authority_nm = self.mixer.torque_authority_nm

    def _firmware_params(self) -> dict:
        cfg = self.config
        return cfg.px4 if cfg.profile == modes.PX4 else cfg.ardupilot

    def reset(self) -> None:
        """Forget integrators, filters and the shaped attitude target."""
        self.law.reset()

    def retune(self) -> None:
        """Take the firmware parameters of ``config`` now (a PARAM_SET), keeping the state.

        The loop object stays the same one (:class:`~.autopilot_modes.AutopilotModes` flies
        through it too); only its gains change, as a firmware applies a parameter in flight.
        """
        self.law.set_gains(self._firmware_params())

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
        q_desired, thrust_n = self._thrust_vector(accel, yaw_rad)
        return self.attitude(st, q_desired, thrust_n)

    def _thrust_vector(self, accel_mps2: np.ndarray, yaw_rad: float) -> tuple[np.ndarray, float]:
        # PX4's acceleration control: the thrust axis points along (-a_xy, g) (the vertical
        # demand does not tilt it), tilted at most max_tilt_rad; the thrust then meets the
        # vertical demand, floored at VERTICAL_FLOOR_G (never inverted, never a free fall).
        g = self.vehicle.gravity_mps2
        axis = np.array([accel_mps2[0], accel_mps2[1], g])
        axis /= np.linalg.norm(axis)
        tilt_max = self.config.max_tilt_rad
        if axis[2] < math.cos(tilt_max):
            horizontal = axis[:2] / np.linalg.norm(axis[:2])
            axis = np.array([*(math.sin(tilt_max) * horizontal), math.cos(tilt_max)])
        vertical = max(float(accel_mps2[2]) + g, VERTICAL_FLOOR_G * g)
        thrust_n = self.vehicle.mass_kg * vertical / axis[2]
        thrust_n = min(max(thrust_n, self.thrust_min_n), self.thrust_max_n)
        # PX4's bodyzToAttitude: body x is the heading's direction made normal to the axis.
        heading_y = np.array([-math.sin(yaw_rad), math.cos(yaw_rad), 0.0])
        body_x = np.cross(heading_y, axis)
        body_x /= np.linalg.norm(body_x)
        body_y = np.cross(axis, body_x)
        rotation = np.column_stack([body_x, body_y, axis])
        return quat_of_rotation_matrix(rotation), thrust_n

    def attitude(self, st: VehicleState, q_desired: np.ndarray, thrust_n: float) -> list[float]:
        """Track an attitude (ENU<-FLU) with the profile's attitude loop, then its rate loop."""
        return self._rate_loop(st, self.law.attitude(st, q_desired), thrust_n)

    def rates(self, st: VehicleState, rates_flu: np.ndarray, thrust_n: float) -> list[float]:
        """Track body rates (FLU, rad/s): PX4's rate loop; ArduPilot's rate input."""
        rates_flu = np.asarray(rates_flu, dtype=float)
        if isinstance(self.law, ArduPilotLoops):
            rates_flu = self.law.body_rates(st, rates_flu)
        return self._rate_loop(st, rates_flu, thrust_n)

    def _rate_loop(self, st: VehicleState, rates_sp: np.ndarray, thrust_n: float) -> list[float]:
        torque_norm = self.law.rate_torque(st, rates_sp)
        inputs, saturated = self.mixer.mix_inputs(thrust_n, torque_norm)
        self.law.saturation(torque_norm, saturated)
        return inputs

    def output(self, thrust_n: float, torque_nm) -> list[float]:
        """``[U1..U4]`` the firmware's mixing gives a thrust (N) and torques (N*m, FLU)."""
        torque_norm = np.asarray(torque_nm, dtype=float) / self.torque_authority_nm
        return self.mixer.mix_inputs(thrust_n, torque_norm)[0]


def cos_tilt(st: VehicleState) -> float:
    """Return the cosine of the angle between the body z axis and the vertical."""
    return float(quat_to_rotation_matrix(st.quaternion_wxyz)[2, 2])
