"""Per-hop timing of the control path, for bench/hop_budget.py: ``HB_HOP_TRACE=<folder>`` (off by default).

With the variable set, the control path's subscriptions and publishers in one-node processes
(``LINKS`` hands these out) take and send serialised messages, and stamp each step on
``CLOCK_MONOTONIC`` (``hb_core.hop_budget``: arrived, deserialised, publish called, serialised, sent),
keyed by the sample's header stamp. The messages, topics and QoS are the same, byte for byte: rclpy's
own publish serialises the same way, and a raw subscription gets the bytes its typed one would decode.
When the process ends its log goes to ``<folder>/<node>-<pid>.npz``. A measurement of the same code,
never a deployment setting: the log is bounded (``EventLog``), but the stamps cost a few microseconds
a message.
"""

from __future__ import annotations

import atexit
import os
import threading
import time
from pathlib import Path
from typing import Any, Callable

from hb_core.hop_budget import ARRIVED, DESERIALISED, PUBLISH_CALLED, SENT, SERIALISED, EventLog
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message

from hb_common.messages import stamp_to_ns

ENVIRONMENT = "HB_HOP_TRACE"

_log: EventLog | None = None
_lock = threading.Lock()


def folder() -> Path | None:
    """Where traced processes write their logs, or None (not traced)."""
    value = os.environ.get(ENVIRONMENT)
    return Path(value) if value else None


def _process_log(node: Node) -> EventLog:
    """This process's log, made (and its writing at exit arranged) on first use, named after ``node``."""
    global _log
    if _log is None:
        out = folder()
        assert out is not None
        log = _log = EventLog()
        path = out / f"{node.get_name()}-{os.getpid()}.npz"
        atexit.register(lambda: log.save(path))
    return _log


def _add(log: EventLog, stamp_ns: int, topic: int, *events: tuple[int, int]) -> None:
    with _lock:     # the plant's loop thread and the executor thread both stamp
        for event, t_ns in events:
            log.add(stamp_ns, topic, event, t_ns)


class TracedPublisher:
    """A publisher that serialises each message itself and publishes the bytes, stamping both steps."""

    def __init__(self, node: Node, publisher: Publisher[Any]) -> None:
        self.publisher = publisher
        self._log = _process_log(node)
        self._topic = self._log.topic_index(publisher.topic_name)

    def publish(self, msg: Any) -> None:
        called = time.monotonic_ns()
        raw = serialize_message(msg)
        serialised = time.monotonic_ns()
        self.publisher.publish(raw)
        sent = time.monotonic_ns()
        _add(self._log, stamp_to_ns(msg.header.stamp), self._topic,
             (PUBLISH_CALLED, called), (SERIALISED, serialised), (SENT, sent))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.publisher, name)


def traced_subscription(node: Node, msg_type: type[Any], topic: str, callback: Callable[[Any], None],
                        qos: QoSProfile) -> Any:
    """A raw subscription that deserialises each message itself, stamping its arrival and the message built."""
    log = _process_log(node)
    index = log.topic_index(node.resolve_topic_name(topic))

    def on_raw(raw: bytes) -> None:
        arrived = time.monotonic_ns()
        msg = deserialize_message(raw, msg_type)
        _add(log, stamp_to_ns(msg.header.stamp), index, (ARRIVED, arrived), (DESERIALISED, time.monotonic_ns()))
        callback(msg)
    return node.create_subscription(msg_type, topic, on_raw, qos, raw=True)
