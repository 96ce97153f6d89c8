# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""A law that declares no ``configure`` has its gain record filled from its gains by name."""
from __future__ import annotations

import numpy as np

from anfitsmc_ros.core.controllers import load_gains, registry


def test_the_default_fills_every_field_but_drag_from_the_gain_of_its_name():
    law = registry.get('ftsmc')
    section = load_gains()['ftsmc']
    records = np.zeros(6, dtype=law.dtype)
    records['drag'] = 0.25
    registry.copy_gains(records, section, [1.0] * 6, 0.004)
    for name, _ in law.record:
        expected = np.broadcast_to(np.asarray(section[name], dtype=float), (6,))
        np.testing.assert_array_equal(records[name], expected)
    np.testing.assert_array_equal(records['drag'], np.full(6, 0.25))


def test_the_laws_that_read_their_gains_as_given_use_the_default():
    for name in ('tsmc', 'ftsmc', 'pid'):
        assert registry.get(name).configure is registry.copy_gains
    assert registry.get('anfitsmc').configure is not registry.copy_gains
