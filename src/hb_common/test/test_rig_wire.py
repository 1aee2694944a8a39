"""The control path's endpoints on the wire (hb_common.rig_wire), over real DDS: what a typed rclpy reader
reads, malformed bytes dropped and counted, and each step stamped when traced (HB_HOP_TRACE)."""

import math

import numpy as np
import pytest
from hb_common import hop_trace, messages, rig_wire
from hb_common.in_process import InProcessLinks, link_values
from hb_common.node_main import make_executor
from hb_common.rig_wire import RawPublisher, RawSubscription, codec
from hb_common.testing import spin_until
from hb_core.hop_budget import ARRIVED, DESERIALISED, PUBLISH_CALLED, SENT, SERIALISED
from hb_core.rig_cdr import LAYOUTS, encode
from hb_msgs.msg import RecessPressure, ShaftState
from rclpy.node import Node
from rclpy.qos import QoSProfile

QOS = QoSProfile(depth=10)
LAYOUT = LAYOUTS["hb_msgs/msg/RecessPressure"]


@pytest.fixture
def graph(context):
    """A one-node process's helpers (links not enabled) on a plant, a driver and a typed rclpy reader."""
    links = InProcessLinks()
    nodes = [Node(n, context=context) for n in ("plant", "driver", "recorder")]
    executor = make_executor(context)
    for node in nodes:
        executor.add_node(node)
    yield links, nodes, executor
    executor.shutdown()
    for node in nodes:
        node.destroy_node()


def _sent(n: int) -> list[RecessPressure]:
    return [messages.pressure_msg(1_000 * (k + 1), [1.5e6 + k, -2.0, 3.0, math.nan]) for k in range(n)]


def _same(a: RecessPressure, b: RecessPressure) -> bool:
    return a.header.stamp == b.header.stamp and np.array_equal(np.asarray(a.pressure), np.asarray(b.pressure),
                                                               equal_nan=True)


def test_a_typed_reader_reads_what_the_raw_endpoints_send_and_a_malformed_message_is_dropped(graph):
    links, (plant, driver, recorder), executor = graph
    got, typed, raw = [], [], []
    pub = links.publisher(plant, RecessPressure, "/cmd", QOS)
    sub = links.subscription(driver, RecessPressure, "/cmd", got.append, QOS)
    recorder.create_subscription(RecessPressure, "/cmd", typed.append, QOS)         # rclpy's own conversion
    recorder.create_subscription(RecessPressure, "/cmd", raw.append, QOS, raw=True)
    outsider = recorder.create_publisher(RecessPressure, "/cmd", QOS)
    assert isinstance(pub, RawPublisher) and isinstance(sub, RawSubscription)
    spin_until(executor, lambda: pub.get_subscription_count() == 3 and sub.get_publisher_count() == 2, "matching")
    sent = _sent(3)
    for msg in sent:
        pub.publish(msg)
    spin_until(executor, lambda: len(got) == 3 and len(typed) == 3 and len(raw) == 3, "the three messages")
    assert raw == [encode(LAYOUT, m) for m in sent]
    assert all(_same(a, b) for a, b in zip(typed, sent, strict=True))
    assert all(_same(a, b) for a, b in zip(got, sent, strict=True))
    outsider.publish(b"\x00\x01\x00\x00\x01")       # bytes that are no RecessPressure: dropped, counted
    outsider.publish(sent[0])                       # and the next message still comes through
    spin_until(executor, lambda: len(got) == 4, "the outsider's good message")
    assert sub.decode.malformed == 1 and link_values("command", sub) == {"command_malformed": 1}
    assert _same(got[3], sent[0])


def test_the_raw_endpoints_send_as_many_bytes_as_an_rclpy_publisher_and_the_same_content(graph):
    """rclpy's publish sends the serialised content only (not serialize_message's larger buffer); so does
    ours, for a state with and without velocity (an empty last sequence)."""
    links, (plant, _, recorder), executor = graph
    ours = links.publisher(plant, ShaftState, "/ours", QOS)
    theirs = plant.create_publisher(ShaftState, "/theirs", QOS)
    got: dict[str, list[bytes]] = {"/ours": [], "/theirs": []}
    for topic in got:
        recorder.create_subscription(ShaftState, topic, got[topic].append, QOS, raw=True)
    spin_until(executor, lambda: ours.get_subscription_count() == 1 and theirs.get_subscription_count() == 1,
               "matching")
    x = np.array([1e-6, -2e-5, 3e-6, 4e-5])
    for velocity in (False, True):
        msg = messages.state_msg(5_000, x, with_velocity=velocity)
        ours.publish(msg)
        theirs.publish(msg)
    spin_until(executor, lambda: all(len(v) == 2 for v in got.values()), "both publishers' messages")
    for mine, rclpys in zip(got["/ours"], got["/theirs"], strict=True):
        assert len(mine) == len(rclpys)
        assert mine[:44] == rclpys[:44]             # header, displacement's count and values (no padding)
        assert mine[44:48] == rclpys[44:48]         # velocity's count


def test_traced_each_step_is_stamped_in_order_on_one_clock(graph, tmp_path, monkeypatch):
    monkeypatch.setenv(hop_trace.ENVIRONMENT, str(tmp_path))
    monkeypatch.setattr(hop_trace, "_log", None)
    links, (plant, driver, _), executor = graph
    got: list = []
    pub = links.publisher(plant, RecessPressure, "/cmd", QOS)
    links.subscription(driver, RecessPressure, "/cmd", got.append, QOS)
    spin_until(executor, lambda: pub.get_subscription_count() == 1, "matching")
    for msg in _sent(3):
        pub.publish(msg)
    spin_until(executor, lambda: len(got) == 3, "the three messages")
    log = hop_trace._log
    assert log is not None and log.topics == ["/cmd"]
    events = log.events()
    for k in range(3):
        rows = events[events[:, 0] == 1_000 * (k + 1)]
        assert list(rows[:, 2]) == [PUBLISH_CALLED, SERIALISED, SENT, ARRIVED, DESERIALISED]
        assert np.all(np.diff(rows[:, 3]) >= 0)


def test_a_message_of_another_type_and_the_previous_encoding_go_through_rclpys_conversion(monkeypatch):
    from hb_msgs.msg import HeldVoltage
    from rclpy.serialization import serialize_message
    assert codec(HeldVoltage)[0] is serialize_message
    assert codec(RecessPressure)[0] is not serialize_message
    monkeypatch.setenv(rig_wire.ENVIRONMENT, "rclpy")
    encode, decode = codec(RecessPressure)
    msg = messages.pressure_msg(7, [1.0, 2.0, 3.0, 4.0])
    assert encode(msg) == serialize_message(msg) and type(decode(encode(msg))) is RecessPressure


def test_traced_a_linked_hand_over_is_stamped_publish_called_then_arrived(graph, tmp_path, monkeypatch):
    monkeypatch.setenv(hop_trace.ENVIRONMENT, str(tmp_path))
    monkeypatch.setattr(hop_trace, "_log", None)
    links, (plant, driver, _), _ = graph
    links.enabled = True            # a composed process
    got: list = []
    pub = links.publisher(plant, RecessPressure, "/cmd", QOS)
    links.subscription(driver, RecessPressure, "/cmd", got.append, QOS)
    for msg in _sent(2):
        pub.publish(msg)
    assert len(got) == 2            # handed over in the publishing call
    events = links.log.events()
    for k in range(2):
        rows = events[events[:, 0] == 1_000 * (k + 1)]
        assert list(rows[:, 2]) == [PUBLISH_CALLED, ARRIVED] and rows[1, 3] >= rows[0, 3]
