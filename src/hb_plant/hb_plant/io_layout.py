"""The UDP datagrams exchanged with the rig's real-time I/O target (no ROS import).

Layout version 1 (CRC-32), and version 2: the same fields, then the sender's and the
peer's connection nonces and an HMAC-SHA256 tag instead of the CRC
(docs/io_target_protocol.md). Version 1: fixed length, little-endian (the byte order of x86 and ARM targets;
choose "little endian" in the target's byte pack/unpack blocks). Every field is at a
fixed offset; docs/io_target_protocol.md is the specification (the same tables, and what
each end must do with them).

Measurement datagram, target -> host, 88 bytes, once per sample:

    offset type          field
    0      4 char        magic "HBM1"
    4      uint16        layout version (1)
    6      uint16        flags: bit 0 = load cell fitted, bit 1 = target applies the host's voltages
    8      uint32        sequence number, +1 per sample (wraps at 2**32)
    12     uint64        target time of the sample (ns, target's own clock, any epoch)
    20     float64 x 2   displacement sensors x, y (raw units, e.g. ADC volts)
    36     float64 x 4   recess pressure sensors 1..4 (raw units)
    68     float64 x 2   load cell channels x, y (raw units; 0 without a load cell)
    84     uint32        CRC-32 (IEEE 802.3, as zlib.crc32) of bytes 0..83

Command datagram, host -> target, 56 bytes (when: see ``target_session``):

    0      4 char  magic "HBC1"
    4      uint16  layout version (1)
    6      uint16  flags: bit 0 = armed (voltages come from the controller; 0 = safe voltages)
    8      uint32  sequence number of the command, +1 per datagram
    12     uint32  sequence number of the measurement this command was computed from
    16     float64 x 4   valve voltages 1..4 (V)
    48     uint32  reserved (0)
    52     uint32  CRC-32 of bytes 0..51
"""

from __future__ import annotations

import hashlib
import hmac
import struct
import zlib
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

LAYOUT_VERSION = 1
AUTHENTICATED_LAYOUT_VERSION = 2
LAYOUT_VERSIONS = (LAYOUT_VERSION, AUTHENTICATED_LAYOUT_VERSION)
MAC_SIZE = 16
"""bytes of HMAC-SHA256 kept (the first 16 of 32)"""
BYTE_ORDER = "<"
SEQUENCE_MODULUS = 2**32

MEASUREMENT_MAGIC = b"HBM1"
COMMAND_MAGIC = b"HBC1"

FLAG_LOAD_CELL = 0x1
"""Measurement flag: the load cell channels carry a measurement."""
FLAG_TARGET_ARMED = 0x2
"""Measurement flag: the target is applying the host's voltages (not its own safe ones)."""
FLAG_ARMED = 0x1
"""Command flag: apply these voltages; without it the target applies its safe voltages."""

N_DISPLACEMENT, N_PRESSURE, N_LOAD, N_VALVES = 2, 4, 2, 4

_MEASUREMENT_BODY = struct.Struct(BYTE_ORDER + "4sHHIQ" + "d" * (N_DISPLACEMENT + N_PRESSURE + N_LOAD))
_COMMAND_BODY = struct.Struct(BYTE_ORDER + "4sHHII" + "d" * N_VALVES + "I")
_CRC = struct.Struct(BYTE_ORDER + "I")
_NONCES = struct.Struct(BYTE_ORDER + "QQ")

MEASUREMENT_SIZE = _MEASUREMENT_BODY.size + _CRC.size
"""88 bytes."""
COMMAND_SIZE = _COMMAND_BODY.size + _CRC.size
"""56 bytes."""
MEASUREMENT_SIZE_V2 = _MEASUREMENT_BODY.size + _NONCES.size + MAC_SIZE
"""116 bytes."""
COMMAND_SIZE_V2 = _COMMAND_BODY.size + _NONCES.size + MAC_SIZE
"""84 bytes."""


class LayoutError(ValueError):
    """A datagram that is not a valid datagram of this layout; the message says why."""


class AuthenticationError(LayoutError):
    """A version-2 datagram whose HMAC tag does not verify with the rig's key (forged, corrupt, other key)."""


