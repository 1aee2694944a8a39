"""The end of a run: the driver's completion, every message in the bag, the final reports, the result."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

from hb_bag.recorder_node import BagRecorder
from hb_common import topics
from hb_core.run_span import RunSpan

from hb_experiments.graph_monitor import GraphMonitor, Spin
from hb_experiments.run_result import RunResult

__all__ = ["record_final_reports", "wait_complete"]


def wait_complete(spin_until: Spin, monitor: GraphMonitor, recorder: BagRecorder | None, steps: int, *,
                  driver: str, lockstep: bool, expected: Sequence[str], rig_nodes: Sequence[str],
                  node_logs: Mapping[str, Path]) -> RunResult:
    """Wait until ``driver`` (a full node name, "/sim_plant") has done ``steps`` steps and (lockstep) the recorder
    holds steps + 1 messages of each of ``expected`` (unresolved topic names); with /diagnostics recorded, then
    until the bag holds a report of each of ``rig_nodes`` made after the run (``record_final_reports``).

    Returns:
        The run's result: the bag, its counts, the driver's last /diagnostics values and its run's wall time.

    Raises:
        RunFailed: a node died or the run's time is up (``spin_until``).
    """
    rig = [monitor.resolve_topic_name(t) for t in expected]

    def complete() -> bool:
        # the plant reports its run's wall time once the last step is done (lockstep: its answer is in)
        if monitor.value(driver, "complete") != "True" or monitor.value(driver, RunSpan.KEY) is None:
            return False
        return not lockstep or recorder is None or all(recorder.counts.get(t, 0) >= steps + 1 for t in rig)
    spin_until(complete, f"running {steps} lockstep steps")
    if recorder is not None and topics.DIAGNOSTICS in recorder.wanted:
        record_final_reports(spin_until, monitor, recorder, rig_nodes)
    status = dict(monitor.status.get(driver, {}))
    return RunResult(bag=recorder.path if recorder else None, counts=recorder.counts if recorder else {},
                     steps=steps, wall_time=float(status[RunSpan.KEY]), plant_status=status,
                     node_logs=dict(node_logs))


def record_final_reports(spin_until: Spin, monitor: GraphMonitor, recorder: BagRecorder,
                         rig_nodes: Sequence[str]) -> None:
    """Wait until the bag holds a /diagnostics report of each of ``rig_nodes`` made after the run: its final counters.

    A run can end within the nodes' 0.5 s report period from their start (a short composed lockstep run),
    and the bag would then hold no report of some node at all. The recorder shares this process's
    participant with the monitor, so it receives every report the monitor does; waiting for its count to
    catch up keeps the bag from closing on one still queued. A recorder that stopped (disk full) ends the wait.
    """
    before, arrays_before = dict(monitor.reports), monitor.arrays
    recorded_before = recorder.counts.get(topics.DIAGNOSTICS, 0)

    def in_bag() -> bool:
        if recorder.writer.stopped:     # the bag was closed (disk full): nothing more goes in
            return True
        recorded = recorder.counts.get(topics.DIAGNOSTICS, 0) - recorded_before
        return (all(monitor.reports.get(n, 0) > before.get(n, 0) for n in rig_nodes)
                and recorded >= monitor.arrays - arrays_before)
    spin_until(in_bag, "every rig node's report after the run in the bag")
