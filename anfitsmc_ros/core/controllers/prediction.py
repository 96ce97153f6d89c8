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

from anfitsmc_ros.core.frames import quat_multiply_kernel
from anfitsmc_ros.core.jit import kernel

#: Time constant of the prediction's bias observer (s): long against the odometry's noise
#: (50 samples at 250 Hz), short against a fault's onset.
OBSERVER_TIME_CONSTANT_S = 0.2
#: Rows of the ``observer`` array: the bias estimate; the previous odometry's body rates and
#: world velocity; the believed motor lag's output at the end of the last interval (4 of 6).
OBSERVER_ROWS = 3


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
                          qw: float, qx: float, qy: float, qz: float, vx: float, vy: float,
                          vz: float) -> tuple[float, float, float]:
    """Return the model's world linear accelerations (thrust on body z, nominal m and drag)."""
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
def observe_bias(c, gains: np.ndarray, counters: np.ndarray,
                 history: np.ndarray, observer: np.ndarray, state: np.ndarray,
                 one_period: bool, bias: np.ndarray) -> None:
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
    a = (*_angular_accelerations(c, gains, old, prev[0], prev[1], prev[2]),
         *_linear_accelerations(c, gains, old, state[6], state[7], state[8],
                                state[9], prev[3], prev[4], prev[5]))
    b = (*_angular_accelerations(c, gains, newer, prev[0], prev[1], prev[2]),
         *_linear_accelerations(c, gains, newer, state[6], state[7], state[8],
                                state[9], prev[3], prev[4], prev[5]))
    model = np.empty(6)
    for i in range(6):
        model[i] = (f * a[i] + (period_s - f) * b[i]) / period_s
    measured = np.empty(6)
    measured[0], measured[1], measured[2] = state[10] - prev[0], state[11] - prev[1], \
        state[12] - prev[2]
    measured[3], measured[4], measured[5] = state[3] - prev[3], state[4] - prev[4], \
        state[5] - prev[5]
    gain = 1.0 - math.exp(-period_s / OBSERVER_TIME_CONSTANT_S)
    for i in range(6):
        bias[i] += gain * (measured[i] / period_s - model[i] - bias[i])


@kernel
def predict_state(c, gains: np.ndarray, counters: np.ndarray,
                  history: np.ndarray, bias: np.ndarray, state: np.ndarray,
                  out: np.ndarray) -> None:
    """Fly the odometry ``state`` (13) forward over ``odometry_delay_s`` into ``out``.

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
    out[:] = state
    period_s = c.period_s
    n, f = delay_periods(c.odometry_delay_s, period_s)
    stored = counters[0].stored
    flown = n if n < stored else stored
    rows = history.shape[0]
    px, py, pz, vx, vy, vz = out[0], out[1], out[2], out[3], out[4], out[5]
    qw, qx, qy, qz = out[6], out[7], out[8], out[9]
    wx, wy, wz = out[10], out[11], out[12]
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
        lx, ly, lz = _linear_accelerations(c, gains, inputs, qw, qx, qy, qz, vx,
                                           vy, vz)
        lx, ly, lz = lx + bias[3], ly + bias[4], lz + bias[5]
        px += h * vx + 0.5 * h * h * lx
        py += h * vy + 0.5 * h * h * ly
        pz += h * vz + 0.5 * h * h * lz
        vx, vy, vz = vx + h * lx, vy + h * ly, vz + h * lz
    out[0], out[1], out[2], out[3], out[4], out[5] = px, py, pz, vx, vy, vz
    out[6], out[7], out[8], out[9] = qw, qx, qy, qz
    out[10], out[11], out[12] = wx, wy, wz


@kernel
def remember(c, counters: np.ndarray, history: np.ndarray,
             observer: np.ndarray, bias: np.ndarray, state: np.ndarray,
             inputs: np.ndarray) -> None:
    """Commit an answered update: the observer's states and the input the vehicle now flies.

    With ``motor_time_constant_s`` = τ > 0 the motors are believed to follow a command
    through a first-order lag: the history holds, per interval, the mean over the period of
    the lag's response to the command (from where the lag stood), ``u + (u0 - u) τ/T
    (1 - e^(-T/τ))``, and the observer the lag's output at the interval's end; τ = 0 holds the
    command itself. The first input starts the lag at the command.
    """
    observer[0, :] = bias
    observer[1, 0], observer[1, 1], observer[1, 2] = state[10], state[11], state[12]
    observer[1, 3], observer[1, 4], observer[1, 5] = state[3], state[4], state[5]
    count = counters[0]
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