@dataclass(frozen=True, repr=False)
class LinkKey:
    """The per-rig secret of layout version 2 (at least 16 bytes; never printed)."""

    secret: bytes

    def __post_init__(self) -> None:
        if len(self.secret) < 16:
            raise ValueError(f"link key of {len(self.secret)} bytes: at least 16 are needed")

    def tag(self, data: bytes) -> bytes:
        """The first MAC_SIZE bytes of HMAC-SHA256(secret, data)."""
        return hmac.new(self.secret, data, hashlib.sha256).digest()[:MAC_SIZE]

    def __repr__(self) -> str:
        return f"LinkKey({len(self.secret)} bytes)"


@dataclass(frozen=True)
class RawMeasurement:
    """One sample of the target's ADCs, in raw units (calibration turns them into SI)."""

    sequence: int
    target_time_ns: int
    displacement: NDArray[np.float64]
    """x, y sensors (raw)"""
    pressure: NDArray[np.float64]
    """recess 1..4 sensors (raw)"""
    load: NDArray[np.float64]
    """load cell x, y channels (raw; zeros without a load cell)"""
    load_cell: bool = False
    target_armed: bool = False
    sender_nonce: int = 0
    """v2: the target's connection nonce (0 in v1)"""
    peer_nonce: int = 0
    """v2: the host's connection nonce as the target last saw it (0: none yet)"""


@dataclass(frozen=True)
class Command:
    """One command to the target."""

    sequence: int
    answers: int
    """sequence number of the measurement this command answers"""
    voltage: NDArray[np.float64]
    """valve voltages 1..4 (V)"""
    armed: bool
    sender_nonce: int = 0
    """v2: the host's connection nonce (0 in v1)"""
    peer_nonce: int = 0
    """v2: the target's connection nonce as the host last saw it (0: none yet)"""


def _with_crc(body: bytes) -> bytes:
    return body + _CRC.pack(zlib.crc32(body))


def _check_frame(data: bytes, size: int, magic: bytes, what: str) -> None:
    if len(data) != size:
        raise LayoutError(f"{what} datagram has {len(data)} bytes, expected {size}")
    if data[:4] != magic:
        raise LayoutError(f"{what} datagram has magic {data[:4]!r}, expected {magic!r}")
    (version,) = struct.unpack_from(BYTE_ORDER + "H", data, 4)
    if version != LAYOUT_VERSION:
        raise LayoutError(f"{what} datagram has layout version {version}, expected {LAYOUT_VERSION}")
    (crc,) = _CRC.unpack_from(data, size - _CRC.size)
    if crc != zlib.crc32(data[:size - _CRC.size]):
        raise LayoutError(f"{what} datagram fails its CRC-32 check")


def _check_flags(flags: int, known: int, what: str) -> None:
    if flags & ~known:
        raise LayoutError(f"{what} datagram has undefined flag bits 0x{flags & ~known:04x}")


def _framed(body: bytes, key: LinkKey | None, sender_nonce: int, peer_nonce: int) -> bytes:
    """v1: body + CRC-32; v2 (a key): body + nonces + HMAC tag."""
    if key is None:
        return _with_crc(body)
    signed = body + _NONCES.pack(sender_nonce, peer_nonce)
    return signed + key.tag(signed)


def _unframe(data: bytes, body: struct.Struct, magic: bytes, what: str, key: LinkKey | None) -> tuple[int, int]:
    """Check the frame of ``data`` (v1 without a key, v2 with one); return its (sender, peer) nonces."""
    if key is None:
        _check_frame(data, body.size + _CRC.size, magic, what)
        return 0, 0
    size = body.size + _NONCES.size + MAC_SIZE
    if len(data) != size:
        raise LayoutError(f"{what} datagram has {len(data)} bytes, expected {size} (layout version 2)")
    if data[:4] != magic:
        raise LayoutError(f"{what} datagram has magic {data[:4]!r}, expected {magic!r}")
    (version,) = struct.unpack_from(BYTE_ORDER + "H", data, 4)
    if version != AUTHENTICATED_LAYOUT_VERSION:
        raise LayoutError(f"{what} datagram has layout version {version}, expected {AUTHENTICATED_LAYOUT_VERSION}")
    if not hmac.compare_digest(data[-MAC_SIZE:], key.tag(data[:-MAC_SIZE])):
        raise AuthenticationError(f"{what} datagram fails its HMAC-SHA256 check (forged, corrupt or another key)")
    sender, peer = _NONCES.unpack_from(data, body.size)
    return int(sender), int(peer)


