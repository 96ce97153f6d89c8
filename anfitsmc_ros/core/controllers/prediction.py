# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The prediction over the odometry's latency (``allocation.odometry_delay_s``), compiled.

Odometry stamped now describes the vehicle some milliseconds ago (an EKF's output, a motion
capture frame through a network): a loop closed on it acts on the past, and a stiff attitude
loop loses its phase margin to it. Before the law, :func:`step.controller_step` flies the
odometry forward over the delay with the inputs it sent since (:func:`predict_state`), as a
flight stack's output predictor does, plus what the model misses as the last samples showed it
(:func:`observe_bias`). The same for every law, so the comparison between them stays fair.
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.controllers.layout import ControllerMemory
from anfitsmc_ros.core.frames import quat_multiply_kernel
from anfitsmc_ros.core.jit import kernel

#: Time constant of the prediction's bias observer (s): long against the odometry's noise
#: (50 samples at 250 Hz), short against a fault's onset.
OBSERVER_TIME_CONSTANT_S = 0.2


@kernel
def delay_periods(delay_s: float, period_s: float) -> tuple[int, float]:
    """Return ``(n, f)`` with ``delay_s = (n - 1) T + f``, ``0 < f <= T`` (``n`` 0 for none).

    The n-th newest input acted over the last ``f`` of its period within the delay, the
    n - 1 newer ones over a whole period each; the ring keeps n + 1 inputs.
    """
    n = int(math.ceil(delay_s / period_s - 1e-9))
    return n, delay_s - (n - 1) * period_s


@kernel
def _angular_accelerations(c, gains: np.ndarray, inputs: np.ndarray,
                           wx: float, wy: float, wz: float) -> tuple[float, float, float]:
    """Return the model's body angular accelerations (Euler's equations, nominal J and drag)."""
    ax = c.gyro_roll * wy * wz + inputs[1] / c.scale_roll - gains[3].drag * wx
    ay = c.gyro_pitch * wx * wz + inputs[2] / c.scale_pitch - gains[4].drag * wy
    az = c.gyro_yaw * wx * wy + inputs[3] / c.scale_yaw - gains[5].drag * wz
    return ax, ay, az


@kernel
def _linear_accelerations(c, gains: np.ndarray, inputs: np.ndarray,
                          quaternion_wxyz: tuple[float, float, float, float],
                          velocity_mps: tuple[float, float, float]) -> tuple[float, float, float]:
    """Return the model's world linear accelerations (thrust on body z, nominal m and drag)."""
    qw, qx, qy, qz = quaternion_wxyz
    vx, vy, vz = velocity_mps
    accel = inputs[0] / c.mass_kg
    # The body z axis in the world frame: the third column of R(q).
    lx = accel * 2.0 * (qx * qz + qw * qy) - gains[0].drag * vx
    ly = accel * 2.0 * (qy * qz - qw * qx) - gains[1].drag * vy
    lz = accel * (1.0 - 2.0 * (qx * qx + qy * qy)) - c.gravity_mps2 - gains[2].drag * vz
    return lx, ly, lz


@kernel
def _input_age(counters: np.ndarray, rows: int, age: int) -> int:
    """Return the history row of the ``age``-th newest input (1 = the last one sent)."""
    return (counters[0].next - age) % rows


@kernel
def observe_bias(memory: ControllerMemory, state: np.void, one_period: bool,
                 bias: np.ndarray) -> None:
    """Update the estimate of what the model misses (``bias``, 6) from two odometry samples.

    Between the previous odometry (``observer[1]``: its body rates and world velocity) and
    ``state``, one period apart and both ``d`` old, the vehicle flew inputs this controller
    sent about ``d + T`` ago. The difference between the measured change of rates and velocity
    and the model's change under those inputs, per second, is an acceleration the model does
    not have: a lost motor, a wrong mass or inertia, a push. ``bias`` (body angular
    accelerations, then world linear ones) follows it through a first-order filter of time
    constant OBSERVER_TIME_CONSTANT_S, which averages the odometry's noise out; the
    prediction adds it. The first sample only starts the observer. Two samples that are not
    one period apart (``one_period`` False: a late sample, a gap) hold the estimate: the
    difference would be divided by the wrong time and the inputs between them misplaced.
    """
    c, gains, counters = memory.constants[0], memory.gains, memory.counters
    history, observer = memory.history, memory.observer
    bias[:] = observer[0]
    rows = history.shape[0]
    period_s = c.period_s
    n, f = delay_periods(c.odometry_delay_s, period_s)
    if not one_period or counters[0].observed == 0 or counters[0].stored < n + 1:
        return
    prev = observer[1]
    # The model's change over the period: the older input for f, the newer for T - f.
    old = history[_input_age(counters, rows, n + 1)]
    newer = history[_input_age(counters, rows, n)]
    q = state.quaternion_wxyz
    quat = (q[0], q[1], q[2], q[3])
    a = (*_angular_accelerations(c, gains, old, prev[0], prev[1], prev[2]),
         *_linear_accelerations(c, gains, old, quat, (prev[3], prev[4], prev[5])))
    b = (*_angular_accelerations(c, gains, newer, prev[0], prev[1], prev[2]),
         *_linear_accelerations(c, gains, newer, quat, (prev[3], prev[4], prev[5])))
    model = np.empty(6)
    for i in range(6):
        model[i] = (f * a[i] + (period_s - f) * b[i]) / period_s
    measured = np.empty(6)
    rates, velocity = state.body_rates_radps, state.velocity_mps
    for i in range(3):
        measured[i] = rates[i] - prev[i]
        measured[3 + i] = velocity[i] - prev[3 + i]
    gain = 1.0 - math.exp(-period_s / OBSERVER_TIME_CONSTANT_S)
    for i in range(6):
        bias[i] += gain * (measured[i] / period_s - model[i] - bias[i])


