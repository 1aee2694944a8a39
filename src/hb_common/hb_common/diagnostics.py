"""Publishing a node's health on /diagnostics (diagnostic_msgs/DiagnosticArray)."""

from __future__ import annotations

from typing import Callable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from hb_common import qos, topics
from hb_common.timer_callback import timer_callback
from hb_core.realtime import ThreadSettings, WakeupLatencyHold, interpreter_handed_over_often

OK, WARN, ERROR, STALE = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR, DiagnosticStatus.STALE

FIRST_REPORT_POLL = 0.02
"""s between the checks for a matched reader before the first report"""

StatusReport = tuple[int, str, Mapping[str, object]]
"""(level, message, key-values) returned by a node's status callback."""


class DiagnosticsPublisher:
    """Publishes one DiagnosticStatus for ``node`` every ``period`` seconds of wall time.

    Wall (steady) time, not ROS time: in lockstep, simulated time stands still when the
    loop stalls, and that is exactly when the diagnostics must keep coming. The first
    report goes out as soon as a reader has matched (checked every ``FIRST_REPORT_POLL``
    during the first period), so a monitor sees a node started within a period sooner.

    Args:
        node: the node reporting.
        report: returns (level, message, values) for the status.
        period: publishing period (s).
        hardware_id: DiagnosticStatus.hardware_id.
    """

    def __init__(self, node: Node, report: Callable[[], StatusReport], period: float = 0.5,
                 hardware_id: str = "hbrig") -> None:
        self._node = node
        self._report = report
        self._hardware_id = hardware_id
        self.thread_settings: list[ThreadSettings | WakeupLatencyHold] = []
        """What ``thread_priority`` / ``cpu_affinity`` gave each real-time thread of the node, and the process's
        CPU wake-up latency request (see
        ``hb_core.realtime``): reported with every status; a refused setting raises the level to WARN."""
        self._pub = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = node.create_timer(period, timer_callback(self.publish), clock=steady)
        self._first_polls = max(1, round(period / FIRST_REPORT_POLL))
        self._first = node.create_timer(FIRST_REPORT_POLL, timer_callback(self._first_report), clock=steady)

    def _first_report(self) -> None:
        self._first_polls -= 1
        matched = self._pub.get_subscription_count() > 0
        if matched or self._first_polls <= 0:
            self._node.destroy_timer(self._first)
            if matched:
                self.publish()

    def publish(self) -> None:
        # a report holds the interpreter for 0.5 to 2 ms (its figures, the message, the publish): with CPython's
        # 5 ms switch interval a loop or I/O thread of this process would wait for all of it, samples late
        with interpreter_handed_over_often():
            self._publish()

    def _publish(self) -> None:
        level, message, values = self._report()
        settings = list(self.thread_settings)
        if settings:
            values = {**values, **{k: v for t in settings for k, v in t.values().items()}}
            if any(t.fallback for t in settings) and level < WARN:
                level, message = WARN, f"{message}; real-time settings not applied (see *_rt_fallback)"
        status = DiagnosticStatus(level=level, name=self._node.get_fully_qualified_name(), message=message,
                                  hardware_id=self._hardware_id,
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(array)


class DropCounter:
    """Counts dropped messages by reason and remembers the last reason, for diagnostics."""

    def __init__(self) -> None:
        self.total = 0
        self.last_reason = ""

    def drop(self, reason: str) -> None:
        self.total += 1
        self.last_reason = reason

    def values(self, prefix: str) -> dict[str, object]:
        return {f"{prefix}_dropped": self.total, f"{prefix}_last_drop_reason": self.last_reason or "-"}
