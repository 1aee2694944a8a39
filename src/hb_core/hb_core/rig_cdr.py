"""The rig messages' wire format, read and written with ``struct``: no ROS message object on the way.

Every message of the control path is a ``std_msgs/Header`` followed by float64 sequences
(``ShaftState``, ``RecessPressure``, ``ValveVoltage``) or float64 scalars (``BearingLoad``). Their
serialised form is plain CDR (XCDR1, little-endian: the encapsulation ``00 01 00 00``, then each
primitive aligned to its size, counted from the end of the encapsulation). ``encode`` writes the
bytes an rclpy publisher sends for them (tests compare them with rclpy's on the wire and read them
with rosbags' strict reader), ``decode`` reads them into a ``RigMessage`` with the same attribute names
(``header.stamp.sec``, ``header.frame_id``, the fields). Two things differ from
``rclpy.serialization.serialize_message``'s buffer, neither of them content: the alignment padding is
zeros here (Fast CDR leaves whatever its buffer held), and the buffer is sized as if an empty sequence
were aligned for its doubles, up to 8 bytes past the content, which no publisher sends. rclpy's own
conversion builds a Python message through its checked setters: 25 µs a ``ShaftState`` here against
about 2 µs for ``decode`` (docs/realtime.md, "The per-hop budget"). No ROS import.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any, Sequence

LITTLE_ENDIAN = b"\x00\x01\x00\x00"
"""The CDR encapsulation header of a little-endian plain-CDR payload."""

_HEAD = struct.Struct("<iII")       # stamp.sec, stamp.nanosec, frame_id's length with its NUL
_COUNT = struct.Struct("<I")
_DOUBLE = struct.Struct("<d")


@dataclass(frozen=True)
class Layout:
    """A rig message's fields after the header: float64 sequences, or float64 scalars."""

    type_name: str
    sequences: tuple[str, ...] = ()
    scalars: tuple[str, ...] = ()


LAYOUTS = {
    "hb_msgs/msg/ShaftState": Layout("hb_msgs/msg/ShaftState", sequences=("displacement", "velocity")),
    "hb_msgs/msg/RecessPressure": Layout("hb_msgs/msg/RecessPressure", sequences=("pressure",)),
    "hb_msgs/msg/ValveVoltage": Layout("hb_msgs/msg/ValveVoltage", sequences=("voltage",)),
    "hb_msgs/msg/BearingLoad": Layout("hb_msgs/msg/BearingLoad", scalars=("magnitude", "angle")),
}
"""The control path's messages by type name (hb_msgs' .msg files)."""


class Stamp:
    __slots__ = ("nanosec", "sec")

    def __init__(self, sec: int, nanosec: int) -> None:
        self.sec, self.nanosec = sec, nanosec

    def __eq__(self, other: object) -> bool:
        return getattr(other, "sec", None) == self.sec and getattr(other, "nanosec", None) == self.nanosec


class Header:
    __slots__ = ("frame_id", "stamp")

    def __init__(self, stamp: Stamp, frame_id: str) -> None:
        self.stamp, self.frame_id = stamp, frame_id


class RigMessage:
    """A rig message without a ROS message object: ``header`` and the layout's fields as attributes
    (sequences as sequences of floats), as a message object of the type has them. ``decode`` gives one;
    ``message`` builds one to publish (a control-path publisher encodes it: ``hb_common.rig_wire``)."""

    header: Header

    def __init__(self, header: Header, fields: dict[str, Any]) -> None:
        # plain attributes: a field read through __getattr__ costs ten times as much, a few times a message
        self.__dict__.update(fields)
        self.header = header

    def __getattr__(self, name: str) -> Any:     # only for a field it does not have: for the type checker
        raise AttributeError(name)


def message(sec: int, nanosec: int, frame_id: str, **fields: Any) -> RigMessage:
    """A rig message built from its values: about a third of the cost of a ROS message object through its
    checked setters (docs/realtime.md, "Message conversion and the per-cycle graph query")."""
    return RigMessage(Header(Stamp(sec, nanosec), frame_id), fields)


def _pad(offset: int, size: int) -> int:
    """Padding before a primitive of ``size`` bytes at buffer ``offset`` (alignment counts from byte 4)."""
    return -(offset - 4) % size


class MalformedMessage(ValueError):
    """The bytes are not a little-endian plain-CDR message of the layout."""


def decode(layout: Layout, raw: bytes) -> RigMessage:
    """The message in ``raw``; MalformedMessage if it is not one of ``layout`` (too short, another encoding)."""
    if raw[:4] != LITTLE_ENDIAN:
        raise MalformedMessage(f"{layout.type_name}: encapsulation {raw[:4].hex()}, expected little-endian CDR")
    try:
        sec, nanosec, length = _HEAD.unpack_from(raw, 4)
        offset = 16 + length
        frame_id = raw[16:offset - 1].decode() if length else ""
        fields: dict[str, Any] = {}
        for name in layout.sequences:
            offset += _pad(offset, 4)
            (count,) = _COUNT.unpack_from(raw, offset)
            offset += 4
            if count:
                offset += _pad(offset, 8)
                fields[name] = struct.unpack_from(f"<{count}d", raw, offset)
                offset += 8 * count
            else:
                fields[name] = ()
        for name in layout.scalars:
            offset += _pad(offset, 8)
            (fields[name],) = _DOUBLE.unpack_from(raw, offset)
            offset += 8
    except (struct.error, UnicodeDecodeError) as err:
        raise MalformedMessage(f"{layout.type_name}: {err}") from err
    return RigMessage(Header(Stamp(sec, nanosec), frame_id), fields)


def encode(layout: Layout, msg: Any) -> bytes:
    """``msg`` (a message object of the layout's type, or a ``RigMessage``) as rclpy would serialise it."""
    stamp, frame_id = msg.header.stamp, msg.header.frame_id.encode()
    parts = [LITTLE_ENDIAN, _HEAD.pack(stamp.sec, stamp.nanosec, len(frame_id) + 1), frame_id, b"\x00"]
    offset = 16 + len(frame_id) + 1
    for name in layout.sequences:
        values: Sequence[float] = getattr(msg, name)
        pad = _pad(offset, 4)
        parts += [b"\x00" * pad, _COUNT.pack(len(values))]
        offset += pad + 4
        if len(values):
            pad = _pad(offset, 8)
            parts += [b"\x00" * pad, struct.pack(f"<{len(values)}d", *values)]
            offset += pad + 8 * len(values)
    for name in layout.scalars:
        pad = _pad(offset, 8)
        parts += [b"\x00" * pad, _DOUBLE.pack(getattr(msg, name))]
        offset += pad + 8
    return b"".join(parts)
