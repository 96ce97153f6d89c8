"""What both ends of a link do alike on the wire: MAVLink 2 signing, bad-data counting.

The companion link (:mod:`anfitsmc_ros.mavlink.link`) and the simulated vehicle
(:mod:`anfitsmc_ros.mavlink.sim`) use these, so both sign, accept and count the same way.
"""
from __future__ import annotations

import binascii
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.core.config import ConfigError

#: Messages accepted unsigned while signing is on (MAVLink signing spec).
UNSIGNED_ALLOWED = (mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS)
SIGNING_KEY_BYTES = 32


def read_signing_key(path: str | Path) -> bytes:
    """The 32-byte signing key of a file: 32 raw bytes, or 64 hex digits (whitespace ignored).

    The key itself never appears in an error message.
    """
    path = Path(path)
    try:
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


def enable_signing(conn, key_file: str | Path, link_id: int) -> None:
    """Sign what ``conn`` sends and reject unsigned packets except :data:`UNSIGNED_ALLOWED`."""
    conn.setup_signing(read_signing_key(key_file), sign_outgoing=True,
                       allow_unsigned_callback=_allow_unsigned, link_id=link_id)


def _allow_unsigned(mav, msg_id: int) -> bool:
    return msg_id in UNSIGNED_ALLOWED


def count_bad_data(counters: dict[str, int], msg) -> None:
    """Count one pymavlink BAD_DATA record by its cause.

    pymavlink says why only in the ``reason`` text: bytes before a frame start (``garbage_bytes``,
    counted in bytes), a bad checksum (``bad_crc``), a missing or wrong signature
    (``rejected_unsigned``), anything else (``bad_frames``, one per record).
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
    """The ``param_id`` of a PARAM_VALUE / PARAM_REQUEST_READ as text (pymavlink gives either)."""
    return msg.param_id.decode() if isinstance(msg.param_id, bytes) else str(msg.param_id)
