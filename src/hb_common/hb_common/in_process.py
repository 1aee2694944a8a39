"""In-process links: the control path of a composed process without a DDS hop per message.

rclcpp's component container has intra-process communication; rclpy has none. This is
its counterpart for the rig's control path. In a process that runs several rig nodes
(``rig_container``, ``enable()`` is called before the nodes are built), a message
published on a linked topic is

1. handed to every linked subscription of that topic in this process at once, in the
   publishing thread (a plain function call: no serialisation, no executor wake-up);
2. published over DDS whenever a reader outside the linked subscriptions has matched, so every
   other process (recorder, monitor, ``ros2 topic echo``) sees exactly the same messages; with no
   such reader it is not (rclcpp's intra-process rule, ``LinkedPublisher``). Inside a cycle's
   ``LINKS.chain()`` (the plants' real-time cycles) that publish waits until the chain is done, so
   the DDS side of a cycle follows the valve command instead of delaying it.

A linked subscription also subscribes over DDS once its topic has a publisher outside the
process, so that publisher is heard as by a plain subscription (a second host, a test injecting messages);
while every publisher is linked it does not, and the process receives no copies of its own
messages. Once subscribed, the DDS copy of a message that was already handed over in
process is recognised by its header stamp and dropped unconverted (``copies_dropped``):
the subscription reads raw CDR and decodes only the stamp for that check.

In one-node processes (``ros2 run``) nothing is linked: the helpers return publishers and
subscriptions of serialised messages, read and written by ``struct`` (``hb_common.rig_wire``),
which publish and take over DDS the same bytes as rclpy's typed ones.
Real time and lockstep are both linked; in lockstep the simulated plant starts the next step as an
executor task once the chain has answered (``SimPlant._send``), so one step never runs inside the
previous one.

Threads: the handed-over callback runs in the publisher's thread (the simulated plant's
loop thread, or the executor thread with ``realtime_loop: executor``; the I/O thread for the
hardware plant), so a node whose
linked callback shares state with its other callbacks guards both with its own lock.
"""

from __future__ import annotations

import os
import struct
import threading
import time
from collections import deque
from contextlib import contextmanager
from typing import Any, Callable, Generic, Iterator

from hb_core.hop_budget import ARRIVED, PUBLISH_CALLED, EventLog

from hb_common import hop_trace
from hb_common.messages import NS_PER_S, stamp_to_ns
from hb_common.rig_wire import Decoder, RawPublisher, RawSubscription
from hb_common.timer_callback import timer_callback
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from rclpy.type_support import MsgT

COPY_WINDOW = 1024
"""Stamps handed over in process that a subscription remembers to recognise their DDS copies. In real time
the DDS reader keeps only the newest sample (depth 1), so its copy lags by a cycle or two; in lockstep the
reader keeps 1000 and the executor takes the copies between steps, so they lag little, but may lag more
behind a slow callback (a parameter change redesigning the controller)."""

_CDR_STAMP = {0: struct.Struct(">iI"), 1: struct.Struct("<iI")}
"""std_msgs/Header's stamp (int32 sec, uint32 nanosec) right after the 4-byte CDR encapsulation header,
whose second byte says the byte order (0 big-, 1 little-endian)."""


def cdr_header_stamp_ns(raw: bytes) -> int | None:
    """The header stamp of a serialised message that starts with a std_msgs/Header (all rig messages do)."""
    layout = _CDR_STAMP.get(raw[1]) if len(raw) >= 12 else None
    if layout is None:
        return None
    sec, nanosec = layout.unpack_from(raw, 4)
    return sec * NS_PER_S + nanosec


OUTSIDER_CHECK_PERIOD = 0.25
"""Wall time between looks for a publisher of a linked topic outside the process (s)."""


