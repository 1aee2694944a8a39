"""Test support, as launch_testing is one: waiting until a condition holds, an rclpy context of a test's
own, and /diagnostics as typed records.

Used by the tests of every package (``src/<pkg>/test``) and by ``tests/``. The ``context`` fixture
comes into a test directory by importing it into its ``conftest.py``. ROS is loaded only where a
helper needs it (the context, the probe), so ``wait_until`` serves tests that start no ROS.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import Executor
    from rclpy.node import Node

__all__ = ["ERROR", "OK", "SPIN_TURN", "STALE", "TIMEOUT", "WARN", "DiagnosticsProbe", "NodeReports", "NodeStatus",
           "context", "rclpy_context", "spin_until", "wait_until"]

TIMEOUT = 30.0
"""s a wait lasts before the test fails, where the caller gives no other"""

SPIN_TURN = 0.05
"""s one executor turn waits for work at most (it returns as soon as it has run a callback)"""

OK, WARN, ERROR, STALE = 0, 1, 2, 3
"""``NodeStatus.level`` values (diagnostic_msgs' DiagnosticStatus levels, which rclpy gives as bytes)"""


def wait_until(done: Callable[[], object], what: str, *, between: Callable[[], object] | None = None,
               timeout: float = TIMEOUT, seen: Callable[[], object] | None = None) -> None:
    """Ask ``done()`` until it answers true, calling ``between()`` after each false answer.

    Args:
        done: the condition; any true value ends the wait.
        what: what is waited for, for the message ("timed out after 30 s waiting for <what>").
        between: what lets the condition change and paces the asking: an executor turn, a receive
            with a timeout, an event's wait. A check that raises when something the test depends on
            died (a node process) belongs here too. None only where ``done()`` itself waits (a
            receive with a timeout): else the asking spins a core.
        timeout: s from the call.
        seen: called once on a timeout; what it returns ends the message ("; seen: ..."), e.g. the
            last status of the node waited on.

    Raises:
        AssertionError: ``done()`` still false after ``timeout``.
    """
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() >= deadline:
            message = f"timed out after {timeout:g} s waiting for {what}"
            raise AssertionError(message if seen is None else f"{message}; seen: {seen()}")
        if between is not None:
            between()


def spin_until(executor: Executor, done: Callable[[], object], what: str, timeout: float = TIMEOUT, *,
               alive: Callable[[], object] | None = None, seen: Callable[[], object] | None = None,
               turn: float = SPIN_TURN) -> None:
    """Spin ``executor`` one turn at a time until ``done()``: ``wait_until`` with executor turns between.

    Args:
        executor: spun with ``spin_once(timeout_sec=turn)``.
        done, what, timeout, seen: as ``wait_until``.
        alive: called after each turn; raises when something the test depends on died
            (``NodeProcess.check_alive``).
        turn: s one turn waits for work at most.

    Raises:
        AssertionError: ``done()`` still false after ``timeout``; whatever ``alive`` raises.
    """
    def one_turn() -> None:
        executor.spin_once(timeout_sec=turn)
        if alive is not None:
            alive()
    wait_until(done, what, between=one_turn, timeout=timeout, seen=seen)


@contextmanager
def rclpy_context(domain_id: int | None = None) -> Iterator[Context]:
    """An rclpy context of its own, initialised (on ``domain_id``, else on the environment's
    ``ROS_DOMAIN_ID``), shut down on leaving whatever was left in it."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        yield ctx
    finally:
        ctx.try_shutdown()


@pytest.fixture
def context() -> Iterator[Context]:
    """An rclpy context of the test's own (``rclpy_context``), shut down after the test."""
    with rclpy_context() as ctx:
        yield ctx


@dataclass(frozen=True)
class NodeStatus:
    """One /diagnostics status of a node: level (``OK``, ``WARN``, ``ERROR``, ``STALE``: 0..3), message,
    and the key values as published (strings)."""

    level: int
    message: str
    values: Mapping[str, str] = field(default_factory=dict)


class DiagnosticsProbe:
    """Subscribes ``node`` to /diagnostics and keeps every report, by status name (the reporting node's
    fully qualified name, e.g. "/sfc_controller"). Whoever spins ``node`` feeds it; ``of(name)``
    reads one node's reports."""

    def __init__(self, node: Node) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from hb_common import qos, topics

        self.status: dict[str, NodeStatus] = {}
        """each node's latest report"""
        self.history: dict[str, list[NodeStatus]] = {}
        """each node's reports, oldest first"""
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, qos.DIAGNOSTICS)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
            status = NodeStatus(level, s.message, {kv.key: kv.value for kv in s.values})
            self.status[s.name] = status
            self.history.setdefault(s.name, []).append(status)

    def of(self, name: str) -> NodeReports:
        """The reports of the node named ``name`` (also those still to come)."""
        return NodeReports(self, name)

    def __str__(self) -> str:
        """Every node's latest status, for a failure message."""
        return "; ".join(str(self.of(name)) for name in self.status)


class NodeReports:
    """One node's /diagnostics reports, as a ``DiagnosticsProbe`` receives them.

    The readers of the latest report (``value``, ``int_value``, ``float_value``, ``flag``) answer ``default``
    (None unless given) before the node's first report and when the report has no such key.
    """

    def __init__(self, probe: DiagnosticsProbe, name: str) -> None:
        self._probe, self.name = probe, name

    @property
    def latest(self) -> NodeStatus | None:
        return self._probe.status.get(self.name)

    @property
    def level(self) -> int | None:
        return None if self.latest is None else self.latest.level

    @property
    def message(self) -> str | None:
        return None if self.latest is None else self.latest.message

    @property
    def history(self) -> list[NodeStatus]:
        """Every report so far, oldest first."""
        return self._probe.history.get(self.name, [])

    @property
    def count(self) -> int:
        """How many reports came so far; ``since(count)`` gives those after."""
        return len(self.history)

    def since(self, count: int) -> list[NodeStatus]:
        """The reports after the first ``count``, oldest first."""
        return self.history[count:]

    def fresh(self) -> Callable[[], bool]:
        """A condition to wait on: true once the node has reported after this call."""
        count = self.count
        return lambda: self.count > count

    def holds(self, predicate: Callable[[NodeStatus], Any]) -> bool:
        """Whether the node has reported and its latest status satisfies ``predicate``."""
        latest = self.latest
        return latest is not None and bool(predicate(latest))

    def value(self, key: str, default: str | None = None) -> str | None:
        """``key`` as published."""
        latest = self.latest
        return default if latest is None else latest.values.get(key, default)

    def int_value(self, key: str, default: int | None = None) -> int | None:
        got = self.value(key)
        return default if got is None else int(got)

    def float_value(self, key: str, default: float | None = None) -> float | None:
        got = self.value(key)
        return default if got is None else float(got)

    def flag(self, key: str, default: bool | None = None) -> bool | None:
        """A boolean value, published as "True" or "False" (anything else raises ValueError)."""
        got = self.value(key)
        if got is None:
            return default
        if got not in ("True", "False"):
            raise ValueError(f"{self.name} reported {key} = {got!r}, not True or False")
        return got == "True"

    def __str__(self) -> str:
        latest = self.latest
        if latest is None:
            return f"{self.name}: no report"
        return f"{self.name}: level {latest.level} {latest.message!r} {dict(latest.values)}"
