# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The flight description a bag carries (scenario, controller, phases, onsets), keys, errors."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

from anfitsmc_ros.core.config import parameter_text

#: Sidecar file in the bag directory with the flight description (YAML mapping).
FLIGHT_INFO_FILE = 'flight.yaml'
#: Key of the same description in metadata.yaml's custom_data.
FLIGHT_INFO_KEY = 'anfitsmc_ros.flight'
#: Key in custom_data of the messages lost per topic (YAML mapping, ``{}`` = none).
LOST_KEY = 'anfitsmc_ros.lost_messages'
INTERNALS_TOPIC = 'controller/internals'
DISTURBANCE_TOPIC = 'plant/disturbance'
#: The plant's rotor faults as it flies them (plant_sim): a
#: std_msgs/Float64MultiArray whose ``layout.dim`` labels these fields (label, size) in order.
#: ``stuck_speed_radps`` is NaN for a motor that is not stuck.
#: Sent at the plant's first step and at the first step after each change (a step function).
MOTOR_FAULTS_TOPIC = 'plant/motor_faults'
MOTOR_FAULTS_LAYOUT: tuple[tuple[str, int], ...] = (
    ('stamp_s', 1),                  # the plant time of the odometry published with it (s)
    ('motor_effectiveness', 4),      # share of its healthy thrust and torque, motors 1..4
    ('stuck_speed_radps', 4),        # the speed a stuck motor is held at (NaN: free)
)


class BagError(ValueError):
    """A bag is missing, unfinished or lacks what was asked for; the message says which."""


class TornBagError(BagError):
    """A bag whose MCAP was not finished or was cut: ``--reindex`` repairs it."""


def _torn(bag_dir: Path, problem: str) -> TornBagError:
    return TornBagError(f'{problem}; repair it with: python -m anfitsmc_ros.bag --reindex '
                        f'{bag_dir}')


# --- the flight description -----------------------------------------------------------------

def flight_info(scenario, controller: str) -> dict:
    """Return the description a bag carries of its flight, from a ``core.scenario.Scenario``.

    Returns ``{'scenario', 'controller', 'control_rate_hz', 'duration_s', 'phases_s':
    [[start, end], ...], 'events': [{'t_s', 'label'}, ...]}``; events are the onsets of the
    disturbance terms, actuator faults and motor faults, sorted by time.
    """
    events: list[tuple[float, str]] = []
    for term in getattr(scenario.disturbances, 'terms', ()):
        events.append((float(term.start_s), 'disturbance'))
    for term in getattr(scenario.actuator_faults, 'terms', ()):
        events.append((float(term.start_s), 'actuator fault'))
    for fault in scenario.motor_faults:
        events.append((float(fault.start_s), f'motor {fault.motor} at {fault.effectiveness:g}'))
    unique = sorted(set(events))
    return {
        'scenario': str(scenario.name),
        'controller': str(controller),
        'control_rate_hz': float(scenario.control_rate_hz),
        'duration_s': float(scenario.duration_s),
        'phases_s': [[float(a), float(b)] for a, b in scenario.phases],
        'events': [{'t_s': t, 'label': label} for t, label in unique],
    }


def recorder_parameters(info: dict) -> list[str]:
    """Return the ``--ros-args`` ``-p`` arguments that hand ``info`` to the recorder.

    ``info`` is a flight description (see :func:`flight_info`). The recorder stores it as
    ``flight.yaml`` beside the bag and in metadata.yaml's custom_data.
    """
    args = []
    for key in ('scenario', 'controller'):
        if info.get(key):
            args += ['-p', f'flight.{key}:={parameter_text(str(info[key]))}']
    for key in ('control_rate_hz', 'duration_s'):
        if info.get(key) is not None:
            args += ['-p', f'flight.{key}:={float(info[key])!r}']
    phases = [float(v) for phase in info.get('phases_s', []) for v in phase]
    if phases:
        args += ['-p', 'flight.phases_s:=[' + ','.join(repr(v) for v in phases) + ']']
    events = info.get('events', [])
    if events:
        args += ['-p', 'flight.event_times_s:=['
                 + ','.join(repr(float(e['t_s'])) for e in events) + ']']
        args += ['-p', 'flight.event_labels:='
                 + parameter_text([str(e['label']) for e in events])]
    return args


def make_flight_info(scenario: str = '', controller: str = '',
                     control_rate_hz: float | None = None, duration_s: float | None = None,
                     phases_s: Sequence[float] = (), event_times_s: Sequence[float] = (),
                     event_labels: Sequence[str] = ()) -> dict:
    """Build the description from flat values (the recorder's parameters), checking them.

    ``phases_s`` is flat ``[start0, end0, start1, end1, ...]``.
    """
    phases_s = list(phases_s or [])
    if len(phases_s) % 2:
        raise ValueError(f'flight.phases_s must hold start/end pairs, got {len(phases_s)} values')
    values = phases_s + list(event_times_s or [])
    if not all(math.isfinite(v) for v in values):
        raise ValueError('flight.phases_s / flight.event_times_s must be finite')
    if len(event_times_s or []) != len(event_labels or []):
        raise ValueError(f'flight.event_times_s has {len(event_times_s or [])} values, '
                         f'flight.event_labels {len(event_labels or [])}: they must pair up')
    info: dict[str, Any] = {}
    if scenario:
        info['scenario'] = scenario
    if controller:
        info['controller'] = controller
    if control_rate_hz is not None:
        info['control_rate_hz'] = float(control_rate_hz)
    if duration_s is not None:
        info['duration_s'] = float(duration_s)
    if phases_s:
        info['phases_s'] = [[float(phases_s[i]), float(phases_s[i + 1])]
                            for i in range(0, len(phases_s), 2)]
    if event_times_s:
        info['events'] = [{'t_s': float(t), 'label': str(label)}
                          for t, label in zip(event_times_s, event_labels)]
    return info


# --- reading ------------------------------------------------------------------------------
