"""Decisions of the bag recorder that need no ROS (no ROS import).

How to subscribe to a topic given what its publishers offer, and how to say what was
written. The node (``recorder_node``) applies them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence


@dataclass(frozen=True)
class OfferedQos:
    """What one publisher offers: reliable or best effort, transient-local or volatile."""

    reliable: bool
    transient_local: bool


def matching_qos(offered: Sequence[OfferedQos]) -> OfferedQos:
    """The subscription QoS that matches every publisher and loses nothing it can keep.

    As ``ros2 bag record`` does: reliable only if every publisher is reliable (a reliable
    reader does not match a best-effort writer), transient-local only if every publisher
    is (so late-joining history is fetched where it exists, and nobody is refused).

    Raises:
        ValueError: no publisher given.
    """
    if not offered:
        raise ValueError("matching_qos: no publisher offers to match")
    return OfferedQos(reliable=all(o.reliable for o in offered),
                      transient_local=all(o.transient_local for o in offered))


def count_summary(counts: Mapping[str, int]) -> str:
    """'N messages: /a 10, /b 3' (topics sorted)."""
    total = sum(counts.values())
    return f"{total} messages: " + ", ".join(f"{t} {n}" for t, n in sorted(counts.items()))