class LinkedSubscription(Generic[MsgT]):
    """A subscription whose in-process publishers hand their messages over directly.

    It subscribes over DDS only once the topic has a publisher that is not linked in this process
    (another process, a second host, a test injecting messages), looked for every
    ``OUTSIDER_CHECK_PERIOD``: while every publisher is linked, a DDS subscription would only
    receive copies of what was handed over, each one waking the executor and taking the
    interpreter lock from the thread running the chain, every cycle. Once subscribed it stays so.
    """

    def __init__(self, links: InProcessLinks, node: Node, msg_type: type[MsgT], topic: str,
                 callback: Callable[[MsgT], None], qos: QoSProfile) -> None:
        self.msg_type = msg_type
        self.decode = Decoder(node, msg_type)
        self.callback = callback
        self.handed_over = 0
        self.copies_dropped = 0
        self._order: deque[int] = deque()
        self._stamps: set[int] = set()
        self._links, self._node, self._qos = links, node, qos
        self.topic_name = node.resolve_topic_name(topic)
        self.subscription: Subscription[Any] | None = None
        self._outsider_check: Timer | None = None
        if links.dds_always:
            self.subscribe_over_dds()
        else:
            self._outsider_check = node.create_timer(OUTSIDER_CHECK_PERIOD,
                                                     timer_callback(self.look_for_outsiders),
                                                     clock=Clock(clock_type=ClockType.STEADY_TIME))

    def look_for_outsiders(self) -> None:
        """Subscribe over DDS once the graph knows a publisher of the topic that is not linked here."""
        if self.subscription is None and self._node.count_publishers(self.topic_name) > self._links.publishers(
                self.topic_name):
            self.subscribe_over_dds()

    def subscribe_over_dds(self) -> None:
        if self.subscription is None:
            self.subscription = self._node.create_subscription(self.msg_type, self.topic_name, self._from_dds,
                                                               self._qos, raw=True)
        if self._outsider_check is not None:
            self._outsider_check.cancel()
            self._node.destroy_timer(self._outsider_check)
            self._outsider_check = None

    def expect(self, stamp_ns: int) -> None:
        """Note a stamp about to be handed over (before its DDS copy can be taken in another thread)."""
        if len(self._order) >= COPY_WINDOW:
            self._stamps.discard(self._order.popleft())
        self._order.append(stamp_ns)
        self._stamps.add(stamp_ns)

    def hand_over(self, msg: MsgT) -> None:
        self.handed_over += 1
        if self._links.log is not None:
            hop_trace.add(self._links.log, stamp_to_ns(msg.header.stamp), self._links.log.topic_index(self.topic_name),
                          (ARRIVED, time.monotonic_ns()))
        self.callback(msg)

    def _from_dds(self, raw: bytes) -> None:
        if cdr_header_stamp_ns(raw) in self._stamps:
            self.copies_dropped += 1
            return
        msg = self.decode(raw)
        if msg is not None:
            self.callback(msg)

    def get_publisher_count(self) -> int:
        """Publishers heard: over DDS once subscribed; before, the linked ones of this process."""
        if self.subscription is not None:
            return self.subscription.get_publisher_count()
        return self._links.publishers(self.topic_name)


READERS_CHECK_PERIOD = 0.25
"""Wall time between looks at how many DDS readers a linked publisher has matched (s)."""


