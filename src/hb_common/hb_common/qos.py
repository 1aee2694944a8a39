"""QoS profiles of the rig's topics.

Rig data is reliable with a deep history: in lockstep nothing may be lost, and the
bag recorder, which is off the control path, may lag the loop by up to a second at
1 kHz without losing a message. In lockstep the control path reads every message in
order (the loop is gated by them); in real time it reads the newest only (QoS per role:
``control_input``).
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

RIG_DATA_DEPTH = 1000

RIG_DATA = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RIG_DATA_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""Every rig topic (state, pressures, load, commands) and /clock: every publisher, the recorder, and the
control path's subscriptions in lockstep."""

CONTROL_INPUT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""The control path's subscriptions in real time (controller: state, load; valve driver: commands;
plant: voltages): the newest sample, never a backlog (a late cycle must not delay the next ones).

Not in lockstep. A keep-last-1 reader is one slot shared by every writer of the topic: a second
writer (a test injecting messages, a monitor, the valve driver's own watchdog on the voltage topic)
replaces the unread sample of step k, or, older by its source timestamp, is replaced by it. In
lockstep exactly one message per step is in flight and nothing else moves the loop on, so a step
whose message is replaced is lost, and the plant waits ``lockstep_retry_period`` (0.5 s) to send it
again: with depth 1, a run that a second writer disturbs stands still for much of its time
(docs/realtime.md, "Why the first depth-1 attempt stalled the plant loop"). In real time the same
replacement costs one sample, which the next period brings anyway."""


def control_input(lockstep: bool) -> QoSProfile:
    """QoS of a control-path subscription: every message in lockstep, the newest in real time."""
    return RIG_DATA if lockstep else CONTROL_INPUT

DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""State that a late subscriber must still get: /rig/outputs_applied."""
