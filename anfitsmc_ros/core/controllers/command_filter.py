# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Second-order command filter for the desired roll and pitch (docs/CONTROL_LAW.md).

``x'' = wn^2 (u - x) - 2 zeta wn x'`` discretised exactly for an input held over one control
period (zero-order hold), so it is stable and accurate at any control rate. It yields the
filtered command and its first two derivatives, which the attitude surfaces need. A step of
another length (a late or early sample) is discretised exactly for that length.
"""
from __future__ import annotations

import math

import numpy as np


def _expm(matrix: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small matrices only)."""
    norm = float(np.max(np.sum(np.abs(matrix), axis=1)))
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = matrix / (2.0 ** squarings)
    result = np.eye(matrix.shape[0])
    term = np.eye(matrix.shape[0])
    for k in range(1, 20):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


class CommandFilter:
    """One second-order filter channel with exact zero-order-hold discretisation.

    Parameters
    ----------
    natural_frequency_radps, damping
        ``wn`` (rad/s) and ``zeta`` (-).
    dt_s
        The controller's period: one :meth:`step` advances the filter by ``dt_s`` unless
        told another step length.
    """

    def __init__(self, natural_frequency_radps: float, damping: float, dt_s: float):
        wn, zeta = float(natural_frequency_radps), float(damping)
        self._a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
        self._b = np.array([0.0, wn * wn])
        self.dt_s = float(dt_s)
        self._nominal = self._discretise(self.dt_s)
        # The last other step length and its coefficients: jittered stamps come in runs.
        self._other: tuple[float, tuple] = (math.nan, self._nominal)
        self._wn2 = wn * wn
        self._two_zeta_wn = 2.0 * zeta * wn
        self.reset()

    def _discretise(self, dt_s: float) -> tuple:
        """(a11, a12, a21, a22, b1, b2) of the exact zero-order-hold step of ``dt_s``."""
        ad = _expm(self._a * dt_s)
        bd = np.linalg.solve(self._a, (ad - np.eye(2)) @ self._b)
        return (float(ad[0, 0]), float(ad[0, 1]), float(ad[1, 0]), float(ad[1, 1]),
                float(bd[0]), float(bd[1]))

    def _coefficients(self, dt_s: float | None) -> tuple:
        if dt_s is None or dt_s == self.dt_s:
            return self._nominal
        if self._other[0] != dt_s:
            self._other = (dt_s, self._discretise(dt_s))
        return self._other[1]

    def reset(self) -> None:
        """Forget the state; the next :meth:`step` starts at rest on its input."""
        self.value = 0.0
        self.rate = 0.0
        self.acceleration = 0.0
        self._started = False

    @property
    def started(self) -> bool:
        """False until :meth:`start` or the first :meth:`step` after a reset."""
        return self._started

    def start(self, value: float, rate: float = 0.0) -> None:
        """Set the state, e.g. to the vehicle's attitude when the controller engages.

        The filtered command then moves smoothly from there instead of stepping to the first
        input.
        """
        self.value, self.rate, self.acceleration = float(value), float(rate), 0.0
        self._started = True

    def step(self, command: float, dt_s: float | None = None) -> tuple[float, float, float]:
        """Advance ``dt_s`` with ``command`` held; return (value, rate, acceleration) now.

        ``dt_s`` None is the period the filter was built with; 0 does not move the filter
        (the acceleration still answers ``command``). A first call without :meth:`start`
        starts at rest on ``command``.
        """
        if not self._started:
            self.value, self.rate, self._started = command, 0.0, True
        elif dt_s != 0.0:
            a11, a12, a21, a22, b1, b2 = self._coefficients(dt_s)
            value, rate = self.value, self.rate
            self.value = a11 * value + a12 * rate + b1 * command
            self.rate = a21 * value + a22 * rate + b2 * command
        self.acceleration = self._wn2 * (command - self.value) - self._two_zeta_wn * self.rate
        return self.value, self.rate, self.acceleration
