"""The rig messages' struct codec (hb_core.rig_cdr) against rclpy's own serialisation, byte for byte but for the
alignment padding (which Fast CDR does not clear: its bytes are whatever its buffer held), and read back by
rosbags' strict reader."""

import math

import numpy as np
import pytest
from hb_bag.bag import rig_typestore
from hb_common import messages
from hb_core.rig_cdr import LAYOUTS, MalformedMessage, decode, encode
from hb_msgs.msg import BearingLoad, RecessPressure, ShaftState, ValveVoltage
from rclpy.serialization import deserialize_message, serialize_message

TYPES = (ShaftState, RecessPressure, ValveVoltage, BearingLoad)
STORE = rig_typestore()
"""rosbags' reader, as the bag tools read the rig messages: an independent decoder"""


def _random_message(msg_type, rng):
    msg = msg_type()
    msg.header.stamp.sec = int(rng.integers(-2**31, 2**31))
    msg.header.stamp.nanosec = int(rng.integers(0, 2**32))
    msg.header.frame_id = "".join(rng.choice(list("bearing_xyz"), size=int(rng.integers(0, 10))))
    specials = [math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324]
    layout = LAYOUTS[messages.type_name(msg_type)]
    for name in layout.sequences:
        values = rng.normal(size=int(rng.integers(0, 7))) * 10.0 ** rng.integers(-9, 9)
        if values.size and rng.random() < 0.3:
            values[0] = specials[int(rng.integers(len(specials)))]
        setattr(msg, name, values.tolist())
    for name in layout.scalars:
        setattr(msg, name, float(rng.normal()) if rng.random() > 0.2 else specials[int(rng.integers(len(specials)))])
    return msg, layout


def _without_padding(raw: bytes, msg, layout) -> bytes:
    """``raw`` with the alignment padding cut out, found by walking the fields (written independently of the
    codec): Fast CDR leaves padding bytes as whatever its buffer held, so only the rest can be compared."""
    out, offset = bytearray(raw[:16]), 16

    def skip_to(size: int) -> None:
        nonlocal offset
        offset += -(offset - 4) % size

    def take(n: int) -> None:
        nonlocal offset
        out.extend(raw[offset:offset + n])
        offset += n
    take(len(msg.header.frame_id) + 1)
    for name in layout.sequences:
        skip_to(4)
        take(4)
        if len(getattr(msg, name)):
            skip_to(8)
            take(8 * len(getattr(msg, name)))
    for _ in layout.scalars:
        skip_to(8)
        take(8)
    assert offset <= len(raw)
    return bytes(out)       # what follows the content is not sent (serialize_message's margin)


def _same_floats(a, b) -> bool:
    return np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float), equal_nan=True) and \
        [math.copysign(1.0, x) for x in a] == [math.copysign(1.0, x) for x in b]


@pytest.mark.parametrize("msg_type", TYPES, ids=[t.__name__ for t in TYPES])
def test_encode_writes_the_bytes_rclpy_writes_and_decode_reads_them_back(msg_type):
    rng = np.random.default_rng(7)
    for _ in range(300):
        msg, layout = _random_message(msg_type, rng)
        raw = serialize_message(msg)
        mine = encode(layout, msg)
        assert len(raw) - 8 <= len(mine) <= len(raw)      # serialize_message's buffer is sized with a margin
        assert _without_padding(mine, msg, layout) == _without_padding(raw, msg, layout)
        STORE.deserialize_cdr(mine, layout.type_name)      # rosbags' reader refuses a message of the wrong size
        back = decode(layout, raw)
        assert back.header.stamp == msg.header.stamp and back.header.frame_id == msg.header.frame_id
        for name in layout.sequences:
            assert _same_floats(getattr(back, name), getattr(msg, name)), name
        for name in layout.scalars:
            assert _same_floats([getattr(back, name)], [getattr(msg, name)]), name
        assert encode(layout, back) == mine         # a decoded message re-encodes to the same bytes
        theirs = deserialize_message(mine, msg_type)    # what ros2 topic echo, the recorder, Foxglove read
        assert theirs.header == msg.header
        for name in (*layout.sequences, *layout.scalars):
            a, b = getattr(theirs, name), getattr(msg, name)
            assert _same_floats(*(([a], [b]) if name in layout.scalars else (a, b))), name


def test_the_messages_the_nodes_build_decode_to_what_the_checks_accept():
    x = np.array([1e-6, -2e-5, 3e-6, 4e-5])
    state = decode(LAYOUTS["hb_msgs/msg/ShaftState"], serialize_message(messages.state_msg(1_234_567_890_123, x)))
    checked, why = messages.state_from_msg(state)
    assert why == "" and np.array_equal(checked, x)
    assert messages.stamp_to_ns(state.header.stamp) == 1_234_567_890_123 and state.header.frame_id == "bearing"
    load = decode(LAYOUTS["hb_msgs/msg/BearingLoad"], serialize_message(messages.load_msg(5, (100.0, 0.5))))
    assert messages.load_from_msg(load) == ((100.0, 0.5), "")


def test_bytes_that_are_not_such_a_message_are_refused_naming_the_type():
    layout = LAYOUTS["hb_msgs/msg/ShaftState"]
    raw = serialize_message(messages.state_msg(1, np.zeros(4)))
    with pytest.raises(MalformedMessage, match="ShaftState"):
        decode(layout, raw[:30])
    with pytest.raises(MalformedMessage, match="encapsulation"):
        decode(layout, b"\x00\x00" + raw[2:])       # big-endian CDR: not what the rig's nodes write
    with pytest.raises(AttributeError):
        _ = decode(layout, raw).pressure
