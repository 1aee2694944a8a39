"""``~/ready`` (std_srvs/Trigger): whether a node can take part in a run now.

Runners ask each node's ``~/ready`` instead of reading a string out of
``/diagnostics``: the answer is the node's own (success, and a message saying what
it still waits for), at the moment of the call.
"""

from __future__ import annotations

from typing import Callable

from rclpy.node import Node
from std_srvs.srv import Trigger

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


def links_ready(links_matched: Callable[[], bool]) -> Callable[[], tuple[bool, str]]:
    """A ``ready`` for nodes that are ready once their topics are matched."""
    return lambda: (True, "links matched") if links_matched() else (False, "waiting for topics to match")
