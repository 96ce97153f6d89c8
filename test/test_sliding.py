# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Sign-preserving powers and the epsilon-floored power, against numpy's own arithmetic."""
from __future__ import annotations

import math

import numpy as np
from numpy.testing import assert_allclose

from anfitsmc_ros.core.controllers.sliding import abs_power, floored_power, sig

VALUES = np.array([-3.7, -1.0, -0.25, -1e-9, 0.0, 1e-9, 0.25, 1.0, 3.7])


def test_sig_matches_sign_times_abs_power_for_every_sign():
    for exponent in (1.45, 1.6, 0.55, 2.0 - 1.52, 0.6):
        expected = np.sign(VALUES) * np.abs(VALUES) ** exponent
        got = np.array([sig(float(v), exponent) for v in VALUES])
        assert_allclose(got, expected, rtol=1e-14, atol=0.0)


def test_sig_is_odd_and_zero_at_zero():
    for exponent in (0.3, 1.45, 1.9):
        assert sig(0.0, exponent) == 0.0
        assert sig(-0.0, exponent) == 0.0
        for v in (0.1, 2.5):
            assert sig(-v, exponent) == -sig(v, exponent)
            assert sig(v, exponent) > 0.0


def test_floored_power_is_exact_above_the_floor_and_constant_below():
    exponent, floor = 1.0 - 1.45, 1e-3
    for v in (-2.0, -0.5, -1.001e-3, 1.001e-3, 0.5, 2.0):
        assert_allclose(floored_power(v, exponent, floor), abs(v) ** exponent, rtol=1e-14)
    at_floor = floor ** exponent
    for v in (0.0, -0.0, 1e-12, -1e-12, 5e-4, -5e-4, 1e-3, -1e-3):
        assert_allclose(floored_power(v, exponent, floor), at_floor, rtol=1e-14)
    # The floor is what keeps |de|^(1-n) finite at de = 0.
    assert math.isfinite(floored_power(0.0, exponent, floor))
    assert floored_power(0.0, exponent, floor) == max(0.0, floor) ** exponent


def test_floored_power_floor_is_a_parameter():
    exponent = -0.52
    assert_allclose(floored_power(0.0, exponent, 1e-2), 1e-2 ** exponent, rtol=1e-14)
    assert_allclose(floored_power(0.0, exponent, 1e-4), 1e-4 ** exponent, rtol=1e-14)
    assert floored_power(0.0, exponent, 1e-4) > floored_power(0.0, exponent, 1e-2)


def test_abs_power_at_zero_and_negative():
    assert abs_power(0.0, 0.6) == 0.0
    assert_allclose(abs_power(-0.3, 0.6), 0.3 ** 0.6, rtol=1e-14)
    assert_allclose(abs_power(0.3, 0.6), 0.3 ** 0.6, rtol=1e-14)
