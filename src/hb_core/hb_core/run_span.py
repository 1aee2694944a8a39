"""A run's span on the steady clock, as the node that drives the run reports it (no ROS import)."""

from __future__ import annotations

import time


class RunSpan:
    """From the run's start to its end (each noted once), on ``time.monotonic_ns``.

    The node driving a run (simulated plant, emulated target, bag replay) reports it on /diagnostics once the
    run is over, and the runner takes its wall time from there: timed where the run happens, no reader of a
    loop topic is needed."""

    KEY = "run_wall_time_s"
    """The /diagnostics key of the run's wall time (s), present once the run is over."""

    def __init__(self) -> None:
        self.started_ns = 0
        self.ended_ns = 0

    def start(self) -> None:
        if not self.started_ns:
            self.started_ns = time.monotonic_ns()

    def end(self) -> None:
        if not self.ended_ns:
            self.ended_ns = time.monotonic_ns()

    @property
    def ended(self) -> bool:
        return bool(self.ended_ns)

    def values(self) -> dict[str, str]:
        """The /diagnostics value: the wall time once the run is over, nothing before."""
        return {self.KEY: f"{(self.ended_ns - self.started_ns) / 1e9:.6f}"} if self.ended_ns else {}
