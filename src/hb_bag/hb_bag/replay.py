"""Replaying a bag: its messages grouped into the steps of the run that recorded them (no ROS import).

Every rig message carries the stamp t_k of its step (``/clock`` carries t_k as its
value), so a recorded run splits into steps: all messages of one stamp, in the order
they were recorded (the plant's order: clock, load, pressures, state). The replay node
publishes the raw (CDR) messages unchanged, either step by step in lockstep (the next
step once the graph has answered this one) or at their recorded receive times scaled
by a rate factor.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from rosbags.rosbag2 import Reader
from rosbags.typesys.store import Typestore

from hb_bag.bag import BagError, rig_typestore

CLOCK_TYPE = "rosgraph_msgs/msg/Clock"


@dataclass
class ReplayStep:
    """One step: its stamp, the receive time of its first message, and its messages in order."""

    stamp_ns: int
    log_time_ns: int
    messages: list[tuple[str, bytes]] = field(default_factory=list)
    """(topic, CDR)"""


@dataclass
class Recording:
    steps: list[ReplayStep]
    msgtypes: dict[str, str]
    """topic -> 'pkg/msg/Name' of the replayed topics"""

    def count(self, topic: str) -> int:
        return sum(1 for s in self.steps for t, _ in s.messages if t == topic)


def _stamp_ns(msg: object, msgtype: str) -> int:
    stamp = msg.clock if msgtype == CLOCK_TYPE else msg.header.stamp  # type: ignore[attr-defined]
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def load_recording(bag: Path | str, topics: Sequence[str], typestore: Typestore | None = None) -> Recording:
    """The messages of ``topics`` (resolved names) in ``bag``, grouped into steps by stamp.

    A stamp seen again after later ones (a resent lockstep step) is not replayed twice.

    Raises:
        BagError: the bag cannot be read, or lacks one of ``topics``.
    """
    store = typestore or rig_typestore()
    steps: dict[int, ReplayStep] = {}
    seen: set[tuple[str, int]] = set()
    try:
        with Reader(bag) as reader:
            present = {c.topic: c.msgtype for c in reader.connections}
            missing = [t for t in topics if t not in present]
            if missing:
                raise BagError(f"{bag}: no topic {missing} to replay (the bag has {sorted(present)})")
            conns = [c for c in reader.connections if c.topic in topics]
            for conn, log_time, raw in reader.messages(connections=conns):
                stamp = _stamp_ns(store.deserialize_cdr(raw, conn.msgtype), conn.msgtype)
                if (conn.topic, stamp) in seen:
                    continue
                seen.add((conn.topic, stamp))
                step = steps.setdefault(stamp, ReplayStep(stamp, log_time))
                step.messages.append((conn.topic, bytes(raw)))
    except BagError:
        raise
    except Exception as err:  # rosbags raises several types; say which bag failed
        raise BagError(f"{bag}: cannot read bag: {err}") from err
    if not steps:
        raise BagError(f"{bag}: no message on {list(topics)}")
    return Recording([steps[k] for k in sorted(steps)], {t: present[t] for t in topics})
