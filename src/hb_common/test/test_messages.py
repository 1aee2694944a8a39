"""hb_common.messages: numpy <-> rig messages, exact both ways, and every bad input refused with a reason."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from hb_common import messages
from hb_common import rig_wire
from hb_core.applied_output import AppliedOutput
from hb_msgs.msg import BearingLoad, RecessPressure, ShaftState, ValveVoltage
from rclpy.serialization import deserialize_message, serialize_message

STAMP_NS = 1_797_798_852_845_815_497


def test_messages_carry_stamp_frame_and_values_exactly():
    x = np.array([1.25e-7, -3.5e-6, -2.0e-8, 4.0e-6])
    state = messages.state_msg(STAMP_NS, x)
    assert messages.stamp_to_ns(state.header.stamp) == STAMP_NS and state.header.frame_id == messages.FRAME_ID
    back, why = messages.state_from_msg(state)
    assert why == "" and np.array_equal(back, x)
    p = np.array([1.0e6, 2.5e6, 0.0, 5.0e6])
    for build, read, field in ((messages.pressure_msg, messages.pressure_from_msg, "pressure"),
                               (messages.voltage_msg, messages.voltage_from_msg, "voltage")):
        msg = build(STAMP_NS, p)
        assert messages.stamp_to_ns(msg.header.stamp) == STAMP_NS
        values, why = read(msg)
        assert why == "" and np.array_equal(values, p) and list(getattr(msg, field)) == p.tolist()
    load, why = messages.load_from_msg(messages.load_msg(STAMP_NS, (100.0, 0.5)))
    assert why == "" and load == (100.0, 0.5)


def test_a_message_built_here_serialises_as_one_built_field_by_field():
    """The in-place header and the list conversion give the same bytes on the wire as the plain way."""
    p = np.array([1.0e6, 2.5e6, 0.0, 5.0e6])
    plain = RecessPressure()
    plain.header.stamp = Time(sec=STAMP_NS // 10**9, nanosec=STAMP_NS % 10**9)
    plain.header.frame_id = messages.FRAME_ID
    plain.pressure = [float(v) for v in p]
    assert serialize_message(messages.pressure_msg(STAMP_NS, p)) == serialize_message(plain)


def _built_both_ways(rng, specials: bool):
    """(for the control path, ROS object, type) of every rig message the nodes publish, from one random draw."""
    stamp = int(rng.integers(0, 2**31 * 10**9))     # header.stamp.sec is an int32
    x, p = rng.normal(size=4) * 1e-6, rng.normal(size=4) * 1e6
    if specials:
        x[int(rng.integers(4))] = rng.choice([math.nan, math.inf, -math.inf, -0.0])
        p[int(rng.integers(4))] = rng.choice([math.nan, -math.inf, 5e-324])
    load = (abs(float(x[0])) * 1e8, float(x[1]))
    return [(messages.state_out(stamp, x), messages.state_msg(stamp, x), ShaftState),
            (messages.state_out(stamp, x, with_velocity=False), messages.state_msg(stamp, x, with_velocity=False),
             ShaftState),
            (messages.pressure_out(stamp, p), messages.pressure_msg(stamp, p), RecessPressure),
            (messages.voltage_out(stamp, p), messages.voltage_msg(stamp, p), ValveVoltage),
            (messages.load_out(stamp, load), messages.load_msg(stamp, load), BearingLoad)]


def test_a_message_built_for_the_control_path_is_the_ros_objects_message_byte_for_byte():
    """``*_out`` (no ROS object) against ``*_msg`` through the struct codec: the same bytes, NaN and inf too."""
    rng = np.random.default_rng(11)
    for k in range(200):
        for out, ros, msg_type in _built_both_ways(rng, specials=k % 2 == 1):
            encode, decode = rig_wire.codec(msg_type)
            assert encode(out) == encode(ros), msg_type.__name__
            assert encode(decode(encode(out))) == encode(out)


def test_with_the_previous_encoding_a_message_built_for_the_control_path_is_made_the_ros_object(monkeypatch):
    monkeypatch.setenv(rig_wire.ENVIRONMENT, "rclpy")
    rng = np.random.default_rng(12)
    for _ in range(50):
        for out, ros, msg_type in _built_both_ways(rng, specials=False):
            encode, decode = rig_wire.codec(msg_type)
            assert deserialize_message(encode(out), msg_type) == ros and decode(encode(out)) == ros


def test_the_checks_read_a_message_built_for_the_control_path_as_the_ros_object():
    rng = np.random.default_rng(13)
    read = {ShaftState: messages.state_from_msg, RecessPressure: messages.pressure_from_msg,
            ValveVoltage: messages.voltage_from_msg, BearingLoad: messages.load_from_msg}
    for k in range(100):
        for out, ros, msg_type in _built_both_ways(rng, specials=k % 2 == 1):
            (a, why_a), (b, why_b) = read[msg_type](out), read[msg_type](ros)
            assert why_a == why_b and messages.stamp_to_ns(out.header.stamp) == messages.stamp_to_ns(ros.header.stamp)
            assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize("bad, reason", [([1.0, math.nan, 0.0, 0.0], "non-finite"),
                                         ([1.0, 0.0, -math.inf, 0.0], "non-finite"),
                                         ([1.0, 0.0, 0.0], "3 elements, expected 4")])
def test_a_bad_vector_is_refused_with_its_reason(bad, reason):
    msg = RecessPressure()
    msg.pressure = bad
    values, why = messages.pressure_from_msg(msg)
    assert values is None and reason in why and "pressure" in why


def test_large_finite_values_are_not_taken_for_non_finite_ones():
    msg = RecessPressure()
    msg.pressure = [1e308, 1e308, -1e308, 0.0]      # their sum overflows; each is finite
    values, why = messages.pressure_from_msg(msg)
    assert why == "" and values[0] == 1e308


def test_a_state_without_velocity_is_taken_only_when_allowed():
    msg = ShaftState()
    msg.displacement = [1e-6, -1e-6]
    assert messages.state_from_msg(msg)[0] is None
    x, why = messages.state_from_msg(msg, require_velocity=False)
    assert why == "" and x[0] == 1e-6 and math.isnan(x[1])


def test_applied_output_follows_the_reporters_and_their_report():
    outputs = AppliedOutput()
    assert outputs.applied()            # nobody reports (the sim plant): every command is applied
    outputs.reporters = 1
    assert not outputs.applied()        # a reporter whose latched state has not arrived: safe
    outputs.report(True)
    assert outputs.applied()
    outputs.report(False)
    assert not outputs.applied() and outputs.changes == 1
    outputs.reporters = 0
    outputs.report(True)                # a report counts as a reporter before the next look
    assert outputs.reporters == 1 and outputs.applied()