def encode_measurement(m: RawMeasurement, key: LinkKey | None = None) -> bytes:
    """Layout version 1, or version 2 with ``key`` (carrying ``m``'s nonces)."""
    flags = (FLAG_LOAD_CELL if m.load_cell else 0) | (FLAG_TARGET_ARMED if m.target_armed else 0)
    channels = [*np.asarray(m.displacement, float), *np.asarray(m.pressure, float), *np.asarray(m.load, float)]
    version = LAYOUT_VERSION if key is None else AUTHENTICATED_LAYOUT_VERSION
    body = _MEASUREMENT_BODY.pack(MEASUREMENT_MAGIC, version, flags, m.sequence % SEQUENCE_MODULUS,
                                  m.target_time_ns, *channels)
    return _framed(body, key, m.sender_nonce, m.peer_nonce)


def decode_measurement(data: bytes, key: LinkKey | None = None) -> RawMeasurement:
    """Layout version 1, or version 2 with ``key``.

    Raises:
        LayoutError: wrong length, magic, version or CRC, or undefined flag bits.
        AuthenticationError: (v2) the HMAC tag does not verify.
    """
    sender, peer = _unframe(data, _MEASUREMENT_BODY, MEASUREMENT_MAGIC, "measurement", key)
    _, _, flags, seq, t_ns, *ch = _MEASUREMENT_BODY.unpack_from(data)
    _check_flags(flags, FLAG_LOAD_CELL | FLAG_TARGET_ARMED, "measurement")
    c = np.asarray(ch, dtype=float)
    return RawMeasurement(sequence=seq, target_time_ns=t_ns, displacement=c[:N_DISPLACEMENT],
                          pressure=c[N_DISPLACEMENT:N_DISPLACEMENT + N_PRESSURE],
                          load=c[N_DISPLACEMENT + N_PRESSURE:], load_cell=bool(flags & FLAG_LOAD_CELL),
                          target_armed=bool(flags & FLAG_TARGET_ARMED), sender_nonce=sender, peer_nonce=peer)


def encode_command(c: Command, key: LinkKey | None = None) -> bytes:
    """Layout version 1, or version 2 with ``key`` (carrying ``c``'s nonces)."""
    v = np.asarray(c.voltage, dtype=float)
    if v.shape != (N_VALVES,):
        raise LayoutError(f"command voltage has shape {v.shape}, expected ({N_VALVES},)")
    version = LAYOUT_VERSION if key is None else AUTHENTICATED_LAYOUT_VERSION
    body = _COMMAND_BODY.pack(COMMAND_MAGIC, version, FLAG_ARMED if c.armed else 0,
                              c.sequence % SEQUENCE_MODULUS, c.answers % SEQUENCE_MODULUS, *v, 0)
    return _framed(body, key, c.sender_nonce, c.peer_nonce)


def decode_command(data: bytes, key: LinkKey | None = None) -> Command:
    """Layout version 1, or version 2 with ``key``.

    Raises:
        LayoutError: wrong length, magic, version or CRC, undefined flag bits or a non-zero reserved field.
        AuthenticationError: (v2) the HMAC tag does not verify.
    """
    sender, peer = _unframe(data, _COMMAND_BODY, COMMAND_MAGIC, "command", key)
    _, _, flags, seq, answers, *v, reserved = _COMMAND_BODY.unpack_from(data)
    _check_flags(flags, FLAG_ARMED, "command")
    if reserved:
        raise LayoutError(f"command datagram has reserved field {reserved}, expected 0")
    return Command(sequence=seq, answers=answers, voltage=np.asarray(v, dtype=float), armed=bool(flags & FLAG_ARMED),
                   sender_nonce=sender, peer_nonce=peer)


def sequence_newer(seq: int, last: int) -> bool:
    """Serial-number order (RFC 1982) on 32 bits: ``seq`` comes after ``last``."""
    d = (seq - last) % SEQUENCE_MODULUS
    return 0 < d < SEQUENCE_MODULUS // 2


def sequence_gap(seq: int, last: int) -> int:
    """Samples from ``last`` to ``seq`` (1 = consecutive)."""
    return (seq - last) % SEQUENCE_MODULUS