@kernel
def predict_state(memory: ControllerMemory, bias: np.ndarray, state: np.void,
                  out: np.void) -> None:
    """Fly the odometry ``state`` forward over ``odometry_delay_s`` into ``out`` (STATE_RECORD).

    Odometry stamped now describes the vehicle ``d = odometry_delay_s`` ago; since then the
    vehicle has flown the inputs this controller sent, which ``history`` holds (newest at row
    ``counters.next - 1``). With ``d = (n - 1) T + f``, ``0 < f <= T`` (T the control
    period), the n-th newest input acted for ``f``, the n - 1 newer ones for T each, as the
    plant holds each command for one period (:func:`delay_periods`). Each input is flown through
    the controller's model (:func:`_angular_accelerations`, :func:`_linear_accelerations`) plus
    the observed ``bias`` (:func:`observe_bias`):
    the rates first, then the exact rotation by them over the interval, then velocity and
    position. At the start of a flight only the inputs sent so far are flown.
    """
    c, gains, counters, history = memory.constants[0], memory.gains, memory.counters, \
        memory.history
    period_s = c.period_s
    n, f = delay_periods(c.odometry_delay_s, period_s)
    stored = counters[0].stored
    flown = n if n < stored else stored
    rows = history.shape[0]
    (px, py, pz), (vx, vy, vz) = _vector(state.position_m), _vector(state.velocity_mps)
    qw, qx, qy, qz = _quaternion(state.quaternion_wxyz)
    wx, wy, wz = _vector(state.body_rates_radps)
    for j in range(flown):
        age = flown - j                     # 1 = the newest input
        h = f if age == n else period_s
        inputs = history[_input_age(counters, rows, age)]
        ax, ay, az = _angular_accelerations(c, gains, inputs, wx, wy, wz)
        wx, wy, wz = wx + h * (ax + bias[0]), wy + h * (ay + bias[1]), wz + h * (az + bias[2])
        rate = math.sqrt(wx * wx + wy * wy + wz * wz)
        if rate > 0.0:
            half = 0.5 * rate * h
            k = math.sin(half) / rate
            qw, qx, qy, qz = quat_multiply_kernel(qw, qx, qy, qz, math.cos(half), wx * k,
                                                  wy * k, wz * k)
            norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            qw, qx, qy, qz = qw / norm, qx / norm, qy / norm, qz / norm
        lx, ly, lz = _linear_accelerations(c, gains, inputs, (qw, qx, qy, qz), (vx, vy, vz))
        lx, ly, lz = lx + bias[3], ly + bias[4], lz + bias[5]
        px += h * vx + 0.5 * h * h * lx
        py += h * vy + 0.5 * h * h * ly
        pz += h * vz + 0.5 * h * h * lz
        vx, vy, vz = vx + h * lx, vy + h * ly, vz + h * lz
    out.position_m[0], out.position_m[1], out.position_m[2] = px, py, pz
    out.velocity_mps[0], out.velocity_mps[1], out.velocity_mps[2] = vx, vy, vz
    q = out.quaternion_wxyz
    q[0], q[1], q[2], q[3] = qw, qx, qy, qz
    out.body_rates_radps[0], out.body_rates_radps[1], out.body_rates_radps[2] = wx, wy, wz


@kernel
def _vector(values: np.ndarray) -> tuple[float, float, float]:
    return values[0], values[1], values[2]


@kernel
def _quaternion(values: np.ndarray) -> tuple[float, float, float, float]:
    return values[0], values[1], values[2], values[3]


@kernel
def remember(memory: ControllerMemory, bias: np.ndarray, state: np.void,
             inputs: np.ndarray) -> None:
    """Commit an answered update: the observer's states and the input the vehicle now flies.

    With ``motor_time_constant_s`` = τ > 0 the motors are believed to follow a command
    through a first-order lag: the history holds, per interval, the mean over the period of
    the lag's response to the command (from where the lag stood), ``u + (u0 - u) τ/T
    (1 - e^(-T/τ))``, and the observer the lag's output at the interval's end; τ = 0 holds the
    command itself. The first input starts the lag at the command.
    """
    c, history, observer = memory.constants[0], memory.history, memory.observer
    observer[0, :] = bias
    for i in range(3):
        observer[1, i] = state.body_rates_radps[i]
        observer[1, 3 + i] = state.velocity_mps[i]
    count = memory.counters[0]
    count.observed = 1
    rows = history.shape[0]
    row = count.next
    tau = c.motor_time_constant_s
    period_s = c.period_s
    started = count.stored > 0
    decay = math.exp(-period_s / tau) if tau > 0.0 else 0.0
    for i in range(4):
        if tau > 0.0:
            start = observer[2, i] if started else inputs[i]
            history[row, i] = inputs[i] + (start - inputs[i]) * tau / period_s * (1.0 - decay)
            observer[2, i] = inputs[i] + (start - inputs[i]) * decay
        else:
            history[row, i] = inputs[i]
    count.next = (row + 1) % rows
    if count.stored < rows:
        count.stored += 1
