# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Scenario files: reference, initial state, duration, disturbance and fault schedules, rates.

The keys and their rules: docs/CORE.md, section 5. Every malformed file, unknown key or bound
passed (the ``MAX_*`` constants) fails at load with a ConfigError naming the file and the key.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from anfitsmc_ros.core import envelope
from anfitsmc_ros.core.config import (ConfigError, brief, config_dir, get_number, get_vector,
                                      load_yaml, named_document, reject_unknown_keys)
from anfitsmc_ros.core.frames import euler_to_quat
from anfitsmc_ros.core.reference import Helix, Hover, Trajectory, Waypoints, make_trajectory
from anfitsmc_ros.core.schedules import KINDS, MotorFault, Schedule, ScheduleTerm
from anfitsmc_ros.core.timebase import NS_PER_S, control_period_ns
from anfitsmc_ros.core.types import AXES, INPUTS, VehicleState
from anfitsmc_ros.core.vehicle import (ROTOR_LAYOUTS, SCALAR_KEYS, VECTOR_KEYS, VEHICLE_KEYS,
                                       VehicleParams)

#: The scenario flown when none is named.
DEFAULT_SCENARIO = 'paper'
MODELS = ('paper', 'rigid_body')
#: Longest scenario (s): one hour (the envelope's longest time).
MAX_DURATION_S = envelope.SCENARIO_TIME_MAX_S
#: Fastest control rate (Hz): the controller node's own limit.
MAX_CONTROL_RATE_HZ = envelope.CONTROL_RATE_MAX_HZ
#: Most control steps (duration x rate): each is a logged row (~0.5 kB) and a reference knot.
MAX_CONTROL_STEPS = 1_000_000
#: Most RK4 steps (duration / physics_dt_s): an hour at 0.36 ms, tens of minutes of CPU.
MAX_PHYSICS_STEPS = 10_000_000
#: Most entries of disturbances, actuator_faults, motor_faults and phases (each).
MAX_LIST_ENTRIES = 1000
_REQUIRED = ('name', 'duration_s', 'physics_dt_s', 'control_rate_hz', 'model', 'initial_state',
             'reference')
_OPTIONAL = ('description', 'disturbances', 'actuator_faults', 'motor_faults', 'phases',
             'plant_vehicle', 'vehicle', 'plant', 'sensing')
_INITIAL_KEYS = ('position_m', 'velocity_mps', 'euler_rad', 'body_rates_radps')
_TERM_KEYS = ('start_s', 'end_s', 'kind', 'amplitude', 'frequency_hz', 'phase_rad')
_MOTOR_FAULT_KEYS = ('start_s', 'end_s', 'motor', 'effectiveness', 'stuck_speed_radps')
#: Longest motor time constant of ``plant.motor_time_constant_s`` (s).
MAX_MOTOR_TIME_CONSTANT_S = 0.05


@dataclass(frozen=True)
class PlantEffects:
    """What only the plant has (scenario ``plant:``; rigid body only).

    See :class:`~anfitsmc_ros.core.dynamics.RigidBodyModel`. All zero: the nominal rigid body.
    """

    motor_time_constant_s: float = 0.0
    rotor_drag_n_s_per_m: float = 0.0
    body_drag_quadratic_n_s2_per_m2: float = 0.0

    def __bool__(self) -> bool:
        return bool(self.motor_time_constant_s or self.rotor_drag_n_s_per_m
                    or self.body_drag_quadratic_n_s2_per_m2)


