"""The share of CPU time the hypervisor took from this machine (``steal`` in /proc/stat).

On a virtual machine a stolen slice stalls whatever runs on that core, a real-time loop at
any priority included, and no setting inside the machine prevents it: the composed loop's
share answered within the period falls as the steal rises (docs/benchmarks.md, "Real time at
1 kHz"; docs/realtime.md, "Known limits"). The plants report it beside a late loop;
bench/realtime_loop.py prints it per row. On bare metal, and where /proc/stat is missing, there is none.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

PROC_STAT = Path("/proc/stat")
STEAL = 7
"""Index of ``steal`` in the aggregate ``cpu`` line (user, nice, system, idle, iowait, irq, softirq, steal, ...)."""


def cpu_times(read: Callable[[], str] = PROC_STAT.read_text) -> list[int] | None:
    """The aggregate ``cpu`` line of /proc/stat in ticks; None where there is no such line (not Linux)."""
    try:
        first = read().splitlines()[0].split()
    except (OSError, IndexError):
        return None
    if len(first) <= STEAL + 1 or first[0] != "cpu":
        return None
    return [int(x) for x in first[1:]]


def steal_share(before: list[int], after: list[int]) -> float:
    """Stolen ticks over all ticks between two ``cpu_times`` readings (0 when no time passed)."""
    delta = [b - a for a, b in zip(before[:STEAL + 1], after[:STEAL + 1], strict=True)]   # guest time is in user
    total = sum(delta)
    return delta[STEAL] / total if total > 0 else 0.0


class StealMeter:
    """The steal share since the last reading (for a node's report: since its last report)."""

    def __init__(self, read: Callable[[], list[int] | None] = cpu_times) -> None:
        self._read = read
        self._last = read()

    def share(self) -> float | None:
        """Stolen share of the CPU since the previous call (or since the meter was made); None if unknown."""
        now = self._read()
        last, self._last = self._last, now
        if now is None or last is None:
            return None
        return steal_share(last, now)

    def report(self, values: dict[str, object]) -> float | None:
        """``share``, rounded as reported, put in a node's report ``values`` as ``REPORT_KEY`` (absent if unknown)
        and returned, so that the warning's ``steal_note`` judges the figure the report shows."""
        if (share := self.share()) is None:
            return None
        values[REPORT_KEY] = share = round(share, 4)
        return share


REPORT_KEY = "cpu_steal_share"
"""The plants' /diagnostics key for the steal share since their last report."""


NOTICEABLE_STEAL = 0.001
"""From this share on (0.1 %), a late loop's warning names the steal as a cause."""


def steal_note(share: float | None) -> str:
    """The clause a late-loop warning ends with when the hypervisor took ``share`` of the CPU meanwhile ('' if not)."""
    if share is None or share < NOTICEABLE_STEAL:
        return ""
    return f"; the hypervisor took {100 * share:.1f} % of this machine's CPU since the last report (steal)"
