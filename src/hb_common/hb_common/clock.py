"""A node's ROS time in nanoseconds, read cheaply on the real-time hot path."""

from __future__ import annotations

import time
from typing import Callable

from rclpy.clock import ClockType
from rclpy.node import Node


def ros_now_ns(node: Node) -> Callable[[], int]:
    """A function returning ``node``'s ROS time (ns), chosen once, at start-up.

    Without simulated time (``use_sim_time`` false: every real-time run) rcl's ROS clock is
    the system clock, so it is read directly: 0.1 us instead of the 8 us of
    ``get_clock().now().nanoseconds`` (which builds a Time object), four times a cycle on
    the chain. With simulated time (lockstep), the node's clock as it is. hbrig nodes decide
    lockstep or real time at start-up and never switch, so neither does this.
    """
    clock = node.get_clock()
    if (clock.clock_type == ClockType.ROS_TIME and not clock.ros_time_is_active
            and not node.get_parameter("use_sim_time").value):
        return time.time_ns
    return lambda: clock.now().nanoseconds