@dataclass
class Scenario:
    """A loaded, validated scenario (see the module docstring for the file format)."""

    name: str
    duration_s: float
    physics_dt_s: float
    control_rate_hz: float
    model: str
    initial_state: VehicleState
    reference: dict
    trajectory: Trajectory
    disturbances: Schedule
    actuator_faults: Schedule
    motor_faults: list[MotorFault]
    phases: list[tuple[float, float]]
    source: str = '<scenario>'
    description: str = ''
    #: Factors on the vehicle parameters for the plant only (``plant_vehicle.scale``): the
    #: controller keeps the nominal vehicle, so these are its model errors. Empty: none.
    plant_vehicle_scale: dict = field(default_factory=dict)
    #: Values replacing the vehicle file's for this scenario (``vehicle:``), for the
    #: controller and the plant alike (``rotor_layout: x``). Empty: none.
    vehicle_overrides: dict = field(default_factory=dict)
    #: What only the plant has (``plant:``): motor lag, rotor and body drag.
    plant_effects: PlantEffects = field(default_factory=PlantEffects)
    #: The odometry model (``sensing:``; ``core.sensing.SensingSpec``); None: perfect state.
    sensing: Any = None

    @property
    def physics_dt_ns(self) -> int:
        """The physics step in integer nanoseconds."""
        return int(round(self.physics_dt_s * NS_PER_S))

    @property
    def control_period_ns(self) -> int:
        """The control period in integer nanoseconds."""
        return control_period_ns(self.control_rate_hz)


def scenario_path(value: str | Path = '') -> Path:
    """Resolve the scenario file a node or ``fly`` is asked for.

    ``''`` is the paper scenario; a bare name (``hover``) is ``config/scenarios/<name>.yaml``;
    anything else is a path. A path that does not exist is returned as is, so loading it fails
    with the file named.
    """
    text = str(value).strip() or DEFAULT_SCENARIO
    path = Path(text).expanduser()
    if path.exists() or path.suffix in ('.yaml', '.yml') or len(path.parts) > 1:
        return path
    return config_dir() / 'scenarios' / f'{text}.yaml'


