# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The registry of control laws: a law is one module that calls :func:`register`.

Everything that lists the laws derives from here, and the compiled update dispatches on the
type of the law's gain record (docs/CONTROLLERS.md, "Adding a control law").
"""
from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass, field
from typing import Callable

import numba
import numpy as np
from numba.extending import overload

from anfitsmc_ros.core.controllers.layout import CHANNEL_STATES, DRAG_FIELD
from anfitsmc_ros.core.controllers.rules import GainError, GainRule, SearchRange


def copy_gains(records: np.ndarray, gains: dict, scale: list[float], dt_s: float) -> None:
    """Fill each field of a law's gain record but ``drag`` from the gain of the same name.

    The default ``configure`` of :class:`Law`: the record of a law whose kernel reads its gains
    as the file gives them.
    """
    for name in records.dtype.names:
        if name != DRAG_FIELD:
            records[name] = gains[name]


@dataclass(frozen=True)
class Law:
    """One control law, as its module declares it.

    ``gains`` are the rules of its section of the gain file (:class:`rules.GainRule`: rule,
    default, tuning ranges, doc line), ``order_rules`` the per-axis rules between two of them
    (smaller, larger, rule text: ``'n < p'``; ``<=`` allows equality). ``record`` is the dtype
    of its per-channel gain record after ``drag`` (the kernel's view of the gains, derived ones
    included) and ``configure(records, gains, scale, dt_s)`` fills it from the validated
    section (``scale`` J per channel: the mass, then the principal inertias; by default
    :func:`copy_gains`). ``axis`` is the
    compiled per-channel law::

        axis(gains, states, e, de, dd_ref, rate) -> (a, s, aux, status)

    (one channel's gain record and ``layout.CHANNEL_STATES`` record, the error, its rate, the
    reference's second derivative, the channel's rate; the commanded second derivative, the
    surface, a value handed to ``advance``, 0 or a refusal status), and ``advance`` integrates
    the states of an accepted update in place::

        advance(gains, dt_s, period_s, states, channels) -> None

    (``channels``: the update's ``layout.CHANNEL_SIGNALS``, error, rate, surface, aux and
    anti-windup per channel). ``states`` names the CHANNEL_STATES fields the law integrates;
    ``initial_states(gains)`` gives the values a reset starts them from (absent ones start at
    0). ``search`` lists the coordinates the tuner searches, in its order. ``rank`` orders the
    laws in reports.

    ``attitude``, when set, is the law's own compiled attitude stage, for a law whose attitude
    is not three Euler channels (the geometric SE(3) law works on the rotation itself)::

        attitude(memory, filter_row, filters, state, reference, stage) -> status

    It reads the controller's ``layout.ControllerMemory``, the ``types.STATE_RECORD`` and
    ``types.REFERENCE_RECORD`` records and the ``layout.ATTITUDE_STAGE`` record ``stage`` (the
    position channels' ``u`` and the measured Euler angles), fills the stage's outputs (thrust,
    torques before the rotor limits, desired attitude, saturations) and channels 3-5 of
    ``memory.channels``. Unset, the law flies ``attitude.per_channel_attitude``: allocation,
    command filter and ``axis`` on roll, pitch and yaw.
    """

    name: str
    title: str
    gains: dict[str, GainRule]
    record: tuple[tuple[str, type], ...]
    axis: Callable
    advance: Callable
    configure: Callable = copy_gains
    states: tuple[str, ...] = ()
    order_rules: tuple[tuple[str, str, str], ...] = ()
    initial_states: Callable[[dict], dict] = field(default=lambda gains: {})
    search: tuple[SearchRange, ...] = ()
    rank: int = 100
    attitude: Callable | None = None

    @property
    def dtype(self) -> np.dtype:
        """The per-channel gain record: ``drag``, then the law's own fields."""
        return np.dtype([(DRAG_FIELD, np.float64), *self.record], align=True)


_LAWS: dict[str, Law] = {}
#: The numba type of each law's gain record, to the law.
_BY_RECORD: dict = {}


def register(law: Law) -> Law:
    """Add ``law`` to the registry (again with the same name replaces it); return it."""
    unknown = set(law.states) - set(CHANNEL_STATES.names)
    if unknown:
        raise GainError(f'{law.name}: unknown states {sorted(unknown)} '
                        f'(known: {", ".join(CHANNEL_STATES.names)})')
    record = numba.from_dtype(law.dtype)
    owner = _BY_RECORD.get(record)
    if owner is not None and owner.name != law.name:
        raise GainError(f'{law.name}: its gain record equals that of {owner.name}; '
                        'name its fields after its own gains')
    previous = _LAWS.pop(law.name, None)
    if previous is not None:
        _BY_RECORD.pop(numba.from_dtype(previous.dtype), None)
    _LAWS[law.name] = law
    _BY_RECORD[record] = law
    return law


def unregister(name: str) -> None:
    """Remove law ``name`` from the registry (a test's law, after the test)."""
    law = _LAWS.pop(name)
    _BY_RECORD.pop(numba.from_dtype(law.dtype), None)


def names() -> tuple[str, ...]:
    """Return the registered laws, in the order the comparison reports them."""
    return tuple(sorted(_LAWS, key=lambda name: (_LAWS[name].rank, name)))


def get(name: str) -> Law:
    """Return the law called ``name``; GainError naming the known ones otherwise."""
    if name not in _LAWS:
        raise GainError(f'controller_type = {name!r}: must be one of {", ".join(names())}')
    return _LAWS[name]


def law_of_record(record_type) -> Law:
    """Return the law whose gain record has numba type ``record_type`` (for overloads)."""
    law = _BY_RECORD.get(record_type)
    if law is None:
        raise TypeError(f'no registered law has the gain record {record_type}')
    return law


def channel_law(gains, states, e, de, dd_ref, rate):
    """Run the per-channel law of the law owning ``gains``' record type (compiled code only)."""
    raise NotImplementedError('channel_law is resolved by numba when it compiles the update')


def advance_states(gains, dt_s, period_s, states, channels):
    """Integrate the states as the law owning ``gains``' records does (compiled code only)."""
    raise NotImplementedError('advance_states is resolved by numba when it compiles the update')


@overload(channel_law)
def _channel_law(gains, states, e, de, dd_ref, rate):
    axis = law_of_record(gains).axis

    def implementation(gains, states, e, de, dd_ref, rate):
        return axis(gains, states, e, de, dd_ref, rate)
    return implementation


@overload(advance_states)
def _advance_states(gains, dt_s, period_s, states, channels):
    advance = law_of_record(gains.dtype).advance

    def implementation(gains, dt_s, period_s, states, channels):
        advance(gains, dt_s, period_s, states, channels)
    return implementation


def memory_gains_type(memory):
    """Return the numba type of ``memory.gains`` of a ``layout.ControllerMemory`` type."""
    return memory.types[memory.fields.index('gains')]


def search_space(name: str) -> list[dict]:
    """Return the tuner's coordinates of law ``name`` (its ``search``).

    Each is ``{name, gain, axes, low, high}``, the entries of ``config/tuning/space.yaml``.
    """
    return [{'name': part.name, 'gain': part.gain, 'axes': list(part.axes), 'low': part.low,
             'high': part.high} for part in get(name).search]


def gains_table() -> str:
    """Return the gains table of docs/CONTROLLERS.md (Markdown), one row per gain of every law."""
    lines = ['| law | gain | rule | default | tuned over | meaning |',
             '| --- | --- | --- | --- | --- | --- |']
    for name in names():
        law = get(name)
        for gain, rule in law.gains.items():
            default = '' if rule.default is None else f'{rule.default:g}'
            tuned = ', '.join(f'{part.name} [{part.low:g}, {part.high:g}]'
                              for part in law.search if part.gain == gain)
            per = '' if rule.length is None else ' (per axis)'
            lines.append(f'| {name} | `{gain}`{per} | {rule.text()} | {default} | {tuned} | '
                         f'{rule.description} |')
    return '\n'.join(lines) + '\n'


def _import_shipped() -> None:
    from anfitsmc_ros.core.controllers import laws
    for module in pkgutil.iter_modules(laws.__path__):
        importlib.import_module(f'{laws.__name__}.{module.name}')


_import_shipped()
