"""The end of a run: the driver's completion, every message in the bag, the final reports, the result."""

from __future__ import annotations

from typing import TYPE_CHECKING

from hb_bag.recorder_node import BagRecorder
from hb_common import topics
from hb_core.run_span import RunSpan

from hb_experiments.run_result import RunResult

if TYPE_CHECKING:
    from hb_experiments.graph_run import RigGraph


def wait_complete(self: RigGraph, steps: int) -> RunResult:
    """Wait until the plant has done ``steps`` steps and (lockstep) every message of them is in."""
    expected = [t for t in self.record_topics or topics.RIG_TOPICS + (topics.CLOCK,) if t != topics.DIAGNOSTICS]
    rig = [self.monitor.resolve_topic_name(t) for t in expected]
    recorder, monitor = self.recorder, self.monitor
    lockstep = self.timing_mode == "lockstep"

    driver = f"/{self.driver}"

    def complete() -> bool:
        # the plant reports its run's wall time once the last step is done (lockstep: its answer is in)
        if monitor.value(driver, "complete") != "True" or monitor.value(driver, RunSpan.KEY) is None:
            return False
        return not lockstep or recorder is None or all(recorder.counts.get(t, 0) >= steps + 1 for t in rig)
    self.spin_until(complete, f"running {steps} lockstep steps")
    if recorder is not None and topics.DIAGNOSTICS in recorder.wanted:
        self._record_final_reports(recorder)
    status = dict(monitor.status.get(driver, {}))
    return RunResult(bag=recorder.path if recorder else None, counts=recorder.counts if recorder else {},
                     steps=steps, wall_time=float(status[RunSpan.KEY]), plant_status=status,
                     node_logs={p.name: p.log_path for p in self.processes if p.log_path})


def record_final_reports(self: RigGraph, recorder: BagRecorder) -> None:
    """Wait until the bag holds a /diagnostics report of every rig node made after the run: its final counters.
    A run can end within the nodes' 0.5 s report period from their start (a short composed lockstep run),
    and the bag would then hold no report of some node at all. The recorder shares this process's
    participant with the monitor, so it receives every report the monitor does; waiting for its count to
    catch up keeps the bag from closing on one still queued."""
    monitor, rig = self.monitor, [f"/{exe}" for _, exe in self.nodes if exe not in self.down]
    before, arrays_before = dict(monitor.reports), monitor.arrays
    recorded_before = recorder.counts.get(topics.DIAGNOSTICS, 0)

    def in_bag() -> bool:
        if recorder.writer.stopped:     # the bag was closed (disk full): nothing more goes in
            return True
        recorded = recorder.counts.get(topics.DIAGNOSTICS, 0) - recorded_before
        return (all(monitor.reports.get(n, 0) > before.get(n, 0) for n in rig)
                and recorded >= monitor.arrays - arrays_before)
    self.spin_until(in_bag, "every rig node's report after the run in the bag")
