"""The runner's monitor node: the latest /diagnostics status of every node, and the clients the runner calls."""

from __future__ import annotations

from typing import Callable, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from hb_common import qos, topics
from hb_common.messages import stamp_to_ns
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node
from std_srvs.srv import Trigger

from hb_experiments.repeated_call import Readiness

Spin = Callable[[Callable[[], bool], str], None]
"""``spin_until(done, what)`` (``RigGraph.spin_until``): spin the runner's executor until ``done()``; RunFailed
naming ``what`` if a node dies, another graph joins or the run's time is up meanwhile."""

class GraphMonitor(Node):
    """Keeps the latest /diagnostics status of every node, by node name."""

    def __init__(self, context: rclpy.context.Context | None = None,
                 start_service: str = "/sim_plant/start") -> None:
        super().__init__("hb_runner", context=context)
        self.status: dict[str, dict[str, str]] = {}
        self.stamps: dict[str, int] = {}
        """node -> header stamp of its latest report (ns, the node's clock: system time in real time)"""
        self.reports: dict[str, int] = {}
        """node -> reports received from it"""
        self.arrays = 0
        """/diagnostics messages received"""
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.on_diagnostics, qos.DIAGNOSTICS)
        self.start_client = self.create_client(Trigger, start_service)
        self.lifecycle_client = self.create_client(ChangeState, "/hardware_plant/change_state")
        self.lifecycle_state_client = self.create_client(GetState, "/hardware_plant/get_state")
        # No subscription to the loop's topics: a reader here makes every cycle publish once more, to this
        # process, and wakes it (docs/realtime.md, "The hot path: which thread does what"). The plant
        # times its run.

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        self.arrays += 1
        for s in msg.status:
            self.reports[s.name] = self.reports.get(s.name, 0) + 1
            self.stamps[s.name] = stamp_ns
            self.status[s.name] = {"message": s.message, "level": str(s.level[0]),
                                   **{kv.key: kv.value for kv in s.values}}

    def value(self, node: str, key: str) -> str | None:
        return self.status.get(node, {}).get(key)

    def readiness(self, nodes: Sequence[str]) -> Readiness:
        return Readiness(self, nodes)
