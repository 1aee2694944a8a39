"""Test support of the graph tests: spinning until a condition holds, and /diagnostics as typed records."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray
from hb_common import qos, topics
from rclpy.node import Node


def spin_until(spin_once: Callable[[], None], done: Callable[[], bool], what: str, timeout: float,
               alive_check: Callable[[], None] | None = None) -> None:
    """Call ``spin_once()`` (one executor turn) until ``done()``; between turns ``alive_check()`` (raises if a
    process the test depends on died). Raises AssertionError naming ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, f"timed out {what}"
        spin_once()
        if alive_check is not None:
            alive_check()


@dataclass
class NodeStatus:
    """One node's latest /diagnostics status: level (0 OK, 1 WARN, 2 ERROR, 3 STALE), message, key values."""

    level: int
    message: str
    values: dict[str, str] = field(default_factory=dict)


class DiagnosticsProbe:
    """Subscribes ``node`` to /diagnostics and keeps each reporting node's latest status (by status name,
    e.g. "/sfc_controller"). Whoever spins ``node`` feeds it."""

    def __init__(self, node: Node) -> None:
        self.status: dict[str, NodeStatus] = {}
        self.reports = 0
        """statuses received, of every node"""
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, qos.DIAGNOSTICS)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
            self.status[s.name] = NodeStatus(level, s.message, {kv.key: kv.value for kv in s.values})
            self.reports += 1

    def value(self, node: str, key: str) -> str | None:
        """``key``'s latest value reported by ``node``; None before its first report or without the key."""
        got = self.status.get(node)
        return None if got is None else got.values.get(key)

    def int_value(self, node: str, key: str) -> int | None:
        got = self.value(node, key)
        return None if got is None else int(got)

    def float_value(self, node: str, key: str) -> float | None:
        got = self.value(node, key)
        return None if got is None else float(got)

    def holds(self, node: str, predicate: Callable[[NodeStatus], Any]) -> bool:
        """Whether ``node`` has reported and its latest status satisfies ``predicate``."""
        got = self.status.get(node)
        return got is not None and bool(predicate(got))
