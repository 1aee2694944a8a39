"""QoS profiles of the rig's topics.

Rig data is reliable with a deep history: in lockstep nothing may be lost, and the
bag recorder, which is off the control path, may lag the loop by up to a second at
1 kHz without losing a message. Controllers read messages in order; they never
see a burst deeper than a few messages, because the loop is gated by them.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

RIG_DATA_DEPTH = 1000

RIG_DATA = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RIG_DATA_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""Every rig topic (state, pressures, load, commands) and /clock."""

DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""State that a late subscriber must still get: /rig/outputs_applied."""
