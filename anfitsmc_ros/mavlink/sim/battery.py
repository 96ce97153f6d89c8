# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated vehicle's battery: a constant current while armed, a linear voltage curve."""
from __future__ import annotations

#: Cell voltage (V) full and empty: LiPo, linear in between (a model, not a discharge curve).
CELL_FULL_V = 4.2
CELL_EMPTY_V = 3.5


class Battery:
    """One pack drained at ``current_a`` while armed.

    Parameters
    ----------
    cells : int
        Cells in series.
    capacity_mah : float
    current_a : float
        Current drawn while armed (disarmed: none).
    """

    def __init__(self, cells: int, capacity_mah: float, current_a: float):
        self.cells = int(cells)
        self.capacity_mah = float(capacity_mah)
        self.armed_current_a = float(current_a)
        self.consumed_mah = 0.0
        self.current_a = 0.0

    def update(self, dt_s: float, armed: bool) -> None:
        """Drain for ``dt_s`` seconds (s) armed or not."""
        self.current_a = self.armed_current_a if armed else 0.0
        self.consumed_mah = min(self.capacity_mah,
                                self.consumed_mah + self.current_a * dt_s / 3.6)

    @property
    def remaining_pct(self) -> float:
        """Charge left (%)."""
        return 100.0 * (1.0 - self.consumed_mah / self.capacity_mah)

    @property
    def voltage_v(self) -> float:
        """Pack voltage (V), linear in the charge left."""
        frac = self.remaining_pct / 100.0
        return self.cells * (CELL_EMPTY_V + frac * (CELL_FULL_V - CELL_EMPTY_V))
