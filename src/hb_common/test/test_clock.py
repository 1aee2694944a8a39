"""hb_common.clock: the node's ROS time, read directly from the system clock only without simulated time."""

from __future__ import annotations

import time

from hb_common.clock import ros_now_ns
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time as RosTime


def test_real_time_reads_the_system_clock_which_is_the_ros_clock(context):
    node = Node("clock_real_time", context=context)
    try:
        now = ros_now_ns(node)
        assert now is time.time_ns
        ros, direct = node.get_clock().now().nanoseconds, now()
        assert 0 <= direct - ros < 50_000_000       # the same clock, read a moment apart
    finally:
        node.destroy_node()


def test_simulated_time_reads_the_node_clock(context):
    node = Node("clock_sim_time", context=context, parameter_overrides=[Parameter("use_sim_time", value=True)])
    try:
        now = ros_now_ns(node)
        assert now is not time.time_ns
        node.get_clock().set_ros_time_override(RosTime(seconds=12, nanoseconds=5, clock_type=ClockType.ROS_TIME))
        assert now() == 12_000_000_005             # what /clock set, not the wall clock
    finally:
        node.destroy_node()
