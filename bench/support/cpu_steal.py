"""The share of CPU time the hypervisor took from this machine (``steal`` in /proc/stat) over a stretch.

On a virtual machine a stolen slice stalls whatever runs on that core, a real-time loop
included: no setting inside the machine prevents it. bench/realtime_loop.py prints it per row.
"""

from __future__ import annotations

from pathlib import Path


def cpu_times() -> list[int]:
    """The aggregate ``cpu`` line of /proc/stat: user, nice, system, idle, iowait, irq, softirq, steal, ... (ticks)."""
    return [int(x) for x in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]


def steal_share(before: list[int], after: list[int]) -> float:
    """Stolen ticks over all ticks between two ``cpu_times`` readings (0 when no time passed)."""
    delta = [b - a for a, b in zip(before, after, strict=True)]
    total = sum(delta[:8])      # guest time is already counted in user
    return delta[7] / total if total else 0.0
