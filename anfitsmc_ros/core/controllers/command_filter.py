# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Second-order command filter for the desired roll and pitch (docs/CONTROL_LAW.md).

``x'' = wn^2 (u - x) - 2 zeta wn x'`` discretised exactly for an input held over one control
period (zero-order hold), so it is stable and accurate at any control rate. It yields the
filtered command and its first two derivatives, which the attitude surfaces need.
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
        The controller's period: one :meth:`step` advances the filter by ``dt_s``.
    """

    def __init__(self, natural_frequency_radps: float, damping: float, dt_s: float):
        wn, zeta = float(natural_frequency_radps), float(damping)
        a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
        b = np.array([0.0, wn * wn])
        ad = _expm(a * dt_s)
        bd = np.linalg.solve(a, (ad - np.eye(2)) @ b)
        self._a11, self._a12 = float(ad[0, 0]), float(ad[0, 1])
        self._a21, self._a22 = float(ad[1, 0]), float(ad[1, 1])
        self._b1, self._b2 = float(bd[0]), float(bd[1])
        self._wn2 = wn * wn
        self._two_zeta_wn = 2.0 * zeta * wn
        self.reset()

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

    def step(self, command: float) -> tuple[float, float, float]:
        """Advance one period with ``command`` held; return (value, rate, acceleration) now.

        A first call without :meth:`start` starts at rest on ``command``.
        """
        if not self._started:
            self.value, self.rate, self._started = command, 0.0, True
        else:
            value, rate = self.value, self.rate
            self.value = self._a11 * value + self._a12 * rate + self._b1 * command
            self.rate = self._a21 * value + self._a22 * rate + self._b2 * command
        self.acceleration = self._wn2 * (command - self.value) - self._two_zeta_wn * self.rate
        return self.value, self.rate, self.acceleration
