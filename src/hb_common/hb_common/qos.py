"""QoS profiles of the rig's topics.

Rig data is reliable. Publishers keep a deep history, so the bag recorder, which is
off the control path, may lag the loop by up to a second at 1 kHz without losing a
message (with depth 10 it lost about 0.3 % of an 8000-step run). The nodes on the
control path read with depth 1.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

RIG_DATA_DEPTH = 1000

RIG_DATA = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RIG_DATA_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""Publishers of every rig topic (state, pressures, load, commands) and /clock; the recorder."""

CONTROL_INPUT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""Subscriptions on the control path (controller, valve driver, plant's voltages).

Depth 1: a node that falls behind acts on the newest message, never works through a
backlog (in real time a backlog is pure latency). In lockstep only one message per
topic is in flight, so nothing is lost; should one be overwritten anyway (a stray
publisher), the plant resends the step after ``lockstep_retry_period``."""

DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
