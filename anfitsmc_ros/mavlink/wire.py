# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""What both ends of a link do alike on the wire: the signing key, bad-data counting.

The companion link (:mod:`anfitsmc_ros.mavlink.link`) and the simulated vehicle
(:mod:`anfitsmc_ros.mavlink.sim`) use these through :mod:`anfitsmc_ros.mavlink.endpoint`, so
both sign, accept and count the same way.
"""
from __future__ import annotations

import binascii
import math
import stat
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError

#: Messages accepted unsigned while signing is on (MAVLink signing spec).
UNSIGNED_ALLOWED = (mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS)
SIGNING_KEY_BYTES = 32
_INT32_LIMIT = 2 ** 31


def read_signing_key(path: str | Path) -> bytes:
    """Read the 32-byte signing key of a file: 32 raw bytes, or 64 hex digits (whitespace ignored).

    A file that its group or others may read is refused: whoever reads the key can fly the
    vehicle. The key itself never appears in an error message.
    """
    path = Path(path)
    try:
        mode = path.stat().st_mode
        if mode & (stat.S_IRGRP | stat.S_IROTH):
            raise ConfigError(path, 'signing.key_file',
                              f'must be readable by its owner only (mode {mode & 0o777:o}; '
                              f'chmod 600 {path})')
        data = path.read_bytes()
    except OSError as err:
        raise ConfigError(path, 'signing.key_file', f'cannot be read ({err.strerror})') from err
    if len(data) == SIGNING_KEY_BYTES:
        return data
    text = data.strip()
    if len(text) == 2 * SIGNING_KEY_BYTES:
        try:
            return binascii.unhexlify(text)
        except (binascii.Error, ValueError):
            pass
    raise ConfigError(path, 'signing.key_file',
                      f'must hold exactly {SIGNING_KEY_BYTES} raw bytes or '
                      f'{2 * SIGNING_KEY_BYTES} hex digits ({len(data)} bytes found)')


def count_bad_data(counters: dict[str, int], msg) -> None:
    """Count one pymavlink BAD_DATA record by its cause.

    pymavlink says why only in the ``reason`` text: bytes before a frame start (``garbage_bytes``,
    counted in bytes), a bad checksum (``bad_crc``), a missing signature or a replayed timestamp
    (``rejected_unsigned``; a wrong signature never gets this far: ``bad_signature``), anything
    else (``bad_frames``, one per record).
    """
    reason = getattr(msg, 'reason', '')
    if reason.startswith('Bad prefix'):
        counters['garbage_bytes'] += len(msg.data)
    elif 'CRC' in reason:
        counters['bad_crc'] += 1
    elif 'signature' in reason:
        counters['rejected_unsigned'] += 1
    else:
        counters['bad_frames'] += 1


def param_name(msg) -> str:
    """Give a PARAM_VALUE / PARAM_REQUEST_READ's ``param_id`` as text (pymavlink gives either)."""
    if isinstance(msg.param_id, bytes):      # any 16 bytes are legal: never fail on them
        return msg.param_id.decode('utf-8', 'replace').rstrip('\x00')
    return str(msg.param_id)


def whole(value: float) -> int | None:
    """Read a float command parameter as an integer; None for NaN, infinities, out of range.

    NaN is legal in any COMMAND_LONG parameter ("unused", as MAVSDK sends param2 of an arm),
    so every handler reads an integer parameter through this and treats None as "none given".
    """
    if not math.isfinite(value) or abs(value) >= _INT32_LIMIT:
        return None
    return int(value)
