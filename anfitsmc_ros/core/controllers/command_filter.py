# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Second-order command filter for the desired roll and pitch (docs/CONTROL_LAW.md).

``x'' = wn^2 (u - x) - 2 zeta wn x'`` discretised exactly for an input held over one control
period (zero-order hold), so it is stable and accurate at any control rate. It yields the
filtered command and its first two derivatives, which the attitude surfaces need. A step of
another length (a late or early sample) is discretised exactly for that length. The
coefficients are computed here in Python (numpy's matrix exponential and solve) and read by the
compiled :func:`filter_step`, the one step of the filter the controller's kernel and this class
both run.
"""
from __future__ import annotations

import math

import numpy as np

from anfitsmc_ros.core.jit import kernel


def matrix_exponential(matrix: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small matrices only).

    The discretisations of the core (the command filters, the three-rotor flight's LQR) use it:
    numpy has none and scipy is not a dependency.
    """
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


#: Columns of a coefficient row: the step it is for, the ZOH step (a11, a12, a21, a22, b1, b2),
#: and wn^2, 2 zeta wn of the acceleration.
COEFFICIENT_COLUMNS = ('step_s', 'a11', 'a12', 'a21', 'a22', 'b1', 'b2', 'wn2', 'two_zeta_wn')
#: Columns of a filter's state row: value, rate, acceleration, started (1.0) or not (0.0).
STATE_COLUMNS = ('value', 'rate', 'acceleration', 'started')


@kernel
def filter_step(state: np.ndarray, coefficients: np.ndarray, command: float,
                move: bool) -> None:
    """Advance one filter's ``state`` row (STATE_COLUMNS) with ``command`` held (kernel).

    ``coefficients`` is a row of COEFFICIENT_COLUMNS; ``move`` False (a step of length 0) leaves
    value and rate, the acceleration still answers ``command``. A filter not started starts at
    rest on ``command``.
    """
    if state[3] == 0.0:
        state[0], state[1], state[3] = command, 0.0, 1.0
    elif move:
        value, rate = state[0], state[1]
        state[0] = coefficients[1] * value + coefficients[2] * rate + coefficients[5] * command
        state[1] = coefficients[3] * value + coefficients[4] * rate + coefficients[6] * command
    state[2] = coefficients[7] * (command - state[0]) - coefficients[8] * state[1]


class CommandFilter:
    """One second-order filter channel with exact zero-order-hold discretisation.

    Parameters
    ----------
    natural_frequency_radps, damping
        ``wn`` (rad/s) and ``zeta`` (-).
    dt_s
        The controller's period: one :meth:`step` advances the filter by ``dt_s`` unless
        told another step length.
    states, index
        Where the state lives: row ``index`` of a (n, 4) array of STATE_COLUMNS (a controller
        keeps both of its filters in one array its kernel mutates); default: an own array.

    Notes
    -----
    :attr:`coefficients` (2, 9) holds the rows of COEFFICIENT_COLUMNS the kernel reads: row 0
    for ``dt_s``, row 1 for the last other step length asked for (:meth:`prepare`).
    """

    def __init__(self, natural_frequency_radps: float, damping: float, dt_s: float,
                 states: np.ndarray | None = None, index: int = 0):
        wn, zeta = float(natural_frequency_radps), float(damping)
        self._a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
        self._b = np.array([0.0, wn * wn])
        self.dt_s = float(dt_s)
        self.coefficients = np.full((2, len(COEFFICIENT_COLUMNS)), math.nan)
        self.coefficients[:, 7] = wn * wn
        self.coefficients[:, 8] = 2.0 * zeta * wn
        self.coefficients[0, :7] = (self.dt_s, *self._discretise(self.dt_s))
        self._states = np.zeros((1, len(STATE_COLUMNS))) if states is None else states
        self._index = index
        self.reset()

    def _discretise(self, dt_s: float) -> tuple:
        """(a11, a12, a21, a22, b1, b2) of the exact zero-order-hold step of ``dt_s``."""
        ad = matrix_exponential(self._a * dt_s)
        bd = np.linalg.solve(self._a, (ad - np.eye(2)) @ self._b)
        return (float(ad[0, 0]), float(ad[0, 1]), float(ad[1, 0]), float(ad[1, 1]),
                float(bd[0]), float(bd[1]))

    def prepare(self, dt_s: float | None) -> int:
        """Return the coefficient row for a step of ``dt_s`` (None: the period), making it."""
        if dt_s is None or dt_s == self.dt_s:
            return 0
        if self.coefficients[1, 0] != dt_s:
            # One other length is kept: jittered stamps come in runs.
            self.coefficients[1, :7] = (dt_s, *self._discretise(dt_s))
        return 1

    @property
    def state(self) -> np.ndarray:
        """The state row (STATE_COLUMNS), a view the kernels mutate."""
        return self._states[self._index]

    @property
    def value(self) -> float:
        """Filtered command."""
        return float(self._states[self._index, 0])

    @property
    def rate(self) -> float:
        """Its first derivative."""
        return float(self._states[self._index, 1])

    @property
    def acceleration(self) -> float:
        """Its second derivative after the last step."""
        return float(self._states[self._index, 2])

    def reset(self) -> None:
        """Forget the state; the next :meth:`step` starts at rest on its input."""
        self._states[self._index] = 0.0

    @property
    def started(self) -> bool:
        """False until :meth:`start` or the first :meth:`step` after a reset."""
        return bool(self._states[self._index, 3] != 0.0)

    def start(self, value: float, rate: float = 0.0) -> None:
        """Set the state, e.g. to the vehicle's attitude when the controller engages.

        The filtered command then moves smoothly from there instead of stepping to the first
        input.
        """
        self._states[self._index] = (float(value), float(rate), 0.0, 1.0)

    def step(self, command: float, dt_s: float | None = None) -> tuple[float, float, float]:
        """Advance ``dt_s`` with ``command`` held; return (value, rate, acceleration) now.

        ``dt_s`` None is the period the filter was built with; 0 does not move the filter
        (the acceleration still answers ``command``). A first call without :meth:`start`
        starts at rest on ``command``.
        """
        move = dt_s != 0.0
        row = self.prepare(dt_s) if move else 0
        state = self.state
        filter_step(state, self.coefficients[row], float(command), move)
        return float(state[0]), float(state[1]), float(state[2])
