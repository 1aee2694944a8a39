"""What a run of the rig graph gives: its result, or the reason it failed."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

class RunFailed(RuntimeError):
    """The experiment could not be completed; the message says which part failed and why."""


class ArmingRefused(RunFailed):
    """The hardware plant's loop-health gate refused arming: the loop was late (``refusal``, the gate's figures),
    which is the host's state at the time rather than the rig's."""

    def __init__(self, message: str, refusal: str) -> None:
        super().__init__(message)
        self.refusal = refusal


@dataclass
class RunResult:
    bag: Path | None
    counts: dict[str, int]
    steps: int
    wall_time: float
    """Seconds of the run by the plant's steady clock (``RunSpan``, ``run_wall_time_s``): from its first sample
    out to the answer to its last (lockstep), or to its last cycle (real time)."""
    plant_status: dict[str, str] = field(default_factory=dict)
    node_logs: dict[str, Path] = field(default_factory=dict)
