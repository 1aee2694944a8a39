"""A node's ROS time in nanoseconds, read cheaply on the real-time hot path."""

from __future__ import annotations

import time
from typing import Callable

from rclpy.clock import ClockType
from rclpy.node import Node

from hb_common.topics import CLOCK


def ros_now_ns(node: Node) -> Callable[[], int]:
    """A function returning ``node``'s ROS time (ns), chosen once, at start-up.

    Without simulated time (``use_sim_time`` false: every real-time run) rcl's ROS clock is
    the system clock, so it is read directly, at a small fraction of the cost of
    ``get_clock().now().nanoseconds`` (which builds a Time object), four times a cycle on the
    chain (docs/realtime.md, "What the executor thread may cost the loop"). With simulated time
    (lockstep), the node's clock as it is. hbrig nodes decide lockstep or real time at start-up and never
    switch, so neither does this.
    """
    clock = node.get_clock()
    if (clock.clock_type == ClockType.ROS_TIME and not clock.ros_time_is_active
            and not node.get_parameter("use_sim_time").value):
        return time.time_ns
    return lambda: clock.now().nanoseconds


class WallTimeHint:
    """Names ``use_sim_time:=true`` once, in a WARN, when a node on wall time is fed simulated time.

    A node started without ``use_sim_time`` (wall time, real-time checks on) beside a lockstep plant
    (which publishes /clock and stamps its samples with simulated time) finds every input decades
    old: it drops them as stale, and the plant's loop advances only by its resends. Each dropped
    input is noted here; the first one seen while /clock has a publisher logs the hint. The graph
    is asked at most once a second (ms of a real-time cycle are not spent on it).
    """

    CHECK_PERIOD_NS = 1_000_000_000
    """ns between two looks at /clock's publishers"""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.watching = not node.get_parameter("use_sim_time").value
        self.warned = False
        self._next_check_ns = 0

    def dropped_stale(self) -> None:
        """Note an input dropped as too old; logs the hint (once) if /clock is published. Raises nothing."""
        if not self.watching or self.warned:
            return
        now_ns = time.monotonic_ns()
        if now_ns < self._next_check_ns:
            return
        self._next_check_ns = now_ns + self.CHECK_PERIOD_NS
        if self.node.count_publishers(CLOCK) > 0:
            self.warned = True
            self.node.get_logger().warning(
                "inputs are stamped in simulated time (/clock is published: a lockstep plant) but this node "
                "runs on wall time and drops them as stale, so the loop runs only at the plant's resends: "
                "start it with --ros-args -p use_sim_time:=true")
