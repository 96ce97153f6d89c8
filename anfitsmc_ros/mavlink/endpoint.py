# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The wire end both sides of a link read and write through: frames, signatures, one peer.

:class:`Endpoint` stands in front of pymavlink: frames cut per datagram, signatures checked
before pymavlink sees a frame, one UDP peer; the rules and counters: docs/HARDWARE.md.
"""
from __future__ import annotations

import errno
import hashlib
import hmac
import select
import socket
import time
from pathlib import Path
from typing import Callable

import anfitsmc_ros.mavlink  # noqa: F401  (MAVLink 2 before mavutil loads a dialect)
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from anfitsmc_ros.mavlink.wire import UNSIGNED_ALLOWED, count_bad_data, read_signing_key

MARKER_V1 = 0xFE
MARKER_V2 = 0xFD
_MARKERS = (b'\xfd', b'\xfe')
IFLAG_SIGNED = 0x01
SIGNATURE_BLOCK_BYTES = 13        # link id (1) + timestamp (6) + signature (6)
SIGNATURE_BYTES = 6
_V2_OVERHEAD = 12                 # header 10 + CRC 2
_V1_OVERHEAD = 8                  # header 6 + CRC 2
_V2_SYSTEM, _V2_COMPONENT = 5, 6  # header bytes of the sender's system and component
UDP_MAX_DATAGRAM = 65535
#: The counters an endpoint adds to (the owner's counters dict must hold them).
ENDPOINT_COUNTERS = ('garbage_bytes', 'bad_crc', 'bad_frames', 'rejected_unsigned',
                     'bad_signature', 'partial_frames', 'foreign_datagrams', 'unknown_messages')


def split_frames(data: bytes | bytearray,
                 counters: dict[str, int]) -> tuple[list[bytes], bytes]:
    """Cut the whole MAVLink frames out of ``data``; return them and the incomplete rest.

    Bytes before a frame start are counted in ``garbage_bytes``. A frame's length comes from
    its header (MAVLink 2: + the signature block when flagged); checksums are not looked at.
    """
    frames: list[bytes] = []
    i, n = 0, len(data)
    while i < n:
        first = data[i]
        if first != MARKER_V2 and first != MARKER_V1:
            starts = [j for j in (data.find(m, i) for m in _MARKERS) if j >= 0]
            j = min(starts) if starts else n
            counters['garbage_bytes'] += j - i
            i = j
            continue
        if n - i < 3:
            break
        if first == MARKER_V2:
            size = data[i + 1] + _V2_OVERHEAD
            if data[i + 2] & IFLAG_SIGNED:
                size += SIGNATURE_BLOCK_BYTES
        else:
            size = data[i + 1] + _V1_OVERHEAD
        if n - i < size:
            break
        frames.append(bytes(data[i:i + size]))
        i += size
    return frames, bytes(data[i:])


def is_signed(frame: bytes) -> bool:
    """Tell whether ``frame`` is a MAVLink 2 frame that carries a signature block."""
    return frame[0] == MARKER_V2 and bool(frame[2] & IFLAG_SIGNED)


def signature_ok(frame: bytes, key: bytes) -> bool:
    """Check a signed frame's signature: the first 48 bits of SHA-256(key + frame minus them).

    The MAVLink 2 signature covers the header, payload, CRC, link id and timestamp.
    """
    digest = hashlib.sha256(key + frame[:-SIGNATURE_BYTES]).digest()
    return hmac.compare_digest(digest[:SIGNATURE_BYTES], frame[-SIGNATURE_BYTES:])


def crc_ok(frame: bytes) -> bool:
    """Tell whether a MAVLink 2 frame's X.25 checksum (with its message's CRC_EXTRA) matches."""
    if frame[0] != MARKER_V2:
        return False
    length = frame[1]
    msg_id = frame[7] | frame[8] << 8 | frame[9] << 16
    entry = mavlink.mavlink_map.get(msg_id)
    if entry is None:
        return False
    crc = mavlink.x25crc(frame[1:10 + length])
    crc.accumulate(bytes([entry.crc_extra]))
    return crc.crc == int.from_bytes(frame[10 + length:12 + length], 'little')


def parse_udp_address(text: str, any_port: bool = False) -> tuple[str, int]:
    """``HOST:PORT`` -> (IPv4 address, port); ValueError when it is not one.

    Port 0 (let the system choose) is allowed only with ``any_port`` (a socket to bind).
    """
    host, sep, port = text.rpartition(':')
    if not sep or not host or not port.isdigit():
        raise ValueError(f'{text!r} is not HOST:PORT')
    number = int(port)
    if not (0 if any_port else 1) <= number < 65536:
        raise ValueError(f'{text!r}: port {number} out of range')
    try:
        return socket.gethostbyname(host), number
    except OSError as err:
        raise ValueError(f'{text!r}: unknown host ({err})') from err


class _Decoder:
    """One pymavlink parser fed one whole frame at a time (no state carried between frames)."""

    def __init__(self, mav):
        self.mav = mav
        mav.robust_parsing = True

    def decode(self, frame: bytes) -> list:
        mav = self.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        return mav.parse_buffer(frame) or []


class Endpoint:
    """A MAVLink connection with the rules of the module docstring.

    Parameters
    ----------
    connection : str
        pymavlink connection string: ``udpin:ADDR:PORT``, ``udpout:HOST:PORT``, a serial device,
        ``tcp:HOST:PORT``, ``tcpin:ADDR:PORT``.
    source_system, source_component : int
        Our MAVLink identity.
    counters : dict
        The owner's counters; every name of :data:`ENDPOINT_COUNTERS` is added to.
    baud : int
        Serial links only.
    signing_key_file : str
        '' = signing off; else the key file (:func:`~anfitsmc_ros.mavlink.wire.read_signing_key`).
    signing_link_id : int
        Our signing link id.
    peer_address : str
        ``udpin`` only: ``HOST:PORT`` of the one peer to accept ('' = the first valid sender).
    peer_timeout_s : float
        ``udpin`` without ``peer_address``: a peer silent this long is released.
    clock : callable
        Monotonic seconds.
    """

    def __init__(self, connection: str, source_system: int, source_component: int,
                 counters: dict[str, int], baud: int = 115200, signing_key_file: str = '',
                 signing_link_id: int = 0, peer_address: str = '', peer_timeout_s: float = 5.0,
                 clock: Callable[[], float] = time.monotonic):
        self.counters = counters
        self._clock = clock
        self._peer_timeout_s = peer_timeout_s
        self.key: bytes | None = None
        if signing_key_file:
            self.key = read_signing_key(Path(signing_key_file))
        self.transport = None           # the pymavlink connection of a byte stream
        self.sock: socket.socket | None = None
        self.peer: tuple[str, int] | None = None
        self._peer_fixed = False
        self._peer_seen_s = 0.0
        self._stream_rest = b''
        self.last_bad_signature_s: float | None = None
        #: Called with (system, component) of each frame whose signature fails the key.
        self.on_bad_signature: Callable[[int, int], None] | None = None
        kind, _, rest = connection.partition(':')
        if kind in ('udpin', 'udpout', 'udp'):
            self._open_udp(kind, rest, peer_address)
            self.mav = mavlink.MAVLink(self, srcSystem=source_system,
                                       srcComponent=source_component)
        else:
            self.transport = mavutil.mavlink_connection(
                connection, baud=baud, source_system=source_system,
                source_component=source_component, dialect='common', autoreconnect=True)
            self.mav = self.transport.mav
        self._decoder = _Decoder(self.mav)
        if self.key is not None:
            self.mav.signing.secret_key = self.key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = signing_link_id
            self.mav.signing.allow_unsigned_callback = _allow_unsigned
            # pymavlink's send timestamp starts at 0 otherwise: 10 us units since 2015
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 100_000)

    def _open_udp(self, kind: str, address: str, peer_address: str) -> None:
        host, port = parse_udp_address(address, any_port=kind != 'udpout')
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        if kind == 'udpout':
            self.peer, self._peer_fixed = (host, port), True
            return
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((host, port))
        if peer_address:
            self.peer, self._peer_fixed = parse_udp_address(peer_address), True

    @property
    def local_port(self) -> int:
        """The bound UDP port (0 for other transports or before the first send)."""
        return int(self.sock.getsockname()[1]) if self.sock is not None else 0

    # --- reading ---------------------------------------------------------------------------

    def select(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for something to read; True when there is."""
        if self.sock is None:
            return bool(self.transport.select(timeout_s))
        try:
            return bool(select.select([self.sock], [], [], timeout_s)[0])
        except (OSError, ValueError):
            return False

    def receive(self, max_messages: int = 500) -> list:
        """Return the messages that arrived (at most about ``max_messages``); count BAD_DATA."""
        out: list = []
        if self.sock is None:
            data = self.transport.recv(4096)
            if data:
                frames, self._stream_rest = split_frames(self._stream_rest + bytes(data),
                                                         self.counters)
                for frame in frames:
                    self._take(frame, out)
            return out
        while len(out) < max_messages:
            try:
                data, source = self.sock.recvfrom(UDP_MAX_DATAGRAM)
            except OSError as err:
                if err.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.ECONNREFUSED):
                    return out
                raise
            self._datagram(data, source, out)
        return out

    def _datagram(self, data: bytes, source: tuple[str, int], out: list) -> None:
        now_s = self._clock()
        if source != self.peer:
            silent = now_s - self._peer_seen_s > self._peer_timeout_s
            if self.peer is not None and (self._peer_fixed or not silent):
                self.counters['foreign_datagrams'] += 1
                return
        frames, rest = split_frames(data, self.counters)
        if rest:
            self.counters['partial_frames'] += 1      # never joined to the next datagram
        valid = False
        for frame in frames:
            valid |= self._take(frame, out)
        if source == self.peer:
            self._peer_seen_s = now_s
        elif valid:
            self.peer, self._peer_seen_s = source, now_s

    def _take(self, frame: bytes, out: list) -> bool:
        """Verify and decode one frame into ``out``; True when it counts as the peer's own."""
        if self.key is not None and is_signed(frame) and not signature_ok(frame, self.key):
            if crc_ok(frame):
                self.counters['bad_signature'] += 1
                self.last_bad_signature_s = self._clock()
                if self.on_bad_signature is not None:
                    self.on_bad_signature(frame[_V2_SYSTEM], frame[_V2_COMPONENT])
            else:
                self.counters['bad_crc'] += 1
            return False
        valid = False
        for msg in self._decoder.decode(frame):
            if msg.get_type() == 'BAD_DATA':
                count_bad_data(self.counters, msg)
                continue
            if self.key is not None and is_signed(frame) and not msg.get_signed():
                # The key's signature, but pymavlink refused its timestamp: a replay. It lets a
                # replayed HEARTBEAT through as if unsigned; it is a rejected frame all the same.
                self.counters['rejected_unsigned'] += 1
                continue
            if isinstance(msg, mavlink.MAVLink_unknown):
                # another dialect's message (ArduPilot sends many): its checksum cannot be
                # checked without its CRC_EXTRA, so it proves nothing and is not used
                self.counters['unknown_messages'] += 1
                continue
            out.append(msg)
            valid |= self.key is None or msg.get_signed()
        return valid

    # --- writing ---------------------------------------------------------------------------

    def send(self, msg) -> None:
        """Encode (and sign) ``msg`` and write it to the peer."""
        self.mav.send(msg)

    def write(self, buf: bytes) -> None:
        """Write one datagram to the peer (nothing before there is one): pymavlink's file API."""
        if self.sock is None:
            self.transport.write(buf)
            return
        if self.peer is None:
            return
        try:
            self.sock.sendto(buf, self.peer)
        except OSError:
            pass        # a closed port answers ICMP: UDP keeps going, as pymavlink does

    def close(self) -> None:
        """Close the socket or the stream."""
        if self.sock is not None:
            self.sock.close()
        else:
            self.transport.close()


def _allow_unsigned(_mav, msg_id: int) -> bool:
    return msg_id in UNSIGNED_ALLOWED


__all__ = ['Endpoint', 'ENDPOINT_COUNTERS', 'split_frames', 'signature_ok', 'crc_ok', 'is_signed',
           'parse_udp_address']
