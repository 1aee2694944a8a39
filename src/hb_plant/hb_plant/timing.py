"""Timing bookkeeping of the plant loop (no ROS import).

``LockstepGate`` decides whether a voltage message is the one step k waits for.
``CycleTimer`` keeps absolute deadlines for the real-time loop and the per-cycle
latency from a state publish to the voltage for that state reaching the plant.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from hb_model.errors import require_range


class LockstepGate:
    """Step k may advance only on the voltage stamped t_k = t_0 + k T (integer ns)."""

    def __init__(self, period_ns: int, start_ns: int = 0) -> None:
        self.period_ns = period_ns
        self.start_ns = start_ns
        self.step = 0

    @property
    def stamp_ns(self) -> int:
        """t_k (ns)."""
        return self.start_ns + self.step * self.period_ns

    def accepts(self, stamp_ns: int) -> bool:
        return stamp_ns == self.stamp_ns

    def advance(self) -> None:
        self.step += 1


@dataclass
class CycleTimer:
    """Absolute-deadline loop timing on the steady clock (``time.monotonic_ns``).

    Args:
        period_ns: T (ns).
    """

    period_ns: int
    next_deadline_ns: int = 0
    cycles: int = 0
    missed_deadlines: int = 0
    _published_ns: dict[int, int] = field(default_factory=dict)
    latencies_ns: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        require_range("period_ns", self.period_ns, 1.0, np.inf, high_open=True)

    def start(self) -> None:
        self.next_deadline_ns = time.monotonic_ns() + self.period_ns

    def wait_for_deadline(self) -> None:
        """Sleep until the next absolute deadline, then move it one period on.

        A cycle that starts after its deadline has passed by a whole period is a
        missed deadline; the schedule then skips ahead instead of bursting to catch up.
        """
        now = time.monotonic_ns()
        if now < self.next_deadline_ns:
            time.sleep((self.next_deadline_ns - now) / 1e9)
        elif now - self.next_deadline_ns >= self.period_ns:
            skipped = (now - self.next_deadline_ns) // self.period_ns
            self.missed_deadlines += int(skipped)
            self.next_deadline_ns += int(skipped) * self.period_ns
        self.next_deadline_ns += self.period_ns
        self.cycles += 1

    def published(self, stamp_ns: int) -> None:
        """Note the steady time at which the state stamped ``stamp_ns`` went out."""
        self._published_ns[stamp_ns] = time.monotonic_ns()
        if len(self._published_ns) > 1000:
            self._published_ns.pop(next(iter(self._published_ns)))

    def answered(self, stamp_ns: int) -> int | None:
        """Record the latency of the voltage answering ``stamp_ns``; None if unknown."""
        sent = self._published_ns.pop(stamp_ns, None)
        if sent is None:
            return None
        latency = time.monotonic_ns() - sent
        self.latencies_ns.append(latency)
        return latency

    def summary(self) -> dict[str, float]:
        """Latency p50/p99/max (us) and the share of cycles answered within one period."""
        if not self.latencies_ns:
            return {"cycles": self.cycles, "missed_deadlines": self.missed_deadlines}
        lat = np.asarray(self.latencies_ns, dtype=float) / 1e3
        return {"cycles": self.cycles, "missed_deadlines": self.missed_deadlines,
                "answered": int(lat.size),
                "latency_p50_us": float(np.percentile(lat, 50)), "latency_p99_us": float(np.percentile(lat, 99)),
                "latency_max_us": float(lat.max()),
                "on_time_share": float(np.count_nonzero(lat <= self.period_ns / 1e3) / max(self.cycles, 1))}
