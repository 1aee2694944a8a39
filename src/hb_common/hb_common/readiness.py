"""``~/ready`` (std_srvs/Trigger): whether a node can take part in a run now.

Runners ask each node's ``~/ready`` instead of reading a string out of
``/diagnostics``: the answer is the node's own (success, and a message saying what
it still waits for), at the moment of the call.
"""

from __future__ import annotations

from typing import Callable, Protocol

from rclpy.node import Node
from std_srvs.srv import Trigger

from hb_common import topics

READY_SERVICE = "ready"
"""Relative to the node: ``/<node>/ready``."""


class ReadinessService:
    """Serves ``~/ready`` for ``node``: ``ready()`` gives (ready, what it waits for when not)."""

    def __init__(self, node: Node, ready: Callable[[], tuple[bool, str]]) -> None:
        self._ready = ready
        self._service = node.create_service(Trigger, f"~/{READY_SERVICE}", self._answer)

    def _answer(self, _: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self._ready()
        return response


class _Writer(Protocol):
    topic_name: str

    def get_subscription_count(self) -> int: ...


class _Reader(Protocol):
    topic_name: str

    def get_publisher_count(self) -> int: ...


def output_waits(node: Node, publisher: _Writer, *, loop_peer: bool = False) -> str | None:
    """What ``publisher`` still waits for before its first message reaches every reader; None when nothing.

    A reader that has matched the writer (the reader's own count) may not yet be matched by the writer,
    which only sends to readers it has matched: the first message of a run is then lost to it. So the
    writer's matched count must cover every reader this node's graph knows of. With ``loop_peer``, one of
    them must be the loop's next node (a node that itself writes a rig topic), not only a recorder or a
    monitor that happened to be discovered first: else step 0 of a lockstep run can be lost to the loop,
    and the run waits one 0.5 s retransmission. A linked publisher (``hb_common.in_process``) with linked
    readers has its loop peer in this process.
    """
    readers = node.get_subscriptions_info_by_topic(publisher.topic_name)
    matched = publisher.get_subscription_count()
    if matched < len(readers):
        return f"{publisher.topic_name}: {matched} of {len(readers)} readers matched"
    if loop_peer:
        if getattr(publisher, "linked_readers", lambda: 0)() > 0:
            return None     # composed: the loop's next node is in this process, handed over to directly
        me = (node.get_namespace(), node.get_name())
        writers = _rig_writers(node) - {me}
        if not any((r.node_namespace, r.node_name) in writers for r in readers):
            return f"{publisher.topic_name}: no loop node reads it yet"
    return None


def input_waits(subscription: _Reader) -> str | None:
    """What ``subscription`` still waits for: a matched writer; None when it has one."""
    return None if subscription.get_publisher_count() > 0 else f"{subscription.topic_name}: no writer matched"


def _rig_writers(node: Node) -> set[tuple[str, str]]:
    """(namespace, name) of every node writing a rig topic, as this node's graph knows them."""
    found: set[tuple[str, str]] = set()
    for topic in topics.RIG_TOPICS:
        found.update((info.node_namespace, info.node_name) for info in node.get_publishers_info_by_topic(topic))
    return found


def waiting_for(*waits: str | None) -> list[str]:
    """The non-empty entries of ``waits``: what a node's links still wait for."""
    return [w for w in waits if w]


def links_ready(links_waiting: Callable[[], list[str]]) -> Callable[[], tuple[bool, str]]:
    """A ``ready`` for nodes that are ready once their links are matched (``links_waiting`` empty)."""
    def ready() -> tuple[bool, str]:
        waiting = links_waiting()
        return (False, "waiting for " + "; ".join(waiting)) if waiting else (True, "links matched")
    return ready
