"""Where a hop of the control path spends its time: events stamped on one clock, and the stage table of them.

A traced process (``hb_common.hop_trace``, ``HB_HOP_TRACE``) stamps, on the system-wide
``CLOCK_MONOTONIC``, five events of each message it takes or sends on a traced topic, keyed by the
sample the message belongs to (its header stamp) and the topic:

- ``ARRIVED``: the subscription's callback entered with the serialised message (the executor woke and
  took it);
- ``DESERIALISED``: the message object built from it;
- ``PUBLISH_CALLED``: a publish of the next topic called (the node's checks and law in between);
- ``SERIALISED``: that message serialised;
- ``SENT``: the publish returned (the middleware has it).

``stage_table`` joins the events of every process by (sample, topic): for each hop, the time from the
upstream send to the arrival (transport, wake-up and take), deserialising, the node's own work up to its
next publish, serialising and sending. In a composed process a linked hand-over has no
serialising: its publish called and the callback's arrival are stamped (``hardware_stage_table``, the
hardware path, adds the I/O link's datagrams). No ROS import: the events are plain integers.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

ARRIVED, DESERIALISED, PUBLISH_CALLED, SERIALISED, SENT, READ = range(6)
EVENT_NAMES = ("arrived", "deserialised", "publish called", "serialised", "sent", "read")
LINK = "link"
"""The hardware path's I/O link as a pseudo-topic: ARRIVED (the measurement datagram in the kernel), READ (the
I/O thread has it), DESERIALISED (decoded and checked), SENT (the valve command datagram's ``sendto`` returned),
keyed by the stamp the sample is published with."""


class EventLog:
    """A bounded, preallocated log of (sample stamp, topic index, event, time) rows: nothing grows per message.

    Past ``capacity`` rows the newest are not kept (``overflowed`` counts them)."""

    def __init__(self, capacity: int = 400_000) -> None:
        self.rows = np.zeros((capacity, 4), dtype=np.int64)
        self.size = 0
        self.overflowed = 0
        self.topics: list[str] = []

    def topic_index(self, topic: str) -> int:
        if topic not in self.topics:
            self.topics.append(topic)
        return self.topics.index(topic)

    def add(self, stamp_ns: int, topic: int, event: int, t_ns: int) -> None:
        if self.size >= len(self.rows):
            self.overflowed += 1
            return
        self.rows[self.size] = (stamp_ns, topic, event, t_ns)
        self.size += 1

    def events(self) -> NDArray[np.int64]:
        return self.rows[:self.size]

    def save(self, path: Path) -> None:
        np.savez(path, rows=self.events(), topics=np.array(self.topics, dtype=str),
                 overflowed=np.int64(self.overflowed))

    @classmethod
    def load(cls, path: Path) -> EventLog:
        with np.load(path) as f:
            log = cls(capacity=0)
            log.rows, log.size = f["rows"], len(f["rows"])
            log.topics, log.overflowed = [str(t) for t in f["topics"]], int(f["overflowed"])
        return log


def load_logs(folder: Path) -> list[EventLog]:
    """Every process's log a traced run left in ``folder`` (``<label>-<pid>.npz``)."""
    return [EventLog.load(p) for p in sorted(folder.glob("*.npz"))]


@dataclass
class Stage:
    name: str
    durations_ns: NDArray[np.int64]

    def percentile_us(self, q: float) -> float:
        return float(np.percentile(self.durations_ns, q) / 1e3) if self.durations_ns.size else float("nan")


def _times(logs: Sequence[EventLog], topic: str, event: int) -> dict[int, int]:
    """sample stamp -> the time of ``event`` on ``topic``, over every process's log (the first of each)."""
    out: dict[int, int] = {}
    for log in logs:
        if topic not in log.topics:
            continue
        rows = log.events()
        rows = rows[(rows[:, 1] == log.topics.index(topic)) & (rows[:, 2] == event)]
        for stamp, t in zip(rows[:, 0].tolist(), rows[:, 3].tolist(), strict=True):
            out.setdefault(stamp, t)
    return out


def _event_times(logs: Sequence[EventLog]) -> Callable[[str, int], dict[int, int]]:
    """``_times`` of ``logs`` by (topic, event), each computed once: a table asks for most of them twice."""
    return functools.cache(lambda topic, event: _times(logs, topic, event))


def _between(start: dict[int, int], end: dict[int, int]) -> NDArray[np.int64]:
    common = start.keys() & end.keys()
    return np.array([end[k] - start[k] for k in sorted(common)], dtype=np.int64)


def stage_table(logs: Sequence[EventLog], chain: Sequence[tuple[str, str]]) -> list[Stage]:
    """The stages of ``chain``: (node label, the topic it publishes), in the order the sample goes round; the
    first entry's node starts the cycle (its publish of the first topic), each next one takes the previous
    topic and publishes its own.

    Returns, per hop into node N (topic in -> topic out): "-> N (transport, wake-up, take)", "N: deserialise",
    "N: its work", "N: serialise", "N: send"; the first node's serialise and send; and "the chain" from the
    first publish called to the last node's arrival of the last topic (the last entry's topic goes back to
    the first node, whose arrival and deserialise end the table).
    """
    stages: list[Stage] = []
    first_node, first_topic = chain[0]
    ev = _event_times(logs)

    stages.append(Stage(f"{first_node}: serialise", _between(ev(first_topic, PUBLISH_CALLED),
                                                              ev(first_topic, SERIALISED))))
    stages.append(Stage(f"{first_node}: send", _between(ev(first_topic, SERIALISED), ev(first_topic, SENT))))
    hops: list[tuple[str, str, str | None]] = [(chain[i][0], chain[i - 1][1], chain[i][1])
                                               for i in range(1, len(chain))]
    hops.append((first_node, chain[-1][1], None))
    for node, topic_in, topic_out in hops:
        stages.append(Stage(f"-> {node} (transport, wake-up, take)", _between(ev(topic_in, SENT),
                                                                               ev(topic_in, ARRIVED))))
        stages.append(Stage(f"{node}: deserialise", _between(ev(topic_in, ARRIVED), ev(topic_in, DESERIALISED))))
        if topic_out is None:
            break
        stages.append(Stage(f"{node}: its work", _between(ev(topic_in, DESERIALISED), ev(topic_out, PUBLISH_CALLED))))
        stages.append(Stage(f"{node}: serialise", _between(ev(topic_out, PUBLISH_CALLED), ev(topic_out, SERIALISED))))
        stages.append(Stage(f"{node}: send", _between(ev(topic_out, SERIALISED), ev(topic_out, SENT))))
    stages.append(Stage("the chain (first publish called -> the answer deserialised)",
                        _between(ev(first_topic, PUBLISH_CALLED), ev(chain[-1][1], DESERIALISED))))
    return stages


def hardware_stage_table(logs: Sequence[EventLog], plant: str, chain: Sequence[tuple[str, str]]) -> list[Stage]:
    """The hardware path composed: from the measurement datagram in the kernel to the valve command sent.

    ``chain``: (node label, the topic it publishes) from the hardware plant (its state) on, each next node
    taking the previous topic in process; the last topic goes back to ``plant``, which sends the command.
    """
    ev = _event_times(logs)
    first_topic = chain[0][1]
    stages = [Stage("datagram in the kernel -> read by the I/O thread", _between(ev(LINK, ARRIVED), ev(LINK, READ))),
              Stage("read -> decoded and checked", _between(ev(LINK, READ), ev(LINK, DESERIALISED))),
              Stage(f"decoded -> {plant} publishes the state (load, pressures, state built)",
                    _between(ev(LINK, DESERIALISED), ev(first_topic, PUBLISH_CALLED)))]
    for i in range(1, len(chain)):
        node, topic_in, topic_out = chain[i][0], chain[i - 1][1], chain[i][1]
        stages.append(Stage(f"-> {node} (handed over in process)", _between(ev(topic_in, PUBLISH_CALLED),
                                                                             ev(topic_in, ARRIVED))))
        stages.append(Stage(f"{node}: its work", _between(ev(topic_in, ARRIVED), ev(topic_out, PUBLISH_CALLED))))
    last = chain[-1][1]
    stages.append(Stage(f"-> {plant} (handed over in process)", _between(ev(last, PUBLISH_CALLED), ev(last, ARRIVED))))
    stages.append(Stage(f"{plant}: the command datagram built and sent", _between(ev(last, ARRIVED), ev(LINK, SENT))))
    stages.append(Stage("the host (datagram in the kernel -> command sent)", _between(ev(LINK, ARRIVED),
                                                                                       ev(LINK, SENT))))
    return stages


def format_table(stages: Sequence[Stage], columns: Sequence[tuple[str, Sequence[Stage]]] = ()) -> str:
    """A markdown table of p50/p99 (us) per stage; ``columns`` adds other runs' stages by row position."""
    head = "| stage | p50 (us) | p99 (us) | samples |" + "".join(f" {c} p50 | {c} p99 |" for c, _ in columns)
    lines = [head, "|---" * (4 + 2 * len(columns)) + "|"]
    for i, s in enumerate(stages):
        extra = ""
        for _, other in columns:
            o = other[i] if i < len(other) else None
            extra += (f" {o.percentile_us(50):.0f} | {o.percentile_us(99):.0f} |" if o is not None
                      and o.durations_ns.size else " - | - |")
        lines.append(f"| {s.name} | {s.percentile_us(50):.0f} | {s.percentile_us(99):.0f} | "
                     f"{s.durations_ns.size} |{extra}")
    return "\n".join(lines)
