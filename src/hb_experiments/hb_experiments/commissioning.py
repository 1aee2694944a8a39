"""Commissioning as stages that each check their own result (no ROS import).

A commissioning run is a folder holding ``commissioning.json``: the stages done, in order, each with
its verdict, figures and files. ``run_stages`` runs the stages not passed yet, saves the record after
each one, stops at the first that fails (the rig left at safe voltages by ``make_safe``) and on Ctrl-C
(safe voltages, the interrupted stage recorded). Run again on the same folder, it resumes at the first
stage not passed. A stage whose plant tripped while it ran, or refused to arm (``PlantTripped``: a late host,
the target not applying the host's voltages) is run again, up to TRIP_RETRIES times; one more trip stops the
run. What each stage checks:
docs/commissioning.md.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

__all__ = ["RECORD_FILE", "STAGES", "TRIP_RETRIES", "CommissioningRecord", "Figure", "PlantTripped", "Stage",
           "StageOutcome", "Verdict", "run_stage", "run_stages"]

RECORD_FILE = "commissioning.json"

TRIP_RETRIES = 2
"""times a stage whose plant tripped or refused to arm is run again before that stops the run: a host late for a
while (another job on the machine, a virtual machine's host taking its CPU) costs the stage's rig time again; a
host late every time still stops it, with the fault"""


class PlantTripped(Exception):
    """The hardware plant tripped while a stage ran (its fault, e.g. the loop-health gate's "loop late"), or its
    loop-health gate refused to arm it (the loop late): safe voltages were out from then on, so the stage's record
    is not the one it asked for."""


class Verdict:
    """A stage's verdict: passed; failed its criterion; interrupted (Ctrl-C); error (it could not run)."""

    PASSED, FAILED, INTERRUPTED, ERROR = "passed", "failed", "interrupted", "error"


@dataclass(frozen=True)
class Stage:
    """One stage of commissioning: its key, what it does, and the rig time it takes (s), for progress."""

    key: str
    title: str
    rig_time: float


STAGES = (
    Stage("sensors", "Lift and check the sensors", 5.0),
    Stage("valves", "Identify the valves, one at a time", 4 * 20.0),
    Stage("arm_default", "Arm with the robust default", 3.0),
    Stage("film", "Identify the film in closed loop", 30.0),
    Stage("redesign", "Redesign on the identified plant", 0.0),
    Stage("switch", "Switch to the new design while armed", 3.0),
    Stage("acceptance", "The paper's step, both designs", 2 * 2.0),
)
"""The stages, in order (the report is written after every stage, not as one of them)."""


@dataclass(frozen=True)
class Figure:
    """One measured number: value and standard uncertainty in ``unit`` (SI), and the limit it was held to."""

    value: float
    unit: str
    uncertainty: float | None = None
    limit: str = ""
    """the criterion in words, e.g. "|offset| <= 50 um"; empty for a figure reported without one"""
    passed: bool | None = None
    """whether it met ``limit``; None without a limit"""


@dataclass
class StageOutcome:
    """What a stage did: its verdict and the reason, figures by name, and files (relative to the run folder)."""

    stage: str
    verdict: str
    reason: str = ""
    figures: dict[str, Figure] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    started: float = 0.0
    """wall time (s since the epoch) the stage started"""
    wall_time: float = 0.0
    """s the stage took"""

    @property
    def passed(self) -> bool:
        return self.verdict == Verdict.PASSED

    @classmethod
    def judged(cls, stage: str, figures: Mapping[str, Figure], files: Sequence[str] = ()) -> StageOutcome:
        """The outcome the figures give: passed when every figure with a limit met it, else failed naming them."""
        missed = [f"{name} {f.value:.4g} {f.unit} (needs {f.limit})" for name, f in figures.items()
                  if f.passed is False]
        return cls(stage, Verdict.FAILED if missed else Verdict.PASSED, "; ".join(missed), dict(figures), list(files))


@dataclass
class CommissioningRecord:
    """The stages done so far in one run folder, saved as ``commissioning.json`` after each stage."""

    folder: Path
    outcomes: list[StageOutcome] = field(default_factory=list)
    """one per stage run, in the order run; a stage run again after a failure or Ctrl-C appears again"""

    @classmethod
    def load(cls, folder: Path) -> CommissioningRecord:
        """The record of ``folder``; an empty one when it has none yet.

        Raises:
            ValueError: the file is not a commissioning record (names the file).
        """
        path = folder / RECORD_FILE
        if not path.exists():
            return cls(folder)
        try:
            data = json.loads(path.read_text())
            outcomes = [StageOutcome(**{**o, "figures": {k: Figure(**f) for k, f in o["figures"].items()}})
                        for o in data["outcomes"]]
        except (ValueError, KeyError, TypeError) as err:
            raise ValueError(f"{path}: not a commissioning record ({err})") from err
        return cls(folder, outcomes)

    def save(self) -> None:
        """Write the record atomically (a crash leaves the previous one, never half a file)."""
        path = self.folder / RECORD_FILE
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps({"outcomes": [asdict(o) for o in self.outcomes]}, indent=1))
        os.replace(tmp, path)

    def latest(self, stage: str) -> StageOutcome | None:
        """The last outcome of ``stage``; None if it never ran."""
        return next((o for o in reversed(self.outcomes) if o.stage == stage), None)

    def next_stage(self, stages: Sequence[Stage] = STAGES) -> Stage | None:
        """The first stage whose latest outcome is not a pass; None when every stage passed."""
        return next((s for s in stages if (o := self.latest(s.key)) is None or not o.passed), None)


StageRun = Callable[[CommissioningRecord], StageOutcome]
"""A stage's implementation: given the record so far (earlier stages' figures and files), its outcome."""


def run_stages(record: CommissioningRecord, runs: Mapping[str, StageRun], make_safe: Callable[[], None], *,
               stages: Sequence[Stage] = STAGES, progress: Callable[[str], None] = print,
               after_stage: Callable[[CommissioningRecord], None] | None = None,
               clock: Callable[[], float] = time.time) -> StageOutcome | None:
    """Run the stages from ``record.next_stage()`` on, each with ``runs[stage.key]``, until one does not pass.

    After every stage the record is saved and ``after_stage(record)`` runs (e.g. writes the report).
    A stage that fails or raises: ``make_safe()``, its outcome recorded, the run stops. Ctrl-C
    (KeyboardInterrupt) in a stage: ``make_safe()``, the stage recorded as interrupted, then the
    KeyboardInterrupt goes on to the caller. Progress lines name the stage and the rig time left.

    Returns:
        the outcome of the stage that stopped the run; None when every stage has passed.
    """
    start = record.next_stage(stages)
    todo = list(stages[stages.index(start):]) if start is not None else []
    for i, stage in enumerate(todo):
        left = sum(s.rig_time for s in todo[i:])
        progress(f"commission: stage {stages.index(stage) + 1}/{len(stages)} {stage.key}: {stage.title} "
                 f"(rig time left about {left:.0f} s)")
        began = clock()
        outcome, interrupted = run_stage(stage.key, runs[stage.key], record, make_safe, progress)
        outcome.started, outcome.wall_time = began, clock() - began
        if not outcome.passed:
            make_safe()
        record.outcomes.append(outcome)
        record.save()
        if after_stage is not None:
            after_stage(record)
        progress(f"commission: stage {stage.key} {outcome.verdict}" + (f": {outcome.reason}" if outcome.reason else ""))
        if interrupted:
            raise KeyboardInterrupt
        if not outcome.passed:
            return outcome
    return None


def run_stage(key: str, run: StageRun, record: CommissioningRecord, make_safe: Callable[[], None],
              progress: Callable[[str], None]) -> tuple[StageOutcome, bool]:
    """One stage as ``run_stages`` runs it: (its outcome, whether Ctrl-C interrupted it); a trip or a refused
    arming (``PlantTripped``) retried up to TRIP_RETRIES times, each one named in the outcome (``plant_trips``
    and its reason); any other exception an ERROR outcome."""
    trips: list[str] = []
    while True:
        try:
            outcome = run(record)
        except KeyboardInterrupt:
            return StageOutcome(key, Verdict.INTERRUPTED, "interrupted (Ctrl-C or SIGTERM)"), True
        except PlantTripped as trip:
            make_safe()
            trips.append(str(trip))
            if len(trips) <= TRIP_RETRIES:
                progress(f"commission: stage {key}: the plant tripped or refused to arm ({trip}); safe voltages; "
                         f"the stage once more")
                continue
            outcome = StageOutcome(key, Verdict.FAILED, f"the plant tripped or refused to arm in each of {len(trips)} "
                                   f"attempts; the last: {trip}")
        except Exception as err:        # any failure of a stage ends at safe voltages, named
            outcome = StageOutcome(key, Verdict.ERROR, f"{type(err).__name__}: {err}")
        break
    if trips:
        outcome.figures["plant_trips"] = Figure(float(len(trips)), "", None, f"<= {TRIP_RETRIES} (each retried)",
                                                len(trips) <= TRIP_RETRIES)
        if outcome.passed:
            retried = f"passed after the plant tripped or refused to arm: {trips[0]}"
            outcome.reason = "; ".join(filter(None, [outcome.reason, retried]))
    return outcome, False
