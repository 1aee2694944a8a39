"""The traced control path (HB_HOP_TRACE): the same bytes on the wire, each step stamped, over real DDS."""

import numpy as np
from hb_common import hop_trace, messages
from hb_common.in_process import InProcessLinks
from hb_common.node_main import make_executor
from hb_common.testing import spin_until
from hb_core.hop_budget import ARRIVED, DESERIALISED, PUBLISH_CALLED, SENT, SERIALISED
from hb_msgs.msg import RecessPressure
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message

QOS = QoSProfile(depth=10)


def test_a_traced_publisher_sends_what_rclpy_would_and_every_step_is_stamped_in_order(context, tmp_path,
                                                                                       monkeypatch):
    monkeypatch.setenv(hop_trace.ENVIRONMENT, str(tmp_path))
    monkeypatch.setattr(hop_trace, "_log", None)
    links = InProcessLinks()            # not enabled: a one-node process's helpers
    plant, driver, recorder = (Node(n, context=context) for n in ("plant", "driver", "recorder"))
    got: list[RecessPressure] = []
    raw: list[bytes] = []
    pub = links.publisher(plant, RecessPressure, "/cmd", QOS)
    links.subscription(driver, RecessPressure, "/cmd", got.append, QOS)
    recorder.create_subscription(RecessPressure, "/cmd", raw.append, QOS, raw=True)    # as the recorder reads
    assert isinstance(pub, hop_trace.TracedPublisher)
    executor = make_executor(context)
    for node in (plant, driver, recorder):
        executor.add_node(node)
    spin_until(executor, lambda: pub.get_subscription_count() == 2, "matching")
    sent = [messages.pressure_msg(1_000 * (k + 1), [1.5e6 + k, -2.0, 3.0, float("nan")]) for k in range(3)]
    for msg in sent:
        pub.publish(msg)
    spin_until(executor, lambda: len(got) == 3 and len(raw) == 3, "the three messages")
    assert raw == [serialize_message(m) for m in sent]          # byte for byte what rclpy's own publish sends
    for a, b in zip(got, sent, strict=True):
        assert a.header.stamp == b.header.stamp
        assert np.array_equal(np.asarray(a.pressure), np.asarray(b.pressure), equal_nan=True)
    log = hop_trace._log
    assert log is not None and log.topics == ["/cmd"]
    events = log.events()
    for k in range(3):
        rows = events[events[:, 0] == 1_000 * (k + 1)]
        assert list(rows[:, 2]) == [PUBLISH_CALLED, SERIALISED, SENT, ARRIVED, DESERIALISED]
        assert np.all(np.diff(rows[:, 3]) >= 0)               # one clock, in the order the steps happen
    executor.shutdown()
    for node in (plant, driver, recorder):
        node.destroy_node()
