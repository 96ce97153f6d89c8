# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated vehicle's parameter protocol: its settings under the firmware's names.

The table is built from the live ``SimConfig`` each time, from :data:`FIELD_PARAMS` or a
field's ``mavlink_param`` metadata; a mapping naming an unknown field, or two parameters of one
name, raise :class:`ParamTableError`. Types, units and requests: docs/HARDWARE.md, section 7.
"""
from __future__ import annotations

import dataclasses
import math
import struct
from collections import Counter
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError
from anfitsmc_ros.mavlink import modes
from anfitsmc_ros.mavlink.wire import param_name

INT8 = mavlink.MAV_PARAM_TYPE_INT8
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT32 = mavlink.MAV_PARAM_TYPE_INT32
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INTEGER_TYPES = (INT8, INT16, INT32)
#: PX4's COM_OBL_RC_ACT values of the sim's offboard_loss_action.
PX4_LOSS_ACTIONS = {'land': 4, 'hold': 5}

# unit: (config value -> firmware value, firmware value -> config value)
_UNITS = {
    None: (float, float),
    'deg': (math.degrees, math.radians),
    'cdeg': (lambda rad: math.degrees(rad) * 100.0, lambda cdeg: math.radians(cdeg / 100.0)),
    'cm': (lambda m: m * 100.0, lambda cm: cm / 100.0),
    'bool': (lambda flag: 1.0 if flag else 0.0, lambda value: bool(round(value))),
    'int': (float, lambda value: int(round(value))),
    'loss_action': (lambda action: float(PX4_LOSS_ACTIONS[action]),
                    lambda value: {v: k for k, v in PX4_LOSS_ACTIONS.items()}[int(value)]),
}

#: config field -> {profile: (name or names per element, type)}, unit. An element named twice
#: (PX4's MPC_XY_P for x and y) is one parameter that sets both.
FIELD_PARAMS = {
    'hover_thrust': ({modes.PX4: ('MPC_THR_HOVER', REAL32),
                      modes.ARDUPILOT: ('MOT_THST_HOVER', REAL32)}, None),
    'offboard_loss_timeout_s': ({modes.PX4: ('COM_OF_LOSS_T', REAL32)}, None),
    'offboard_loss_action': ({modes.PX4: ('COM_OBL_RC_ACT', INT32)}, 'loss_action'),
    'position_gain_per_s2': ({modes.PX4: (('MPC_XY_P', 'MPC_XY_P', 'MPC_Z_P'), REAL32),
                              modes.ARDUPILOT: (('PSC_POSXY_P', 'PSC_POSXY_P', 'PSC_POSZ_P'),
                                                REAL32)}, None),
    'velocity_gain_per_s': ({modes.PX4: (('MPC_XY_VEL_P_ACC', 'MPC_XY_VEL_P_ACC',
                                          'MPC_Z_VEL_P_ACC'), REAL32),
                             modes.ARDUPILOT: (('PSC_VELXY_P', 'PSC_VELXY_P', 'PSC_VELZ_P'),
                                               REAL32)}, None),
    'max_tilt_rad': ({modes.PX4: ('MPC_TILTMAX_AIR', REAL32)}, 'deg'),
    'land_speed_mps': ({modes.PX4: ('MPC_LAND_SPEED', REAL32)}, None),
    'climb_rate_up_mps': ({modes.PX4: ('MPC_Z_VEL_MAX_UP', REAL32)}, None),
    'climb_rate_down_mps': ({modes.PX4: ('MPC_Z_VEL_MAX_DN', REAL32)}, None),
    'rtl_altitude_m': ({modes.PX4: ('RTL_RETURN_ALT', REAL32)}, None),
    'guid_options': ({modes.ARDUPILOT: ('GUID_OPTIONS', INT32)}, 'int'),
    'guid_timeout_s': ({modes.ARDUPILOT: ('GUID_TIMEOUT', REAL32)}, None),
    'angle_boost': ({modes.ARDUPILOT: ('ATC_ANGLE_BOOST', INT8)}, 'bool'),
}
#: ArduPilot's units differ from PX4's for these (centidegrees, cm/s, cm), so their own rows.
ARDUPILOT_FIELD_PARAMS = {
    'max_tilt_rad': (('ANGLE_MAX', INT16), 'cdeg'),
    'land_speed_mps': (('LAND_SPEED', INT16), 'cm'),
    'climb_rate_up_mps': (('PILOT_SPEED_UP', INT16), 'cm'),
    'climb_rate_down_mps': (('PILOT_SPEED_DN', INT16), 'cm'),
    'rtl_altitude_m': (('RTL_ALT', INT32), 'cm'),
}


@dataclass(frozen=True)
class Param:
    """One firmware parameter: a config field (or the elements of a vector field)."""

    name: str
    field: str
    elements: tuple      # indices into a vector field; () for a scalar field
    mav_type: int
    unit: str | None
    key: str | None = None   # a firmware inner-loop parameter: its name in the field's dict


class ParamTableError(LookupError):
    """A parameter mapping that does not fit the config (a missing field, a name twice)."""


def param_table(config, profile: str) -> list[Param]:
    """Return the parameters of ``profile`` in the config's field order (PARAM_VALUE index).

    Raises
    ------
    ParamTableError
        :data:`FIELD_PARAMS` or :data:`ARDUPILOT_FIELD_PARAMS` names a field the config does
        not have (it was renamed or removed), or two parameters share a name.
    """
    fields = dataclasses.fields(config)
    missing = sorted((set(FIELD_PARAMS) | set(ARDUPILOT_FIELD_PARAMS))
                     - {item.name for item in fields})
    if missing:
        raise ParamTableError(f'the parameter mapping names {missing}, which '
                              f'{type(config).__name__} has no field for')
    table: list[Param] = []
    for item in fields:
        if item.name == profile:
            # The firmware inner loops' parameters, by name (the dict of the profile's field).
            table.extend(Param(name, profile, (), REAL32, None, key=name)
                         for name in sorted(getattr(config, profile)))
            continue
        spec = _field_spec(item, profile)
        if spec is None:
            continue
        (names, mav_type), unit = spec
        if isinstance(names, str):
            table.append(Param(names, item.name, (), mav_type, unit))
            continue
        for name in dict.fromkeys(names):      # first-seen order, shared names once
            elements = tuple(i for i, n in enumerate(names) if n == name)
            table.append(Param(name, item.name, elements, mav_type, unit))
    twice = sorted(name for name, n in Counter(p.name for p in table).items() if n > 1)
    if twice:
        raise ParamTableError(f'{profile} parameters named twice: {twice}')
    return table


def _field_spec(item, profile: str):
    custom = item.metadata.get('mavlink_param')
    if custom is not None:
        entry = custom.get(profile)
        if entry is None:
            return None
        names = entry if isinstance(entry, (str, tuple, list)) else None
        if isinstance(names, list):
            names = tuple(names)
        value_type = custom.get('type', REAL32)
        return (names, value_type), custom.get('unit')
    if profile == modes.ARDUPILOT and item.name in ARDUPILOT_FIELD_PARAMS:
        return ARDUPILOT_FIELD_PARAMS[item.name]
    if item.name not in FIELD_PARAMS:
        return None
    per_profile, unit = FIELD_PARAMS[item.name]
    if profile not in per_profile:
        return None
    return per_profile[profile], unit


#: What ArduPilot's AP_Param::set_float adds before truncating a value for an integer parameter.
ARDUPILOT_INTEGER_ROUNDING = 0.01


def encode(profile: str, mav_type: int, value: float) -> float:
    """Encode a value as PARAM_VALUE.param_value: PX4 integers bytewise, else a C cast."""
    if profile == modes.PX4 and mav_type in INTEGER_TYPES:
        return struct.unpack('<f', struct.pack('<i', int(value)))[0]
    return float(value)


def decode(profile: str, mav_type: int, wire: float) -> float:
    """Inverse of :func:`encode` (PARAM_SET.param_value)."""
    if profile == modes.PX4 and mav_type in INTEGER_TYPES:
        return float(struct.unpack('<i', struct.pack('<f', wire))[0])
    return float(wire)


class ParamServer:
    """The parameter protocol of one vehicle, on its live config.

    Parameters
    ----------
    config : SimConfig
        Changed in place by PARAM_SET (the loops read it live).
    send : callable
        Sends a MAVLink message.
    refuse : callable
        ``refuse(text)``: tells the sender why a PARAM_SET was refused (a STATUSTEXT).
    validate : callable
        ``validate(config_mapping)`` raises ConfigError if the config would break its rules.
    retune : callable
        ``retune()``: the inner loops take the config's firmware parameters now
        (:meth:`~anfitsmc_ros.mavlink.sim.control.InnerLoops.retune`).

    Raises
    ------
    ParamTableError
        The table does not fit the config (:func:`param_table`): checked here, so a vehicle
        with a broken table does not start.
    """

    def __init__(self, config, send, refuse, validate, retune):
        self.config = config
        self.profile = config.profile
        self._send = send
        self._refuse = refuse
        self._validate = validate
        self._retune = retune
        self.table()

    def table(self) -> list[Param]:
        """Return the parameters now (read from the config's fields each time)."""
        return param_table(self.config, self.profile)

    def value(self, param: Param) -> float:
        """Return the firmware value of a parameter (firmware units)."""
        raw = getattr(self.config, param.field)
        if param.key is not None:
            return float(raw[param.key])
        if param.elements:
            raw = raw[param.elements[0]]
        return _UNITS[param.unit][0](raw)

    def handle(self, msg) -> bool:
        """Answer a parameter message; False if it is not one."""
        kind = msg.get_type()
        if kind == 'PARAM_REQUEST_LIST':
            table = self.table()
            for index, param in enumerate(table):
                self._send_value(param, index, len(table))
        elif kind == 'PARAM_REQUEST_READ':
            table = self.table()
            if msg.param_index >= 0:
                found = msg.param_index if msg.param_index < len(table) else None
            else:
                found = self._index_of(table, param_name(msg))
            if found is not None:
                self._send_value(table[found], found, len(table))
        elif kind == 'PARAM_SET':
            self._set(msg)
        else:
            return False
        return True

    def _index_of(self, table: list[Param], name: str) -> int | None:
        return next((i for i, p in enumerate(table) if p.name == name), None)

    def _send_value(self, param: Param, index: int, count: int) -> None:
        value = self.value(param)
        if param.mav_type in INTEGER_TYPES:
            value = round(value)    # the firmware holds an integer: ANGLE_MAX 3438, not 3437.75
        self._send(mavlink.MAVLink_param_value_message(
            param.name.encode(), encode(self.profile, param.mav_type, value),
            param.mav_type, count, index))

    def _set(self, msg) -> None:
        table = self.table()
        index = self._index_of(table, param_name(msg))
        if index is None:
            return                    # both firmwares ignore an unknown name
        param = table[index]
        problem = self._apply(param, msg)
        if problem:
            self._refuse(f'{param.name}: {problem}')
        self._send_value(param, index, len(table))

    def _apply(self, param: Param, msg) -> str:
        if self.profile == modes.ARDUPILOT:
            # ArduPilot sets a parameter by its own type whatever PARAM_SET.param_type says
            # (DroneKit always sends REAL32), an integer one as its set_float does: the value
            # plus 0.01, truncated.
            value = float(msg.param_value)
            if not math.isfinite(value):
                return 'not a finite value'
            if param.mav_type in INTEGER_TYPES:
                value = float(math.trunc(value + ARDUPILOT_INTEGER_ROUNDING))
        else:
            if msg.param_type != param.mav_type:
                return 'type mismatch'
            value = decode(self.profile, param.mav_type, msg.param_value)
            if not math.isfinite(value):
                return 'not a finite value'
            if param.mav_type in INTEGER_TYPES and value != round(value):
                return 'not an integer'
        current = getattr(self.config, param.field)
        if param.key is not None:
            new = {**current, param.key: value}     # a new dict: the config's is not touched
        else:
            try:
                new = _UNITS[param.unit][1](value)
            except (KeyError, ValueError, OverflowError):
                return 'not one of the allowed values'
            if param.elements:
                new = tuple(new if i in param.elements else v for i, v in enumerate(current))
        mapping = config_mapping(self.config)
        mapping[param.field] = list(new) if isinstance(new, tuple) else new
        try:
            self._validate(mapping)
        except ConfigError as err:
            return err.problem
        setattr(self.config, param.field, new)
        if param.key is not None:
            self._retune()
        return ''


def config_mapping(config) -> dict:
    """Return the param-file mapping of a SimConfig (what ``SimConfig.from_params`` reads)."""
    mapping = {}
    for item in dataclasses.fields(config):
        value = getattr(config, item.name)
        if item.name == 'telemetry_rates_hz':
            value = dict(value)
        elif isinstance(value, tuple):
            value = list(value)
        mapping[item.name] = value
    return mapping
