"""A node's subscription to /rig/outputs_applied (``hb_core.applied_output`` is the pure part)."""

from __future__ import annotations

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Bool

from hb_common import qos, topics
from hb_common.timer_callback import timer_callback
from hb_core.applied_output import AppliedOutput

REPORTERS_CHECK_PERIOD = 0.25
"""Wall time between looks at how many publishers /rig/outputs_applied has (s)."""


def subscribe_applied_output(node: Node) -> AppliedOutput:
    """An ``AppliedOutput`` kept up to date by ``node``: every report, and the topic's publisher count."""
    outputs = AppliedOutput()
    subscription = node.create_subscription(Bool, topics.OUTPUTS_APPLIED, lambda m: outputs.report(m.data),
                                            qos.LATCHED)

    def count_reporters() -> None:
        outputs.reporters = subscription.get_publisher_count()
    count_reporters()
    node.create_timer(REPORTERS_CHECK_PERIOD, timer_callback(count_reporters),
                      clock=Clock(clock_type=ClockType.STEADY_TIME))
    return outputs
