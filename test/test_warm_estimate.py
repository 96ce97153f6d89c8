# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""A compilation's announced time: the idle-core estimate, stretched by the machine's load."""
from __future__ import annotations

import os

from anfitsmc_ros.core import warm


def _machine(monkeypatch, load: float | None, cores: int) -> None:
    def getloadavg():
        if load is None:
            raise OSError('no load average here')
        return (load, load, load)
    monkeypatch.setattr(os, 'getloadavg', getloadavg)
    monkeypatch.setattr(os, 'cpu_count', lambda: cores)


def test_an_idle_machine_is_quoted_the_estimate_itself(monkeypatch):
    _machine(monkeypatch, 0.2, 2)
    assert warm._expected(61.0, processes=2) == 'about 61 s'


def test_a_busy_machine_stretches_it_by_load_and_processes_over_cores_and_says_so(monkeypatch):
    _machine(monkeypatch, 8.0, 2)
    assert warm._expected(61.0, processes=2) == \
        'about 305 s at this load (load average 8.0 on 2 cores; 61 s on idle cores)'
    _machine(monkeypatch, 8.0, 16)      # the same load on many cores leaves a core free
    assert warm._expected(61.0, processes=2) == 'about 61 s'


def test_without_a_load_average_it_says_the_figure_is_for_idle_cores(monkeypatch):
    _machine(monkeypatch, None, 2)
    assert warm._expected(19.0) == 'about 19 s on idle cores'


def test_the_estimate_counts_the_first_law_then_each_further_one():
    first_s, further_s = warm.COMPILE_ESTIMATE_S['controller']
    units = [('controller', 'anfitsmc'), ('controller', 'pid'), ('plant', None)]
    assert warm._estimate_s(units) == first_s + further_s + warm.COMPILE_ESTIMATE_S['plant'][0]
