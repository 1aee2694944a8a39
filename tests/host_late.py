"""For the real-time end-to-end tests: was this host too late to hold a 1 kHz loop, by a measure of its own?

On a virtual machine the hypervisor takes slices of the CPU (``steal`` in /proc/stat); a stolen slice stalls
whatever runs on that core, at any priority, and the loop-health gate then refuses to arm or trips the plant,
as it must (docs/hardware.md, "Loop health"). A test whose subject is what comes after arming cannot show it
then. ``HostWatch`` measures the steal over a test, independently of the project's code; ``skip_if_host_late``
skips the test, reported as skipped with the figures and never as passed, only when the run's own output says
the gate refused or tripped on the loop's lateness and the steal was above ``HOST_LATE_STEAL``. Any other
failure, on any host, fails the test.
"""

from __future__ import annotations

import pytest
from hb_core.cpu_steal import cpu_times, steal_share
from hb_plant.loop_health import LATE

HOST_LATE_STEAL = 0.01
"""steal share of the CPU over a test above which the host counts as late for the loop: the commissioning tests
passed at 0.1 % and failed on loop lateness at 2.4 to 4.5 % (docs/realtime.md, "Known limits")"""

TRIP = "loop late: "
"""how the hardware plant's fault begins when its gate trips (``LoopHealth.excess``)"""

FAILED = "FAILED at stage"
"""how ``commission`` says which stage stopped the run, and why"""


class HostWatch:
    """The steal share of this machine's CPU since it was made."""

    def __init__(self) -> None:
        self.start = cpu_times()

    def steal(self) -> float:
        now = cpu_times()
        return steal_share(self.start, now) if self.start is not None and now is not None else 0.0


def skip_if_host_late(output: str, watch: HostWatch) -> None:
    """Skip the test when ``output`` (the run's own words: its last "FAILED at stage" line if it has one, a stage's
    reason) says the gate refused or tripped on a late loop and the steal over the test was above
    HOST_LATE_STEAL; else return (the test's assertions decide)."""
    failed = [s for s in output.splitlines() if FAILED in s]
    said = failed[-1] if failed else output
    if LATE not in said and TRIP not in said:
        return
    steal = watch.steal()
    if steal <= HOST_LATE_STEAL:
        return
    line = next((s for s in said.splitlines() if LATE in s or TRIP in s), "")
    pytest.skip(f"this host was late for the loop: the hypervisor took {steal:.1%} of its CPU over the test "
                f"(above {HOST_LATE_STEAL:.0%}), and the loop-health gate refused or tripped, as it must: "
                f"{line.strip()[:400]}")
