# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated autopilot's motor mixing: PX4's control allocator and ArduPilot's motor matrix.

From the airframe (:class:`Rotors`) to motor commands 0..1 and the inputs [U1..U4] they produce,
with each firmware's desaturation; docs/HARDWARE.md, section 7.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from anfitsmc_ros.core.vehicle import VehicleParams

#: Rotor angles (rad, counter-clockwise from the nose, FLU) of the two quad layouts, motors 1..4.
LAYOUT_ROTOR_ANGLES_RAD = {
    'plus': tuple(math.radians(a) for a in (0.0, -90.0, 180.0, 90.0)),
    'x': tuple(math.radians(a) for a in (-45.0, -135.0, 135.0, 45.0)),
}
#: The sign of each rotor's drag torque on the body about FLU z (+1: it yaws the body left).
QUAD_ROTOR_SPIN = (1.0, -1.0, 1.0, -1.0)
#: PX4's mixYaw: the yaw pass may use 15 % of the command range above full command.
PX4_YAW_EXTRA_RANGE = 0.15
#: A command change smaller than this counts as none (PX4's FLT_EPSILON-based checks).
EPSILON = 1e-6


@dataclass(frozen=True)
class Rotors:
    """The airframe as the autopilot knows it: where each rotor is, its spin, its range."""

    x_m: np.ndarray                 #: rotor positions (m, FLU body x), one per rotor
    y_m: np.ndarray                 #: rotor positions (m, FLU body y)
    spin: np.ndarray                #: drag torque sign about FLU z
    thrust_coeff_n_s2: float        #: thrust per squared speed (N s^2)
    torque_coeff_nm_s2: float       #: drag torque per squared speed (N m s^2)
    speed_sq_min: float             #: squared speed at command 0 (rad^2/s^2)
    speed_sq_max: float             #: squared speed at command 1

    @classmethod
    def of_vehicle(cls, vehicle: VehicleParams) -> 'Rotors':
        """Describe the quad of ``config/vehicle.yaml``: layout, arm length, rotor constants."""
        angles = np.array(LAYOUT_ROTOR_ANGLES_RAD[vehicle.rotor_layout])
        return cls(vehicle.arm_length_m * np.cos(angles), vehicle.arm_length_m * np.sin(angles),
                   np.array(QUAD_ROTOR_SPIN), vehicle.thrust_coeff_n_s2,
                   vehicle.torque_coeff_nm_s2, vehicle.motor_speed_min_radps ** 2,
                   vehicle.motor_speed_max_radps ** 2)

    @property
    def count(self) -> int:
        """Return the number of rotors."""
        return len(self.x_m)

    def thrust_range_n(self) -> float:
        """One rotor's thrust from command 0 to command 1 (N)."""
        return self.thrust_coeff_n_s2 * (self.speed_sq_max - self.speed_sq_min)

    def effectiveness(self) -> np.ndarray:
        """``(4, n)``: [U1, U2, U3, U4] (N, N*m, FLU) per unit of each rotor's command."""
        per_command_n = self.thrust_range_n()
        drag_m = self.torque_coeff_nm_s2 / self.thrust_coeff_n_s2
        return per_command_n * np.vstack([np.ones(self.count), self.y_m, -self.x_m,
                                          drag_m * self.spin])

    def idle_inputs(self) -> np.ndarray:
        """[U1..U4] with every command at 0 (the rotors at their lowest speed)."""
        idle_n = self.thrust_coeff_n_s2 * self.speed_sq_min
        drag_m = self.torque_coeff_nm_s2 / self.thrust_coeff_n_s2
        return idle_n * np.array([self.count, self.y_m.sum(), -self.x_m.sum(),
                                  drag_m * self.spin.sum()])

    def inputs(self, commands: np.ndarray) -> np.ndarray:
        """[U1..U4] (N, N*m) of motor commands ``0..1``."""
        return self.effectiveness() @ commands + self.idle_inputs()

    def throttle(self, thrust_n: float) -> float:
        """Return the command all rotors share for a total thrust (N); not clipped."""
        return (thrust_n - self.idle_inputs()[0]) / (self.count * self.thrust_range_n())


class Px4Mixer:
    """PX4's pseudo-inverse allocation with sequential desaturation (airmode off)."""

    def __init__(self, rotors: Rotors):
        self.rotors = rotors
        # Columns: roll, pitch, yaw, thrust, as the normalised setpoint is ordered.
        inverse = np.linalg.pinv(rotors.effectiveness()[[1, 2, 3, 0], :])
        inverse[np.abs(inverse) < EPSILON * np.abs(inverse).max()] = 0.0
        scale = np.ones(4)
        rp = [math.sqrt(np.sum(inverse[:, a] ** 2)
                        / (np.count_nonzero(inverse[:, a]) / 2.0)) for a in (0, 1)]
        scale[0] = scale[1] = max(rp)
        scale[2] = np.max(inverse[:, 2])
        scale[3] = np.mean(np.abs(inverse[:, 3])[inverse[:, 3] != 0.0])
        #: ``(n, 4)`` commands per unit normalised roll, pitch, yaw, thrust
        self.mix = inverse / scale
        #: torque (N*m, roll pitch yaw) of a normalised torque of 1 on each axis
        self.torque_authority_nm = 1.0 / scale[:3]

    def mix_commands(self, roll: float, pitch: float, yaw: float,
                     thrust: float) -> np.ndarray:
        """Motor commands ``0..1`` for a normalised torque (FLU) and thrust."""
        roll_col, pitch_col, yaw_col, thrust_col = self.mix.T
        high = np.ones(self.rotors.count)
        cmd = roll_col * roll + pitch_col * pitch + thrust_col * thrust
        _desaturate(cmd, thrust_col, high, lower_only=True)
        _desaturate(cmd, roll_col, high)
        _desaturate(cmd, pitch_col, high)
        cmd += yaw_col * yaw
        _desaturate(cmd, yaw_col, high * (1.0 + PX4_YAW_EXTRA_RANGE))
        _desaturate(cmd, thrust_col, high, lower_only=True)
        return np.clip(cmd, 0.0, 1.0)

    def mix_inputs(self, thrust_n: float, torque_norm: np.ndarray
                   ) -> tuple[list[float], np.ndarray]:
        """[U1..U4] for a thrust (N) and a normalised torque; and the axes not given in full."""
        thrust = min(max(self.rotors.throttle(thrust_n), 0.0), 1.0)
        cmd = self.mix_commands(*(float(t) for t in torque_norm), thrust)
        inputs = self.rotors.inputs(cmd)
        given = inputs[1:] / self.torque_authority_nm
        saturated = np.abs(given - np.asarray(torque_norm, dtype=float)) > 1e-4
        return [float(u) for u in inputs], saturated


