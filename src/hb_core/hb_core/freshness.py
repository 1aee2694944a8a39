"""Real-time inputs: the newest sample or nothing (no ROS import).

In real time the control path reads with keep-last depth 1 (``qos.control_input``):
when a node falls behind, the reader holds only the newest sample, so the node never
works through a backlog. What depth 1 cannot say is whether even that sample is still
worth answering. ``InputFreshness`` decides it by the sample's stamp against the node's
clock: older than ``max_age_ns`` (``max_sample_age_periods``, 5 periods by default) it
is stale, dropped and counted, never answered late. The limit is not one period: with
depth 1 the sample taken is already the newest there is, and an answer one period late
still beats none (the target would hold an even older command); beyond a few periods
the default design runs away anyway and the answer is of no use. It also
counts the samples that never reached the node (stamp gaps: superseded in the reader
while the node was busy, or never sent) and keeps the age of what it takes.
"""

from __future__ import annotations

from typing import Callable

from hb_core.latency import LatencyStats


SILENCE_REPORT_NS = 250_000_000
"""An input stream that stopped for this long (after it had started) is reported as silent: with
diagnostics every 0.5 s, a dead publisher is on /diagnostics within 0.75 s."""


class InputFreshness:
    """Age check and gap count of one stamped input stream.

    Args:
        period_ns: the control period T (ns): one sample per period.
        max_age_ns: an input older than this when taken is stale.
        enabled: False (lockstep, simulated time): every input is fresh; nothing is counted.
    """

    def __init__(self, period_ns: int, max_age_ns: int, enabled: bool = True) -> None:
        self.period_ns = period_ns
        self.max_age_ns = max_age_ns
        self.enabled = enabled
        self.stale = 0
        """inputs dropped because they were older than ``max_age_ns``"""
        self.skipped = 0
        """samples between two taken ones that this node never saw"""
        self.age = LatencyStats(period_ns)
        self._last_stamp_ns: int | None = None

    def fresh(self, stamp_ns: int, clock_ns: Callable[[], int]) -> bool:
        """Whether the input stamped ``stamp_ns``, taken now, is to be answered. ``clock_ns`` is the node's
        clock, read only when the check is on (in lockstep a read builds a rclpy Time, for nothing)."""
        if not self.enabled:
            return True
        now_ns = clock_ns()
        last = self._last_stamp_ns
        if last is not None and stamp_ns > last:
            self.skipped += max(0, round((stamp_ns - last) / self.period_ns) - 1)
        if last is None or stamp_ns > last:
            self._last_stamp_ns = stamp_ns
        age = now_ns - stamp_ns
        self.age.add(age, now_ns)
        if age > self.max_age_ns:
            self.stale += 1
            return False
        return True

    def silence_ns(self, now_ns: int) -> int | None:
        """How long the newest input is old when that is past ``SILENCE_REPORT_NS`` (the stream stopped),
        else None. None too before the first input and in lockstep (simulated time waits for the input)."""
        if not self.enabled or self._last_stamp_ns is None:
            return None
        silent = now_ns - self._last_stamp_ns
        return silent if silent > SILENCE_REPORT_NS else None

    def out_of_order(self) -> bool:
        """An input older than one already answered arrived (another writer, a resend): in real time it is
        stale, counted here (True); in lockstep the node counts it itself (False)."""
        if self.enabled:
            self.stale += 1
        return self.enabled

    def values(self, prefix: str, now_ns: int) -> dict[str, object]:
        """Key-values for /diagnostics."""
        if not self.enabled:
            return {}
        return {f"{prefix}_stale_dropped": self.stale, f"{prefix}_skipped": self.skipped,
                f"{prefix}_age_worst_last_second_us": self.age.worst_recent_ns(now_ns) / 1e3}
