# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The event lines between a child and fly (core.events): strict JSON one way, tolerant back."""
from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest

from anfitsmc_ros.core.events import emit_event, format_event, parse_event


def test_an_event_line_is_strict_json_and_reads_back():
    line = format_event('summary', {'steps': np.int64(5), 'p99_ms': math.nan,
                                    'gains': np.array([1.5, math.inf])})
    assert '\n' not in line
    assert json.loads(line) == {'event': 'summary', 'steps': 5, 'p99_ms': None,
                                'gains': [1.5, None]}
    assert parse_event(line) == json.loads(line)


def test_emit_writes_one_flushed_line():
    stream = io.StringIO()
    emit_event('listening', {'port': 14550}, stream)
    emit_event('offboard', stream=stream)
    assert [parse_event(line) for line in stream.getvalue().splitlines()] == [
        {'event': 'listening', 'port': 14550}, {'event': 'offboard'}]


@pytest.mark.parametrize('line', ['', 'plant_sim: [INFO] started', '{"event": 3}', '[1, 2]',
                                  '{"t_s": 1.0}', '{"event": "progress"', '[' * 100000])
def test_anything_else_is_not_an_event(line):
    assert parse_event(line) is None


def test_a_field_cannot_hide_the_name():
    with pytest.raises(ValueError, match="may not be called 'event'"):
        format_event('summary', {'event': 'other'})