def _desaturate(cmd: np.ndarray, direction: np.ndarray, high: np.ndarray,
                lower_only: bool = False) -> None:
    # PX4's desaturateActuators: move along one axis' column by the gain that brings the most
    # saturated commands back into range, twice (the second pass, halved, balances the two
    # sides when both are out).
    for share in (1.0, 0.5):
        gain = share * _desaturation_gain(cmd, direction, high)
        if lower_only and gain > 0.0:
            gain = 0.0
        cmd += gain * direction


def _desaturation_gain(cmd: np.ndarray, direction: np.ndarray, high: np.ndarray) -> float:
    k_min = k_max = 0.0
    for value, d, top in zip(cmd, direction, high):
        if abs(d) < EPSILON:
            continue                    # this command cannot be moved along the axis
        for bound in (0.0, top):
            if (bound == 0.0 and value < 0.0) or (bound == top and value > top):
                k = (bound - value) / d
                k_min, k_max = min(k_min, k), max(k_max, k)
    return k_min + k_max


class ArduPilotMixer:
    """ArduPilot's AP_MotorsMatrix mixing of roll, pitch, yaw and throttle."""

    def __init__(self, rotors: Rotors, hover_throttle: float, throttle_mix: float,
                 yaw_headroom: float):
        self.rotors = rotors
        angles = np.arctan2(rotors.y_m, rotors.x_m)
        # ArduPilot's factors: roll from the rotor's side, pitch from its fore-aft place
        # (both in FLU signs here), yaw from its spin, each axis scaled to +-0.5.
        factors = np.vstack([np.sin(angles), -np.cos(angles), rotors.spin])
        factors[np.abs(factors) < EPSILON] = 0.0
        self.factors = 0.5 * factors / np.abs(factors).max(axis=1, keepdims=True)
        self.hover_throttle = hover_throttle
        self.throttle_mix = throttle_mix
        self.yaw_headroom = yaw_headroom
        effect = rotors.effectiveness()[1:]
        #: torque (N*m, roll pitch yaw) of a normalised torque of 1 on each axis
        self.torque_authority_nm = np.array([effect[a] @ self.factors[a] for a in range(3)])

    def mix_commands(self, roll: float, pitch: float, yaw: float,
                     throttle: float) -> tuple[np.ndarray, np.ndarray]:
        """Motor commands ``0..1`` and the limited axes (roll, pitch, yaw)."""
        roll_f, pitch_f, yaw_f = self.factors
        limit = np.zeros(3, dtype=bool)
        throttle = min(max(throttle, 0.0), 1.0)
        mixed = throttle * (1.0 - self.throttle_mix) + self.hover_throttle * self.throttle_mix
        throttle_avg_max = min(max(max(throttle, mixed), throttle), 1.0)
        best_rpy = min(0.5, throttle_avg_max)
        out = roll * roll_f + pitch * pitch_f
        yaw_allowed = 1.0
        for rp, f in zip(out, yaw_f):
            if f == 0.0:
                continue
            room = 1.0 - (best_rpy + rp) if yaw * f > 0.0 else best_rpy + rp
            yaw_allowed = min(yaw_allowed, max(room, 0.0) / abs(f))
        yaw_allowed = max(yaw_allowed, self.yaw_headroom)
        if abs(yaw) > yaw_allowed:
            yaw = math.copysign(yaw_allowed, yaw)
            limit[2] = True
        out = out + yaw * yaw_f
        low, high = min(1.0, float(out.min())), max(-1.0, float(out.max()))
        scale = 1.0
        if high - low > 1.0:
            scale = 1.0 / (high - low)
        if throttle_avg_max + low < 0.0:
            scale = min(scale, -throttle_avg_max / low)
        low, high = low * scale, high * scale
        best_rpy = -low
        adjust = throttle - best_rpy
        if scale < 1.0:
            limit[:] = True             # the whole range is roll, pitch and yaw
            adjust = 0.0
        elif adjust < 0.0:
            adjust = 0.0                # the throttle cannot come down to the demand
        elif adjust > 1.0 - (best_rpy + high):
            adjust = 1.0 - (best_rpy + high)
        return best_rpy + adjust + scale * out, limit

    def mix_inputs(self, thrust_n: float, torque_norm: np.ndarray
                   ) -> tuple[list[float], np.ndarray]:
        """[U1..U4] for a thrust (N) and a normalised torque; and the limited axes."""
        cmd, limit = self.mix_commands(*(float(t) for t in torque_norm),
                                       self.rotors.throttle(thrust_n))
        return [float(u) for u in self.rotors.inputs(np.clip(cmd, 0.0, 1.0))], limit
