"""Latency statistics in bounded memory (no ROS import)."""

from __future__ import annotations

from array import array

import numpy as np
from hb_model.errors import require_range
from numpy.typing import NDArray


class LatencyStats:
    """Latency figures of a loop in bounded memory: the whole run and the last second.

    The whole run goes into a histogram of fixed bins (``bin_ns`` wide up to
    ``range_ns``, one overflow bin), so its percentiles cost the same after a minute as
    after a day; the last ``window`` answers (one second at 1 kHz by default) are kept in
    a ring buffer for the worst latency over the last second. Nothing grows per cycle.

    The bins are also counted in blocks of ``BLOCK`` (``add`` counts both), so a percentile
    sums the 41 block counts and one block, not all 40,001 bins: percentiles are taken twice
    per diagnostics report with the loop's timer lock held, and a sum over every bin holds the
    loop up long enough to make a cycle late (docs/realtime.md, "What the executor thread may
    cost the loop").

    Args:
        period_ns: T (ns): an answer later than T is late.
        window: ring buffer length (answers).
        bin_ns: histogram resolution (ns).
        range_ns: histogram range (ns); later answers count in the overflow bin (and in ``max_ns``).
    """

    BLOCK = 1000
    """bins per block of ``_block_counts``"""

    def __init__(self, period_ns: int, window: int = 1000, bin_ns: int = 5_000, range_ns: int = 200_000_000) -> None:
        require_range("period_ns", period_ns, 1.0, np.inf, high_open=True)
        self.period_ns = period_ns
        self.bin_ns = bin_ns
        # add() writes through array('q') stores, whose item access costs a fraction of a numpy scalar
        # write (it runs for every sample, on the loop's path); the numpy arrays are views of the same memory,
        # for the percentiles and the window
        bins = range_ns // bin_ns + 1
        self._hist_store, self._hist = _counts(bins)
        self._block_store, self._block_counts = _counts(-(-bins // self.BLOCK))
        self._at_store, self._ring_at = _counts(window)
        self._latency_store, self._ring_latency = _counts(window)
        self._bins = bins
        self._window = window
        self._ring_next = 0
        self._ring_filled = 0
        self.count = 0
        self.late = 0
        self.max_ns = 0

    def add(self, latency_ns: int, at_ns: int) -> None:
        """One answer of ``latency_ns`` that arrived at steady time ``at_ns``."""
        self.count += 1
        if latency_ns > self.period_ns:
            self.late += 1
        if latency_ns > self.max_ns:
            self.max_ns = latency_ns
        b = min(max(latency_ns, 0) // self.bin_ns, self._bins - 1)
        self._hist_store[b] += 1
        self._block_store[b // self.BLOCK] += 1
        i = self._ring_next
        self._at_store[i] = at_ns
        self._latency_store[i] = latency_ns
        self._ring_next = (i + 1) % self._window
        if self._ring_filled < self._window:
            self._ring_filled += 1

    def percentile_ns(self, q: float) -> float:
        """Upper edge of the histogram bin holding the ``q``-th percentile of the whole run (ns)."""
        if not self.count:
            return float("nan")
        target = np.ceil(q / 100.0 * self.count)
        blocks = np.cumsum(self._block_counts)
        j = min(int(np.searchsorted(blocks, target)), blocks.size - 1)     # the block holding it
        before = int(blocks[j - 1]) if j else 0
        block = self._hist[j * self.BLOCK:(j + 1) * self.BLOCK]
        k = j * self.BLOCK + int(np.searchsorted(np.cumsum(block), target - before))
        if k >= self._hist.size - 1:        # the overflow bin: all that is known is the max
            return float(self.max_ns)
        return float(min((k + 1) * self.bin_ns, self.max_ns))

    def _recent_ns(self, now_ns: int, span_ns: int) -> np.ndarray:
        """Latencies of the answers that arrived within ``span_ns`` before ``now_ns`` (from the ring buffer)."""
        n = self._ring_filled
        return self._ring_latency[:n][self._ring_at[:n] >= now_ns - span_ns]

    def worst_recent_ns(self, now_ns: int, span_ns: int = 1_000_000_000) -> int:
        """Worst latency of the answers that arrived within ``span_ns`` before ``now_ns`` (0: none)."""
        recent = self._recent_ns(now_ns, span_ns)
        return int(recent.max()) if recent.size else 0

    def recent(self, now_ns: int, span_ns: int = 1_000_000_000) -> tuple[int, int]:
        """(answers, of them within the period) that arrived within ``span_ns`` before ``now_ns``."""
        recent = self._recent_ns(now_ns, span_ns)
        return int(recent.size), int(np.count_nonzero(recent <= self.period_ns))

    def summary(self, cycles: int, now_ns: int) -> dict[str, float]:
        """p50/p99/max (us), late answers, worst of the last second (us), share of ``cycles`` answered in time."""
        if not self.count:
            return {}
        return {"answered": self.count, "late_answers": self.late,
                "latency_p50_us": self.percentile_ns(50) / 1e3, "latency_p99_us": self.percentile_ns(99) / 1e3,
                "latency_max_us": self.max_ns / 1e3,
                "latency_worst_last_second_us": self.worst_recent_ns(now_ns) / 1e3,
                "on_time_share": (self.count - self.late) / max(cycles, 1)}


LATE_LOOP_SHARE = 0.9
"""Below this share of the last second's samples answered within the period, a plant reports the loop late
(WARN). The designs are checked for 0 to 2 samples of delay (docs/robustness.md); a loop whose answers come several
periods late, or not at all, runs outside what they were checked for: it may hold a centred shaft while nothing
moves it and run away after the first disturbance (docs/faults.md, "What these runs do not show")."""


def late_loop_warning(stats: LatencyStats, samples: int, now_ns: int) -> str | None:
    """A warning if fewer than ``LATE_LOOP_SHARE`` of ``samples`` (the samples of the last second) were answered
    within the period, by ``stats``' answers of the last second; None if the loop keeps up (or has no samples)."""
    if samples <= 0:
        return None
    _, on_time = stats.recent(now_ns)
    share = min(on_time / samples, 1.0)
    if share >= LATE_LOOP_SHARE:
        return None
    worst_ms = stats.worst_recent_ns(now_ns) / 1e6
    return (f"loop late: {100 * share:.0f} % of the last second's {samples} samples answered within the period "
            f"(worst {worst_ms:.1f} ms); the designs are checked for 0 to 2 samples of delay")


def _counts(n: int) -> tuple[array[int], NDArray[np.int64]]:
    """n zeros as an ``array('q')`` and a numpy view of the same memory."""
    store = array("q", bytes(8 * n))
    return store, np.frombuffer(store, dtype=np.int64)