def disturbance_onset_s(scenario: Scenario) -> float | None:
    """When the first disturbance or fault (actuator or motor) starts; None if it has none."""
    starts = [term.start_s for term in scenario.disturbances.terms]
    starts += [term.start_s for term in scenario.actuator_faults.terms]
    starts += [fault.start_s for fault in scenario.motor_faults]
    return min(starts) if starts else None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Raises
    ------
    ConfigError
        Naming the file and the key of the first problem found.
    """
    return scenario_from_dict(load_yaml(path), path)


def scenario_from_dict(data: dict, source: str | Path = '<scenario>') -> Scenario:
    """Validate a scenario mapping (the content of a scenario file)."""
    source = str(source)
    name, description = named_document(data, _REQUIRED, _OPTIONAL, source)
    duration_s = get_number(data, 'duration_s', source, positive=True, maximum=MAX_DURATION_S)
    physics_dt_s = get_number(data, 'physics_dt_s', source, positive=True, maximum=0.1)
    control_rate_hz = get_number(data, 'control_rate_hz', source,
                                 minimum=envelope.CONTROL_RATE_MIN_HZ,
                                 maximum=MAX_CONTROL_RATE_HZ)
    physics_dt_ns = int(round(physics_dt_s * NS_PER_S))
    if physics_dt_ns <= 0 or abs(physics_dt_s * NS_PER_S - physics_dt_ns) > 1e-3:
        raise ConfigError(source, 'physics_dt_s',
                          f'must be a whole number of nanoseconds, got {physics_dt_s}')
    period_ns = control_period_ns(control_rate_hz)
    if period_ns % physics_dt_ns != 0:
        raise ConfigError(source, 'control_rate_hz',
                          f'the control period ({period_ns} ns) must be a whole multiple of '
                          f'physics_dt_s ({physics_dt_ns} ns)')
    duration_ns = int(round(duration_s * NS_PER_S))
    if duration_ns // period_ns + 1 > MAX_CONTROL_STEPS:
        raise ConfigError(source, 'duration_s',
                          f'{duration_s:g} s at {control_rate_hz:g} Hz is more than '
                          f'{MAX_CONTROL_STEPS} control steps')
    if duration_ns // physics_dt_ns > MAX_PHYSICS_STEPS:
        raise ConfigError(source, 'physics_dt_s',
                          f'{duration_s:g} s in steps of {physics_dt_s:g} s is more than '
                          f'{MAX_PHYSICS_STEPS} physics steps')
    model = data['model']
    if not isinstance(model, str) or model not in MODELS:
        raise ConfigError(source, 'model',
                          f'must be one of {", ".join(MODELS)}, got {brief(model)}')
    initial_state = _initial_state(data['initial_state'], source)
    reference = data['reference']
    trajectory = make_trajectory(reference, source, duration_s=duration_s)
    disturbances = Schedule(_terms(data.get('disturbances', []), 'disturbances', 'axes', AXES,
                                   source), len(AXES))
    actuator_faults = Schedule(_terms(data.get('actuator_faults', []), 'actuator_faults',
                                      'input', INPUTS, source), len(INPUTS))
    motor_faults = _motor_faults(data.get('motor_faults', []), source)
    if motor_faults and model != 'rigid_body':
        raise ConfigError(source, 'motor_faults',
                          "need model: rigid_body (the paper's model has no motors)")
    phases = _phases(data.get('phases', [[0.0, duration_s]]), duration_s, source)
    plant_vehicle_scale = _plant_vehicle_scale(data.get('plant_vehicle', {}), source)
    vehicle_overrides = _vehicle_overrides(data.get('vehicle', {}), source)
    plant_effects = _plant_effects(data.get('plant', {}), source)
    if plant_effects and model != 'rigid_body':
        raise ConfigError(source, 'plant', "needs model: rigid_body (the paper's model has no "
                          'motors and its own drag)')
    _check_envelope(initial_state, trajectory, disturbances, actuator_faults, motor_faults,
                    plant_effects, duration_s, physics_dt_s, source)
    sensing = None
    if 'sensing' in data:
        from anfitsmc_ros.core.sensing import sensing_from_dict
        sensing = sensing_from_dict(data['sensing'], period_ns, source)
    return Scenario(name=name, duration_s=duration_s, physics_dt_s=physics_dt_s,
                    control_rate_hz=control_rate_hz, model=model, initial_state=initial_state,
                    reference=dict(reference), trajectory=trajectory, disturbances=disturbances,
                    actuator_faults=actuator_faults, motor_faults=motor_faults, phases=phases,
                    source=source, description=description,
                    plant_vehicle_scale=plant_vehicle_scale, vehicle_overrides=vehicle_overrides,
                    plant_effects=plant_effects, sensing=sensing)


def _initial_state(spec, source: str) -> VehicleState:
    if not isinstance(spec, dict):
        raise ConfigError(source, 'initial_state', 'must be a mapping with position_m')
    reject_unknown_keys(spec, 'initial_state', _INITIAL_KEYS, source)
    keyed = {f'initial_state.{k}': v for k, v in spec.items()}

    def vector(key: str, required: bool = False) -> list[float]:
        name = f'initial_state.{key}'
        if key not in spec and not required:
            return [0.0, 0.0, 0.0]
        return get_vector(keyed, name, source, 3)

    euler = vector('euler_rad')
    for axis, angle in zip(('roll', 'pitch', 'yaw'), euler):
        _bounded(f'initial_state.euler_rad[{"rpy".index(axis[0])}]', angle,
                 envelope.ANGLE_MAX_RAD, 'rad', source)
    if abs(euler[1]) >= math.pi / 2:
        raise ConfigError(source, 'initial_state.euler_rad[1]',
                          'pitch must be within (-pi/2, pi/2) '
                          '(ZYX Euler angles are singular there)')
    return VehicleState(np.array(vector('position_m', required=True)),
                        np.array(vector('velocity_mps')), euler_to_quat(*euler),
                        np.array(vector('body_rates_radps')))


def _bounded(key: str, value: float, limit: float, unit: str, source: str,
             name: str = '') -> None:
    """Refuse ``|value| > limit`` naming the key, the value and the envelope's bound.

    ``name`` is the quantity in the bound (the key's last part if empty).
    """
    problem = envelope.magnitude_problem(value, limit, unit, name or key.rsplit('.', 1)[-1])
    if problem:
        raise ConfigError(source, key, problem)


def _check_envelope(initial: VehicleState, trajectory: Trajectory, disturbances: Schedule,
                    actuator_faults: Schedule, motor_faults: list[MotorFault],
                    plant_effects: PlantEffects, duration_s: float, physics_dt_s: float,
                    source: str) -> None:
    """Every number of the scenario inside the physical envelope (docs/SYSTEM_RULES.md).

    Checked where the file enters, so a typo (``yaw_rad: 1e300``) is refused naming the key
    instead of flying a nonsense (or non-finite) flight, and a campaign's draws, built into a
    scenario at each edge of their distribution, are bounded by the same table.
    """
    position, speed, rate = envelope.POSITION_MAX_M, envelope.SPEED_MAX_MPS, \
        envelope.BODY_RATE_MAX_RADPS
    for axis, value in zip('xyz', initial.position_m):
        _bounded(f'initial_state.position_m[{"xyz".index(axis)}]', value, position, 'm', source)
    _bounded('initial_state.velocity_mps', float(np.linalg.norm(initial.velocity_mps)),
             speed, 'm/s', source, 'speed')
    for i, value in enumerate(initial.body_rates_radps):
        _bounded(f'initial_state.body_rates_radps[{i}]', value, rate, 'rad/s', source)
    _check_trajectory(trajectory, duration_s, source)
    nyquist_hz = 0.5 / physics_dt_s
    for list_key, schedule, limits in (
            ('disturbances', disturbances,
             [(envelope.ACCELERATION_MAX_MPS2, 'm/s^2')] * 3
             + [(envelope.YAW_ACCELERATION_MAX_RADPS2, 'rad/s^2')] * 3),
            ('actuator_faults', actuator_faults,
             [(envelope.FORCE_MAX_N, 'N')] + [(envelope.TORQUE_MAX_NM, 'N*m')] * 3)):
        for i, term in enumerate(schedule.terms):
            key = f'{list_key}[{i}]'
            _bounded(f'{key}.start_s', term.start_s, envelope.SCENARIO_TIME_MAX_S, 's', source)
            if math.isfinite(term.end_s):
                _bounded(f'{key}.end_s', term.end_s, envelope.SCENARIO_TIME_MAX_S, 's', source)
            limit, unit = min(limits[c] for c in term.channels)
            _bounded(f'{key}.amplitude', term.amplitude, limit, unit, source)
            if term.frequency_hz > nyquist_hz:   # the RK4 steps would alias it
                raise ConfigError(source, f'{key}.frequency_hz',
                                  f"{term.frequency_hz:.6g} Hz is above the physics step's "
                                  f'Nyquist rate ({nyquist_hz:g} Hz = 0.5 / physics_dt_s)')
            _bounded(f'{key}.phase_rad', term.phase_rad, envelope.ANGLE_MAX_RAD, 'rad', source)
    for i, fault in enumerate(motor_faults):
        key = f'motor_faults[{i}]'
        _bounded(f'{key}.start_s', fault.start_s, envelope.SCENARIO_TIME_MAX_S, 's', source)
        if math.isfinite(fault.end_s):
            _bounded(f'{key}.end_s', fault.end_s, envelope.SCENARIO_TIME_MAX_S, 's', source)
        if fault.stuck_speed_radps is not None:
            _bounded(f'{key}.stuck_speed_radps', fault.stuck_speed_radps,
                     envelope.VEHICLE_MAXIMA['motor_speed_max_radps'], 'rad/s', source)
    for name in ('rotor_drag_n_s_per_m', 'body_drag_quadratic_n_s2_per_m2'):
        _bounded(f'plant.{name}', getattr(plant_effects, name), envelope.PLANT_DRAG_MAX, '',
                 source)


def _check_trajectory(trajectory: Trajectory, duration_s: float, source: str) -> None:
    """Check a reference's numbers, and the speeds and accelerations they make."""
    position, speed, rate = envelope.POSITION_MAX_M, envelope.SPEED_MAX_MPS, \
        envelope.BODY_RATE_MAX_RADPS
    angle, acceleration = envelope.ANGLE_MAX_RAD, envelope.ACCELERATION_MAX_MPS2
    if isinstance(trajectory, Helix):
        for key, value, limit, unit in (
                ('radius_m', trajectory.radius_m, position, 'm'),
                ('center_m[0]', trajectory.center_m[0], position, 'm'),
                ('center_m[1]', trajectory.center_m[1], position, 'm'),
                ('start_altitude_m', trajectory.start_altitude_m, position, 'm'),
                ('climb_rate_mps', trajectory.climb_rate_mps, speed, 'm/s'),
                ('angular_rate_radps', trajectory.angular_rate_radps, rate, 'rad/s'),
                ('yaw_rad', trajectory.yaw_rad, angle, 'rad'),
                ('yaw_rate_radps', trajectory.yaw_rate_radps, rate, 'rad/s')):
            _bounded(f'reference.{key}', value, limit, unit, source)
        # What the numbers make: the farthest point, the speed and the centripetal pull.
        r, w = trajectory.radius_m, trajectory.angular_rate_radps
        for axis in (0, 1):
            _bounded(f'reference (|center_m[{axis}]| + radius_m)',
                     abs(trajectory.center_m[axis]) + r, position, 'm', source, 'position')
        _bounded('reference (altitude at the end: start_altitude_m + climb_rate_mps * '
                 'duration_s)', trajectory.start_altitude_m
                 + trajectory.climb_rate_mps * duration_s, position, 'm', source, 'position')
        _bounded('reference (speed: hypot(radius_m * angular_rate_radps, climb_rate_mps))',
                 math.hypot(r * w, trajectory.climb_rate_mps), speed, 'm/s', source, 'speed')
        _bounded('reference (acceleration: radius_m * angular_rate_radps^2)', r * w * w,
                 acceleration, 'm/s^2', source, 'acceleration')
    elif isinstance(trajectory, Hover):
        for axis, value in enumerate(trajectory.position_m):
            _bounded(f'reference.position_m[{axis}]', value, position, 'm', source)
        _bounded('reference.yaw_rad', trajectory.yaw_rad, angle, 'rad', source)
    elif isinstance(trajectory, Waypoints):
        for i, (time_s, point, yaw) in enumerate(zip(trajectory.times_s, trajectory.positions_m,
                                                     trajectory.yaws_rad)):
            key = f'reference.waypoints[{i}]'
            _bounded(f'{key}.time_s', time_s, envelope.SCENARIO_TIME_MAX_S, 's', source)
            for axis, value in enumerate(point):
                _bounded(f'{key}.position_m[{axis}]', value, position, 'm', source)
            _bounded(f'{key}.yaw_rad', yaw, angle, 'rad', source)
            if i == 0:
                continue
            # A rest-to-rest minimum-jerk segment peaks at 1.875 d / T in speed and
            # 10 / sqrt(3) d / T^2 in acceleration (d the distance, T the span).
            span_s = time_s - trajectory.times_s[i - 1]
            distance_m = float(np.linalg.norm(point - trajectory.positions_m[i - 1]))
            turn_rad = abs(yaw - trajectory.yaws_rad[i - 1])
            _bounded(f'{key} (peak speed from waypoints[{i - 1}])',
                     1.875 * distance_m / span_s, speed, 'm/s', source, 'speed')
            _bounded(f'{key} (peak acceleration from waypoints[{i - 1}])',
                     10.0 / math.sqrt(3.0) * distance_m / span_s ** 2, acceleration, 'm/s^2',
                     source, 'acceleration')
            _bounded(f'{key} (peak yaw rate from waypoints[{i - 1}])',
                     1.875 * turn_rad / span_s, rate, 'rad/s', source, 'yaw rate')


def _window(keyed: dict, key: str, source: str) -> tuple[float, float]:
    start = get_number(keyed, f'{key}.start_s', source, minimum=0.0)
    end = math.inf
    if f'{key}.end_s' in keyed:
        end = get_number(keyed, f'{key}.end_s', source)
        if end <= start:
            raise ConfigError(source, f'{key}.end_s', f'must be > start_s ({start}), got {end}')
    return start, end


def _entries(entries, list_key: str, source: str) -> list:
    if entries is None:
        return []
    if not isinstance(entries, list):
        raise ConfigError(source, list_key, 'must be a list of mappings')
    if len(entries) > MAX_LIST_ENTRIES:
        raise ConfigError(source, list_key,
                          f'has {len(entries)} entries, more than the limit {MAX_LIST_ENTRIES}')
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise ConfigError(source, f'{list_key}[{i}]', 'must be a mapping')
    return entries


def _terms(entries, list_key: str, channel_key: str, names: tuple[str, ...],
           source: str) -> list[ScheduleTerm]:
    terms = []
    allowed = _TERM_KEYS + (channel_key,)
    for i, entry in enumerate(_entries(entries, list_key, source)):
        key = f'{list_key}[{i}]'
        reject_unknown_keys(entry, key, allowed, source)
        keyed = {f'{key}.{k}': v for k, v in entry.items()}
        start, end = _window(keyed, key, source)
        if channel_key not in entry:
            raise ConfigError(source, f'{key}.{channel_key}', 'is missing')
        raw = entry[channel_key]
        # Disturbances name several axes ([x, y, z]); a fault names one input.
        chosen = raw if channel_key == 'axes' else [raw]
        if (channel_key == 'axes' and (not isinstance(raw, list) or not raw)) or any(
                c not in names for c in chosen):
            expected = (f'a non-empty list of {", ".join(names)}' if channel_key == 'axes'
                        else f'one of {", ".join(names)}')
            raise ConfigError(source, f'{key}.{channel_key}',
                              f'must be {expected}, got {brief(raw)}')
        if len(set(chosen)) != len(chosen):
            raise ConfigError(source, f'{key}.{channel_key}',
                              f'names a channel twice: {brief(raw)}')
        kind = entry.get('kind')
        if kind not in KINDS:
            raise ConfigError(source, f'{key}.kind',
                              f'must be one of {", ".join(KINDS)}, got {brief(kind)}')
        amplitude = get_number(keyed, f'{key}.amplitude', source)
        frequency_hz, phase_rad = 0.0, 0.0
        if kind == 'constant':
            for name in ('frequency_hz', 'phase_rad'):
                if name in entry:
                    raise ConfigError(source, f'{key}.{name}', 'has no meaning for kind constant')
        else:
            frequency_hz = get_number(keyed, f'{key}.frequency_hz', source, minimum=0.0)
            if 'phase_rad' in entry:
                phase_rad = get_number(keyed, f'{key}.phase_rad', source)
        terms.append(ScheduleTerm(start, end, tuple(names.index(c) for c in chosen), kind,
                                  amplitude, frequency_hz, phase_rad))
    return terms


def _motor_faults(entries, source: str) -> list[MotorFault]:
    faults = []
    for i, entry in enumerate(_entries(entries, 'motor_faults', source)):
        key = f'motor_faults[{i}]'
        reject_unknown_keys(entry, key, _MOTOR_FAULT_KEYS, source)
        keyed = {f'{key}.{k}': v for k, v in entry.items()}
        start, end = _window(keyed, key, source)
        motor = entry.get('motor')
        if isinstance(motor, bool) or motor not in (1, 2, 3, 4):
            raise ConfigError(source, f'{key}.motor',
                              f'must be 1, 2, 3 or 4, got {brief(motor)}')
        if ('effectiveness' in entry) == ('stuck_speed_radps' in entry):
            raise ConfigError(source, key, 'needs one of effectiveness (a loss) or '
                              'stuck_speed_radps (a stuck motor)')
        if 'stuck_speed_radps' in entry:
            stuck = get_number(keyed, f'{key}.stuck_speed_radps', source, minimum=0.0)
            faults.append(MotorFault(start, end, int(motor), stuck_speed_radps=stuck))
            continue
        effectiveness = get_number(keyed, f'{key}.effectiveness', source, minimum=0.0,
                                   maximum=1.0)
        faults.append(MotorFault(start, end, int(motor), effectiveness))
    return faults


def _vehicle_overrides(spec, source: str) -> dict:
    if not isinstance(spec, dict):
        raise ConfigError(source, 'vehicle', 'must be a mapping of vehicle parameter -> value')
    reject_unknown_keys(spec, 'vehicle', VEHICLE_KEYS, source)
    layout = spec.get('rotor_layout', ROTOR_LAYOUTS[0])
    if not isinstance(layout, str) or layout not in ROTOR_LAYOUTS:
        raise ConfigError(source, 'vehicle.rotor_layout',
                          f'must be one of {", ".join(ROTOR_LAYOUTS)}, got {brief(layout)}')
    return dict(spec)


def _plant_effects(spec, source: str) -> PlantEffects:
    if not isinstance(spec, dict):
        raise ConfigError(source, 'plant', 'must be a mapping')
    names = tuple(f.name for f in dataclasses.fields(PlantEffects))
    reject_unknown_keys(spec, 'plant', names, source)
    keyed = {f'plant.{k}': v for k, v in spec.items()}
    values = {name: get_number(keyed, f'plant.{name}', source, minimum=0.0)
              for name in spec}
    tau = values.get('motor_time_constant_s', 0.0)
    if tau > MAX_MOTOR_TIME_CONSTANT_S:
        raise ConfigError(source, 'plant.motor_time_constant_s',
                          f'must be <= {MAX_MOTOR_TIME_CONSTANT_S} s, got {tau}')
    return PlantEffects(**values)


def check_gains_rate(scenario: Scenario, gains: dict, gains_source: str | Path) -> None:
    """Refuse a named gains file whose ``control_rate_hz`` is not the scenario's.

    A simulated flight (``sim``, ``fly --scenario``) runs at its scenario's rate: the plant
    steps, the reference's knots and the control period are all that rate, so a gains file
    asking for another one cannot be honoured and is not silently overruled either.
    """
    if 'control_rate_hz' not in gains:
        return
    rate_hz = float(gains['control_rate_hz'])
    if rate_hz != scenario.control_rate_hz:
        raise ConfigError(gains_source, 'control_rate_hz',
                          f"{rate_hz:g} Hz differs from the scenario's "
                          f'{scenario.control_rate_hz:g} Hz ({scenario.source}): a simulated '
                          "flight runs at its scenario's rate (remove the key or make them "
                          'equal)')


def flown_vehicle(scenario: Scenario, vehicle: VehicleParams) -> VehicleParams:
    """Return the vehicle the controller flies.

    It is ``vehicle`` with the scenario's ``vehicle:`` values.

    Raises
    ------
    ConfigError
        If the result is not a valid vehicle (naming the scenario).
    """
    if not scenario.vehicle_overrides:
        return vehicle
    return VehicleParams.from_mapping({**vehicle.to_mapping(), **scenario.vehicle_overrides},
                                      f'{scenario.source} (vehicle)')


def _plant_vehicle_scale(spec, source: str) -> dict:
    if not isinstance(spec, dict):
        raise ConfigError(source, 'plant_vehicle', 'must be a mapping with a scale mapping')
    reject_unknown_keys(spec, 'plant_vehicle', ('scale',), source)
    scale = spec.get('scale', {})
    if not isinstance(scale, dict):
        raise ConfigError(source, 'plant_vehicle.scale',
                          'must be a mapping of vehicle parameter -> factor')
    reject_unknown_keys(scale, 'plant_vehicle.scale', SCALAR_KEYS + VECTOR_KEYS, source)
    keyed = {f'plant_vehicle.scale.{k}': v for k, v in scale.items()}
    factors: dict = {}
    for name in scale:
        key = f'plant_vehicle.scale.{name}'
        factors[name] = (get_vector(keyed, key, source, 3, positive=True) if name in VECTOR_KEYS
                         else get_number(keyed, key, source, positive=True))
    return factors


def _phases(spec, duration_s: float, source: str) -> list[tuple[float, float]]:
    if not isinstance(spec, list) or not spec:
        raise ConfigError(source, 'phases', 'must be a non-empty list of [start_s, end_s]')
    if len(spec) > MAX_LIST_ENTRIES:
        raise ConfigError(source, 'phases',
                          f'has {len(spec)} entries, more than the limit {MAX_LIST_ENTRIES}')
    phases = []
    for i, phase in enumerate(spec):
        key = f'phases[{i}]'
        if not isinstance(phase, list) or len(phase) != 2:
            raise ConfigError(source, key, f'must be [start_s, end_s], got {brief(phase)}')
        start, end = get_vector({key: phase}, key, source, 2, minimum=0.0, maximum=duration_s)
        if end <= start:
            raise ConfigError(source, key, f'end ({end}) must be > start ({start})')
        if phases and start < phases[-1][1]:
            raise ConfigError(source, key, f'overlaps or precedes {list(phases[-1])}')
        phases.append((start, end))
    return phases