class LinkedPublisher(Generic[MsgT]):
    """A DDS publisher that first hands each message to the linked subscriptions of this process.

    Over DDS it publishes only while a reader other than this process's linked subscriptions has
    matched it (a recorder, a monitor, ``ros2 topic echo``, a node in another process): rclcpp's
    intra-process rule (``get_subscription_count() > get_intra_process_subscription_count()``). With no
    such reader a publish would only cost the loop its serialisation. The matched count is looked up
    every ``READERS_CHECK_PERIOD``, whenever ``get_subscription_count`` is called (readiness does:
    ``hb_common.readiness.output_waits``) and when a run starts (``InProcessLinks.count_readers``, the
    simulated plant's ``~/start``): a run's first messages go to every reader matched by then. A reader
    that joins later gets the messages from at most ``READERS_CHECK_PERIOD`` after it matched.
    """

    def __init__(self, links: InProcessLinks, publisher: Publisher[MsgT], node: Node) -> None:
        self.publisher = publisher
        self.topic_name = publisher.topic_name
        self._links = links
        self.dds_skipped = 0
        """messages not published over DDS: no reader outside the linked subscriptions"""
        self._outside_readers = 0
        """DDS readers matched at the last look, less this process's linked subscriptions subscribed over DDS"""
        self.get_subscription_count()
        node.create_timer(READERS_CHECK_PERIOD, timer_callback(self.get_subscription_count),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish(self, msg: Any) -> None:
        """To the linked subscriptions first, then over DDS (their DDS copies expected before they can arrive).

        Handing over first keeps the DDS publish, and the executor wake-up its in-process copy causes, off
        the chain, which publishing first would lengthen (docs/realtime.md, "The hot path: which thread does
        what"). So a recording receives the commands answering a state before that state (its stamps say
        which is which).
        """
        local = self._links.subscribers(self.topic_name)
        if self._links.log is not None:
            hop_trace.add(self._links.log, stamp_to_ns(msg.header.stamp), self._links.log.topic_index(self.topic_name),
                          (PUBLISH_CALLED, time.monotonic_ns()))
        if local:
            stamp_ns = stamp_to_ns(msg.header.stamp)
            for sub in local:
                sub.expect(stamp_ns)
            for sub in local:
                sub.hand_over(msg)
        if self._outside_readers <= 0 and not self._links.dds_always_published:
            self.dds_skipped += 1
            return
        deferred = self._links.deferred()
        if deferred is not None:
            deferred.append((self.publisher, msg))
        else:
            self.publisher.publish(msg)

    def heard(self) -> bool:
        """Whether a message published now reaches anyone: a linked subscription, or a reader outside them
        (as the last look found it). A message nobody hears need not even be built (``heard``)."""
        return (self._outside_readers > 0 or self._links.dds_always_published
                or bool(self._links.subscribers(self.topic_name)))

    def get_subscription_count(self) -> int:
        """DDS readers matched; also the look the DDS-or-not decision of ``publish`` uses from now on."""
        readers = self.publisher.get_subscription_count()
        local = sum(sub.subscription is not None for sub in self._links.subscribers(self.topic_name))
        self._outside_readers = readers - local
        return readers

    def linked_readers(self) -> int:
        """The linked subscriptions of this topic in this process (handed over to, whatever DDS has matched)."""
        return len(self._links.subscribers(self.topic_name))


class InProcessLinks:
    """The linked subscriptions of this process, by resolved topic name."""

    def __init__(self) -> None:
        self.enabled = False
        self._subscribers: dict[str, list[LinkedSubscription[Any]]] = {}
        self._publishers: dict[str, int] = {}
        self._linked_publishers: list[LinkedPublisher[Any]] = []
        self._nodes: list[Node] = []
        """the nodes with linked endpoints: the rig nodes of this process"""
        self.log: EventLog | None = None
        """this process's hop trace (``HB_HOP_TRACE``): hand-overs stamped, set by the first linked endpoint"""
        self._chain = threading.local()
        self.defer = os.environ.get("HB_IN_PROCESS_DEFER", "on") != "off"
        """Whether a chain defers its DDS publishes (``HB_IN_PROCESS_DEFER=off``: not, for comparison)."""
        self.dds_always = os.environ.get("HB_IN_PROCESS_DDS", "outsiders") == "always"
        """Whether linked subscriptions subscribe over DDS from the start (``HB_IN_PROCESS_DDS=always``, for
        comparison) instead of once a publisher outside the process appears."""
        self.dds_always_published = os.environ.get("HB_IN_PROCESS_UNHEARD", "skip") == "publish"
        """Whether linked publishers publish over DDS even with no reader outside the linked subscriptions
        (``HB_IN_PROCESS_UNHEARD=publish``, for comparison)."""

    @contextmanager
    def chain(self, owed: list[tuple[Publisher[Any], Any]] | None = None) -> Iterator[None]:
        """Run one cycle's chain: inside, linked publishers of this thread hand over at once and publish over
        DDS when the chain is done, in the order they were called.

        With ``owed``, the DDS publishes are appended to it instead, for the caller to make with
        ``publish_owed`` when it has time: the hardware plant's I/O thread makes them once no datagram
        is waiting, so the next sample's command never waits behind this cycle's DDS side.

        Each DDS publish costs tens of microseconds and wakes the executor thread for its in-process copy,
        which then takes the GIL whenever the chain lets go of it (a ``sendto``, a numpy call), so the
        chain's own calls take longer (docs/realtime.md, "The hot path: which thread does what"). Deferred, the
        DDS side of the cycle follows the valve command instead of delaying it. Nested chains publish with
        the outermost.
        """
        if not self.defer or getattr(self._chain, "queue", None) is not None:
            yield
            return
        queue: list[tuple[Publisher[Any], Any]] = [] if owed is None else owed
        self._chain.queue = queue
        try:
            yield
        finally:
            self._chain.queue = None
        if owed is None:
            self.publish_owed(queue)

    @staticmethod
    def publish_owed(owed: list[tuple[Publisher[Any], Any]]) -> None:
        """Make the DDS publishes ``chain(owed)`` held back, oldest first, and forget them."""
        for publisher, msg in owed:
            publisher.publish(msg)
        owed.clear()

    def deferred(self) -> list[tuple[Publisher[Any], Any]] | None:
        """The DDS publishes this thread's chain still owes, or None outside a chain."""
        return getattr(self._chain, "queue", None)

    def subscribers(self, topic_name: str) -> list[LinkedSubscription[Any]]:
        return self._subscribers.get(topic_name, [])

    def publishers(self, topic_name: str) -> int:
        """How many linked publishers of this process publish ``topic_name``."""
        return self._publishers.get(topic_name, 0)

    def publisher(self, node: Node, msg_type: type[MsgT], topic: str, qos: QoSProfile) -> Any:
        """A publisher of a message with a header, sending serialised messages (``rig_wire.RawPublisher``): linked
        while the links are enabled."""
        publisher = RawPublisher(node, node.create_publisher(msg_type, topic, qos))
        if not self.enabled:
            return publisher
        self._note(node)
        self._publishers[publisher.topic_name] = self.publishers(publisher.topic_name) + 1
        linked = LinkedPublisher(self, publisher, node)
        self._linked_publishers.append(linked)
        return linked

    def count_readers(self) -> None:
        """Every linked publisher looks up its matched DDS readers now (a run starting: its first messages go
        to every reader matched by then, not from the next ``READERS_CHECK_PERIOD`` on)."""
        for publisher in self._linked_publishers:
            publisher.get_subscription_count()

    def subscription(self, node: Node, msg_type: type[MsgT], topic: str, callback: Callable[[MsgT], None],
                     qos: QoSProfile) -> Any:
        """A subscription: linked while the links are enabled, else one taking serialised messages
        (``rig_wire.RawSubscription``)."""
        if not self.enabled:
            return RawSubscription(node, msg_type, topic, callback, qos)
        self._note(node)
        sub: LinkedSubscription[MsgT] = LinkedSubscription(self, node, msg_type, topic, callback, qos)
        self._subscribers.setdefault(sub.topic_name, []).append(sub)
        return sub

    def _note(self, node: Node) -> None:
        if not any(n is node for n in self._nodes):
            self._nodes.append(node)
        if self.log is None:
            self.log = hop_trace.process_log(node)

    def clock_readers_outside(self, clock_publisher: Publisher[Any]) -> int:
        """/clock readers matched other than this process's rig nodes' own time sources (a recorder, a monitor,
        ``ros2 topic echo``, a node in another process). Each node here on simulated time reads /clock through
        rclpy's TimeSource, one subscription per node; they need its newest value only when the executor
        turns (their timers, diagnostics stamps and watchdog), not every message."""
        here = sum(bool(n.get_parameter("use_sim_time").value) for n in self._nodes)
        return clock_publisher.get_subscription_count() - here

    def clear(self) -> None:
        """Hand nothing over any more (before the nodes are destroyed: a thread of one node may still publish)."""
        self._subscribers.clear()
        self._publishers.clear()
        self._linked_publishers.clear()
        self._nodes.clear()


def heard(publisher: object) -> bool:
    """Whether a message published on ``publisher`` now would reach anyone. A plain rclpy publisher (a one-node
    process) always publishes; a linked one not while nobody listens (the pressures of a composed rig that
    nothing records: building them is a measurable share of the loop; docs/realtime.md, "The hot path: which
    thread does what")."""
    return not isinstance(publisher, LinkedPublisher) or publisher.heard()


def link_values(prefix: str, subscription: object) -> dict[str, int]:
    """/diagnostics values of a control-path subscription: how many messages were not a message of the type
    (dropped); linked, also how many came in process and how many DDS copies of them were dropped."""
    if isinstance(subscription, RawSubscription):
        return {f"{prefix}_malformed": subscription.decode.malformed}
    if not isinstance(subscription, LinkedSubscription):
        return {}
    return {f"{prefix}_in_process": subscription.handed_over,
            f"{prefix}_dds_subscribed": subscription.subscription is not None,
            f"{prefix}_dds_copies_dropped": subscription.copies_dropped,
            f"{prefix}_malformed": subscription.decode.malformed}


LINKS = InProcessLinks()
"""This process's links (one per process, like rclcpp's intra-process manager per context)."""


def enable() -> None:
    """Link the control path of the nodes built after this call (the composed container)."""
    LINKS.enabled = True
