"""The control path's publishers and subscriptions on the wire: serialised messages, read and written by struct.

rclpy converts every message between its Python object and CDR through the object's checked
setters: 25 µs to take a ``ShaftState`` here, 10 µs to send one. The control path's endpoints
(``LINKS`` hands these out) take and send the serialised bytes instead, and read and write the
rig messages with ``hb_core.rig_cdr`` (about 2 µs each way): the same topics, types and QoS, and
the same bytes on the wire, so ``ros2 topic echo``, the recorder and Foxglove see what they saw.
A callback gets a ``rig_cdr.RigMessage`` with the message's attribute names, and the nodes publish
one (``messages.*_out``). A message of another type goes through rclpy's conversion as before.
``HB_RIG_CDR=rclpy`` uses rclpy's conversion for every type (the previous encoding, for comparison:
bench/hop_budget.py); a ``RigMessage`` is then first made the ROS message object the nodes built
before.

Bytes that are not a message of the type (another encoding, cut short) never reach the callback:
``Decoder.malformed`` counts them and the node reports it (``in_process.link_values``).

With ``HB_HOP_TRACE`` set each step is stamped (``hb_common.hop_trace``).
"""

from __future__ import annotations

import os
import time
from typing import Any, Callable

from hb_core.hop_budget import ARRIVED, DESERIALISED, PUBLISH_CALLED, SENT, SERIALISED
from hb_core.rig_cdr import LAYOUTS, Layout, MalformedMessage, RigMessage, decode, encode
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message

from hb_common import hop_trace
from hb_common.messages import stamp_to_ns, type_name

ENVIRONMENT = "HB_RIG_CDR"


def codec(msg_type: type[Any]) -> tuple[Callable[[Any], bytes], Callable[[bytes], Any]]:
    """(encode, decode) of ``msg_type``: struct for the rig messages, rclpy's for the rest (or all, by choice).
    Either encode takes a ROS message object or a ``RigMessage`` of the type (``messages.*_out``)."""
    layout = LAYOUTS.get(type_name(msg_type))
    if layout is None:
        return serialize_message, lambda raw: deserialize_message(raw, msg_type)
    # the name written out, with its default: tests/test_switches.py finds every switch read that way
    if os.environ.get("HB_RIG_CDR", "struct") == "rclpy":
        return (lambda msg: serialize_message(as_ros_message(msg_type, layout, msg))), \
            lambda raw: deserialize_message(raw, msg_type)
    return (lambda msg: encode(layout, msg)), (lambda raw: decode(layout, raw))


def as_ros_message(msg_type: type[Any], layout: Layout, msg: Any) -> Any:
    """``msg`` as a ROS message object of ``msg_type`` (a ``RigMessage`` converted; an object as it is)."""
    if not isinstance(msg, RigMessage):
        return msg
    ros = msg_type()
    ros.header.stamp.sec, ros.header.stamp.nanosec = msg.header.stamp.sec, msg.header.stamp.nanosec
    ros.header.frame_id = msg.header.frame_id
    for name in layout.sequences:
        setattr(ros, name, list(getattr(msg, name)))
    for name in layout.scalars:
        setattr(ros, name, getattr(msg, name))
    return ros


class RawPublisher:
    """Publishes each message as the bytes it encodes itself (``publish`` of bytes: rclpy's raw publish)."""

    def __init__(self, node: Node, publisher: Publisher[Any]) -> None:
        self.publisher = publisher
        self._encode, _ = codec(publisher.msg_type)
        self._log = hop_trace.process_log(node)
        self._topic = self._log.topic_index(publisher.topic_name) if self._log is not None else 0

    def publish(self, msg: Any) -> None:
        if self._log is None:
            self.publisher.publish(self._encode(msg))
            return
        called = time.monotonic_ns()
        raw = self._encode(msg)
        serialised = time.monotonic_ns()
        self.publisher.publish(raw)
        sent = time.monotonic_ns()
        hop_trace.add(self._log, stamp_to_ns(msg.header.stamp), self._topic,
                      (PUBLISH_CALLED, called), (SERIALISED, serialised), (SENT, sent))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.publisher, name)


class Decoder:
    """Decodes ``msg_type`` from bytes; what is not such a message gives None, is counted and logged."""

    def __init__(self, node: Node, msg_type: type[Any]) -> None:
        _, self._decode = codec(msg_type)
        self._node = node
        self.malformed = 0

    def __call__(self, raw: bytes) -> Any | None:
        try:
            return self._decode(raw)
        except MalformedMessage as err:
            self.malformed += 1
            self._node.get_logger().warning(f"dropped: {err}", throttle_duration_sec=1.0)
            return None


class RawSubscription:
    """A raw subscription that decodes each message itself and hands it to ``callback``; bytes that are not
    a message of the type are dropped and counted (``malformed``)."""

    def __init__(self, node: Node, msg_type: type[Any], topic: str, callback: Callable[[Any], None],
                 qos: QoSProfile) -> None:
        self.decode = Decoder(node, msg_type)
        self.callback = callback
        self._log = hop_trace.process_log(node)
        self._topic = self._log.topic_index(node.resolve_topic_name(topic)) if self._log is not None else 0
        self.subscription = node.create_subscription(msg_type, topic, self.on_raw, qos, raw=True)

    def on_raw(self, raw: bytes) -> None:
        arrived = time.monotonic_ns()
        msg = self.decode(raw)
        if msg is None:
            return
        if self._log is not None:
            hop_trace.add(self._log, stamp_to_ns(msg.header.stamp), self._topic,
                          (ARRIVED, arrived), (DESERIALISED, time.monotonic_ns()))
        self.callback(msg)

    def __getattr__(self, name: str) -> Any:
        if name == "subscription":      # not made yet
            raise AttributeError(name)
        return getattr(self.subscription, name)
