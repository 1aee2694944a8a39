"""Service calls the runner repeats until answered: one idempotent request, and every node's ``~/ready``."""

from __future__ import annotations

import time
from typing import Any, Sequence

from hb_common.readiness import READY_SERVICE
from rclpy.node import Node
from std_srvs.srv import Trigger

class RepeatedCall:
    """One idempotent request, asked again every ``REASK_AFTER`` s while unanswered; the first answer to any
    of the asks is the answer.

    A reply can be lost when the request goes out while the server's reply writer is still discovering
    us (``service_is_ready`` only says the request side matched): hence the new asks. Every ask stays
    pending (up to ``MAX_PENDING``), because a reply can also just be late: on a loaded machine (SCHED_FIFO
    rig processes beside this one on two cores) replies can take longer than ``REASK_AFTER``, and
    forgetting each ask when making the next would throw every reply away.
    """

    REASK_AFTER = 1.0
    MAX_PENDING = 64
    """Asks kept pending at most (the oldest is forgotten beyond): a bound, not a budget."""

    def __init__(self, client: Any, request: Any) -> None:
        self.client, self.request = client, request
        self.pending: list[Any] = []
        self.asked_at = 0.0
        self.asks = 0

    def poll(self) -> Any | None:
        """The response once any ask is answered (pending asks are then forgotten); else None, asking again when due."""
        for future in self.pending:
            if future.done():
                self.cancel()
                return future.result()
        now = time.monotonic()
        if (not self.pending or now - self.asked_at > self.REASK_AFTER) and self.client.service_is_ready():
            if len(self.pending) >= self.MAX_PENDING:
                self.client.remove_pending_request(self.pending.pop(0))
            self.pending.append(self.client.call_async(self.request))
            self.asked_at, self.asks = now, self.asks + 1
        return None

    def cancel(self) -> None:
        for future in self.pending:
            self.client.remove_pending_request(future)
        self.pending.clear()


class Readiness:
    """Asks every node's ``~/ready`` (std_srvs/Trigger) until each has answered success once."""

    def __init__(self, monitor: Node, nodes: Sequence[str]) -> None:
        self.calls = {n: RepeatedCall(monitor.create_client(Trigger, f"{n}/{READY_SERVICE}"), Trigger.Request())
                      for n in nodes}
        self.waiting_for: dict[str, str] = dict.fromkeys(nodes, "no answer yet")

    def all_ready(self) -> bool:
        """One round: collect answers, ask again whoever is not ready; True once all have said ready."""
        for name, call in self.calls.items():
            if name not in self.waiting_for:
                continue
            answer = call.poll()
            if answer is None:
                continue
            if answer.success:
                del self.waiting_for[name]
            else:
                self.waiting_for[name] = answer.message
                call.poll()             # not ready yet: ask again at once
        return not self.waiting_for

    def reset(self) -> None:
        """Ask everyone again (after a change that may take readiness away)."""
        self.waiting_for = dict.fromkeys(self.calls, "no answer yet")
        for call in self.calls.values():
            call.cancel()
