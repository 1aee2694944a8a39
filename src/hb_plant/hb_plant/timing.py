"""Timing bookkeeping of the plant loop (no ROS import).

``LockstepGate`` decides whether a voltage message is the one step k waits for.
``CycleTimer`` keeps absolute deadlines for the real-time loop and the per-cycle
latency from a state publish to the voltage for that state reaching the plant, in a
``LatencyStats`` of bounded size (histogram of the run, ring buffer of the last second).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from hb_core.latency import LatencyStats, late_loop_warning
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
    latency: LatencyStats = field(init=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    """Guards ``_published_ns``: ``published`` runs in the loop (or I/O) thread, ``answered`` in the executor's,
    ``summary`` in a timer's. Unguarded, dropping the oldest stamp while another thread pops one raises
    'dictionary changed size during iteration' in the loop thread, which ends the loop."""

    def __post_init__(self) -> None:
        require_range("period_ns", self.period_ns, 1.0, np.inf, high_open=True)
        self.latency = LatencyStats(self.period_ns)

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
        else:
            self._skip_missed(now)
        self._next_cycle()

    def tick(self) -> None:
        """A cycle paced from outside (an executor timer): count it, and the deadlines it missed."""
        now = time.monotonic_ns()
        if not self.cycles:
            self.next_deadline_ns = now
        else:
            self._skip_missed(now)
        self._next_cycle()

    def _skip_missed(self, now: int) -> None:
        """Count the whole periods ``now`` is past the deadline as missed, and skip the schedule past them."""
        if now - self.next_deadline_ns >= self.period_ns:
            skipped = (now - self.next_deadline_ns) // self.period_ns
            self.missed_deadlines += int(skipped)
            self.next_deadline_ns += int(skipped) * self.period_ns

    def _next_cycle(self) -> None:
        self.next_deadline_ns += self.period_ns
        self.cycles += 1

    def published(self, stamp_ns: int) -> None:
        """Note the steady time at which the state stamped ``stamp_ns`` went out (the last 1000 are kept)."""
        now = time.monotonic_ns()
        with self._lock:
            self._published_ns[stamp_ns] = now
            if len(self._published_ns) > 1000:
                self._published_ns.pop(next(iter(self._published_ns)))

    def answered(self, stamp_ns: int) -> int | None:
        """Record the latency of the voltage answering ``stamp_ns``; None if unknown."""
        with self._lock:
            sent = self._published_ns.pop(stamp_ns, None)
            if sent is None:
                return None
            now = time.monotonic_ns()
            latency = now - sent
            self.latency.add(latency, now)
        return latency

    def late_loop(self, samples: int | None = None) -> str | None:
        """``late_loop_warning`` for the last second: of ``samples`` (default: the cycles of the last second),
        too few answered within the period; None if the loop keeps up."""
        if samples is None:
            samples = min(self.cycles, 1_000_000_000 // self.period_ns)
        with self._lock:
            return late_loop_warning(self.latency, samples, time.monotonic_ns())

    def summary(self) -> dict[str, float]:
        """Cycles, missed deadlines and the latency figures (``LatencyStats.summary``)."""
        with self._lock:
            figures = self.latency.summary(self.cycles, time.monotonic_ns())
        return {"cycles": self.cycles, "missed_deadlines": self.missed_deadlines, **figures}
