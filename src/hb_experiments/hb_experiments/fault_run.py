"""Faults in real time: a rig node killed or frozen mid-run, and what the valves got.

The rig is the hardware path in real time, one process per node (so one can fail alone):
rig_emulator (the free-running I/O target), hardware_plant, sfc_controller and valve_driver,
with the runner's recorder, at no load. Not under load: safe voltages (the bias pressure in every
recess) lift the shaft but cannot hold a load. The paper's film has a soft diagonal (-189 N/m,
540 N s/m, the +0.3 rad/s open-loop pole), along which a load pushes the uncontrolled shaft at
about F / c (17 N of a 100 N load at 35 deg: 3 cm/s) until it touches down. Holding a load
needs the loop; what a fault must give is outputs that lift the shaft and do not drive it.

Each case signals one node's process (SIGKILL, or SIGSTOP then SIGCONT), then measures on
the target (``rig_emulator``'s ``OutputWatch``: when the voltages it applied went safe and
back, on the steady clock shared with this process, from its ``~/output_history``) the time
from the signal until the valves were safe for good (``time_to_safe``), and reads on
/diagnostics what the other nodes said. A killed controller or driver
is started again, a frozen one continued, and the run goes on until the host has the valves
back; the bump at the hand-over is the largest voltage step of the target's first 50 cycles
after it. The bag is read back afterwards: nothing recorded before the fault lost, nothing
non-finite published.
"""

from __future__ import annotations

import json
import os
import signal
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import yaml
from std_srvs.srv import Trigger
from hb_bag.bag import COMMAND, LOAD, PRESSURE, STATE, VOLTAGE, read_series
from hb_bringup.config_files import hardware_files

from hb_experiments.graph_run import RESTART_ENVIRONMENT, RUNNER_PRIORITY, RigGraph, RunFailed

WATCHDOG_TIMEOUT = 0.05
"""valve_driver ``watchdog_timeout`` and hardware_plant ``command_timeout``, as shipped (s)"""
TARGET_TIMEOUT = 0.02
"""rig_emulator ``command_timeout`` (the target's own watchdog), as shipped (s)"""
LINK_TIMEOUT = 0.2
"""hardware_plant ``link_timeout`` in these runs (s; shipped: 0.02). Restarting a Python node (imports, the
design) takes a core for 2 to 3 s, and on two cores it holds the hardware plant's receive thread up past
50 ms now and then: a link loss, which deactivates the plant and is handled as such (tests/test_hardware_plant.py),
but would end these runs before their figures. The link loss path is not what they measure."""
SCHEDULING_MARGIN = 0.025
"""Allowance for the processes being scheduled late on a shared 2-core machine (s): all run at
SCHED_FIFO 50, where the other jobs rarely hold one up more than a few ms; 25 ms is 25 periods."""


@dataclass(frozen=True)
class FaultCase:
    """One fault: ``signum`` sent to ``victim``'s process."""

    name: str
    victim: str
    """the node whose process gets ``signum``; empty: the network link is pulled instead (``link_down_s``)"""
    signum: int
    bound_s: float
    """signal -> first safe cycle at the target, at most (s)"""
    why_bound: str
    observers: tuple[tuple[str, str], ...]
    """(node, text its /diagnostics message must contain after the fault)"""
    freeze_s: float = 0.0
    """SIGSTOP only: SIGCONT after this long"""
    restart: bool = False
    """SIGKILL only: start the victim again once the outputs are safe"""
    link_down_s: float = 0.0
    """no victim: the link between the two hosts is down this long (``run_fault``'s ``set_link``)"""


FAULT_CASES = (
    FaultCase("controller killed", "sfc_controller", signal.SIGKILL,
              WATCHDOG_TIMEOUT * 1.5 + SCHEDULING_MARGIN,
              "watchdog_timeout + its check period (timeout / 2) + margin; the hardware plant's command_timeout "
              "(the same 50 ms, checked every sample) may act first",
              (("/valve_driver", "watchdog"),), restart=True),
    FaultCase("valve driver killed", "valve_driver", signal.SIGKILL,
              WATCHDOG_TIMEOUT + 0.001 + SCHEDULING_MARGIN,
              "the hardware plant's command_timeout + one period of detection + margin",
              (("/hardware_plant", "stale command"),), restart=True),
    FaultCase("controller frozen 200 ms", "sfc_controller", signal.SIGSTOP,
              WATCHDOG_TIMEOUT * 1.5 + SCHEDULING_MARGIN,
              "as the controller killed: its silence is the same to the driver",
              (("/valve_driver", "watchdog"),), freeze_s=0.2),
    FaultCase("hardware plant killed", "hardware_plant", signal.SIGKILL,
              TARGET_TIMEOUT + 0.001 + SCHEDULING_MARGIN,
              "the target's own command_timeout (20 ms) + one period + margin: it covers a dead host",
              (("/sfc_controller", "no state for"), ("/valve_driver", "watchdog"))),
)
"""The faults of issue 11, in the order a test or benchmark runs them."""

LINK_PULLED = FaultCase("link between the hosts down 300 ms", "", 0, WATCHDOG_TIMEOUT + 0.001 + SCHEDULING_MARGIN,
                        "the hardware plant's command_timeout + one period + margin (it is on the plant's host)",
                        (("/valve_driver", "watchdog"),), link_down_s=0.3)
"""Two hosts: the plant computer (I/O target, hardware_plant) and the control computer (controller, valve
driver, runner) lose each other for 300 ms."""

DEAF_RESTART_S = 20.0
"""a node restarted after SIGKILL that has received no input this long after its start (a start and design
takes 2 to 6 s on a 2-core machine) is matched but deaf: the runner kills and starts it once more
(``MAX_DEAF_RESTARTS``)"""
MAX_DEAF_RESTARTS = 2

SILENCE_REPORT_BOUND_S = 1.0
"""a node reports what it lost on /diagnostics within this long (s)"""


@dataclass
class FaultResult:
    case: FaultCase
    to_safe_s: float
    """signal -> first cycle of safe voltages at the target (s)"""
    reported: dict[str, tuple[float, str]]
    """observer -> (signal -> its first /diagnostics report saying so (s, by the report's own stamp: when the node
    said it, not when this process got round to reading it), the message)"""
    safe_episodes_during: int = 0
    """times the valves went safe between the fault and the resume (1: once, for good; more: the loop
    flapped between safe and host voltages while the fault's timeouts ran)"""
    resumed_s: float | None = None
    """restart / SIGCONT -> the host's voltages applied again at the target (s); None: no resume"""
    handover_step_v: float | None = None
    """largest voltage step of the target's first 50 cycles after the host took over again (V)"""
    running_step_v: float | None = None
    """largest voltage step between two cycles while the host drove the valves before the fault (V)"""
    deaf_restarts: int = 0
    """restarts the runner made again because the restarted node heard nothing (Fast DDS, see RigGraph.restart)"""
    stale_answers_after: int = 0
    """armed commands the target got answering samples older than its timeout, fault to end"""
    recorded_before: dict[str, int] = field(default_factory=dict)
    """messages the recorder had of each topic when the fault was injected"""
    in_bag: dict[str, int] = field(default_factory=dict)
    non_finite: int = 0
    """published rig messages with a non-finite value, read back from the bag"""
    fault_wall_ns: int = 0
    """system time of the signal, or of the link down (the rig's stamps in real time are system time)"""
    link_down_took_s: float = 0.0
    """how long taking the link down took (the ``ip`` command); the fault is timed from its end"""
    peak_before_m: float = 0.0
    """largest shaft eccentricity in the second before the fault"""
    peak_after_m: float = 0.0
    """largest shaft eccentricity from the fault to the end of the run"""
    final_eccentricity_m: float = 0.0
    """largest eccentricity of the run's last 100 samples"""


def host_runs_around(runs: Sequence[Sequence[float]], fault_ns: int, resume_ns: int
                     ) -> tuple[Sequence[float], Sequence[float] | None]:
    """(the first run of host voltages begun after ``resume_ns``, the last begun before ``fault_ns`` or
    None), from the target's ``host_runs`` ([since ns, hand-over step, largest step], oldest first).

    The first after the resume, not the last: a loop that flaps later (a slow machine) would put
    its own steps in the figure of the hand-over."""
    after = [r for r in runs if r[0] > resume_ns]
    before = [r for r in runs if r[0] < fault_ns]
    if not after:
        raise RunFailed(f"no run of host voltages after the resume in {len(runs)} runs")
    return after[0], before[-1] if before else None


def time_to_safe(transitions: Sequence[tuple[int, bool]], fault_ns: int, until_ns: int) -> tuple[float | None, int]:
    """(s from ``fault_ns`` until the valves went safe for good, safe episodes begun in between).

    ``transitions``: (ns, safe) of each change of the target's output, oldest first. "For good": the
    safe episode in progress at ``until_ns`` (the resume, or the end of the watch); it may have begun
    before the fault (0 s: the valves were safe when it came). None: not safe at ``until_ns``.
    """
    before = [(t, safe) for t, safe in transitions if t <= until_ns]
    if not before or not before[-1][1]:
        return None, 0
    began = before[-1][0]
    episodes = sum(1 for t, safe in before if safe and t >= fault_ns)
    return max(0, began - fault_ns) / 1e9, episodes


FAULT_PATHS_ONLY = {"loop_health_gate": False}
"""The fault runs measure the paths to safe valves and back, with one process per node so that one can be
killed or frozen alone. On a 2-core machine that chain is later than the design tolerates, and the
loop-health gate refuses to arm it (as it should: docs/hardware.md, "Loop health"); so the runs turn the gate
off (UNSAFE on a rig) and assert no loop figure, only the fault paths."""


def fault_files(out_dir: Path) -> list[Path]:
    """The run's parameter files: hardware path on free ports, no load, the design the free-running
    swap test uses (pole placement on the paper's film, one sample of delay: the largest delay margin on the
    nominal plant, which the emulator is; docs/robustness.md)."""
    files = hardware_files(out_dir, plant={"link_timeout": LINK_TIMEOUT, **FAULT_PATHS_ONLY},
                           emulator={"duration": 0.0, "load_profile": "none"})
    design = out_dir / "design.yaml"
    design.write_text(yaml.safe_dump({"sfc_controller": {"ros__parameters": {
        "design_method": "pole_placement", "design_film": "paper", "design_delay": 1}}}))
    return [*files, design]


def run_fault(out_dir: Path, case: FaultCase, prefix: Sequence[str] = (), timeout: float = 120.0, *,
              composed: bool = False, node_prefix: Mapping[str, Sequence[str]] | None = None,
              set_link: Callable[[bool], None] | None = None) -> FaultResult:
    """Run the rig, inject ``case``, measure. Raises RunFailed when something does not happen in time
    (the outputs never safe, a report never made, control never resumed).

    The rig processes talk over UDP only (``RESTART_ENVIRONMENT``): over Fast DDS's shared memory a
    process killed while its peers write to its port can hold them up for about a second (docs/faults.md, "The
    cases and their bounds").

    With a real-time ``prefix`` the runner runs at SCHED_FIFO ``graph_run.RUNNER_PRIORITY``.
    ``node_prefix``: as RigGraph's (nodes on another host);
    ``set_link(up)``: takes the link between the hosts down and up (``LINK_PULLED``); ``composed``: the nodes
    without a ``node_prefix`` in one rig_container (a victim cannot then be signalled alone).
    """
    return _run_fault(out_dir, case, prefix, timeout, composed, node_prefix, set_link)


def _run_fault(out_dir: Path, case: FaultCase, prefix: Sequence[str], timeout: float, composed: bool,
               node_prefix: Mapping[str, Sequence[str]] | None, set_link: Callable[[bool], None] | None
               ) -> FaultResult:
    """``run_fault``, stage by stage: start and arm, inject, the path to safe, restore, resumed, the bag."""
    with RigGraph(out_dir / "run", fault_files(out_dir), timing_mode="realtime", plant="hardware",
                  prefix=prefix, timeout=timeout, composed=composed, node_prefix=node_prefix,
                  env={**os.environ, **RESTART_ENVIRONMENT},
                  runner_priority=RUNNER_PRIORITY if prefix else 0) as graph:
        watch = _TargetWatch(graph)
        _start_and_arm(watch)
        stale_before = watch.target_int("stale_answers")
        recorder = graph.recorder
        assert recorder is not None
        recorded_before = dict(recorder.counts)
        wall, sent, resume_ns, took = _inject(graph, case, set_link)
        reported = _reports_after(graph, case, wall, sent)
        until = resume_ns if resume_ns is not None else time.monotonic_ns()
        to_safe, flaps = _path_to_safe(watch, case, sent, until)
        result = FaultResult(case, to_safe, reported, recorded_before=recorded_before, fault_wall_ns=wall,
                             safe_episodes_during=flaps, link_down_took_s=took / 1e9)
        if case.restart:
            resume_ns = _restore(watch, case, result)
        _check_resumed(watch, result, sent, resume_ns)
        result.stale_answers_after = watch.target_int("stale_answers") - stale_before
        final_counts = dict(recorder.counts)
    _read_back(out_dir / "run" / "bag", result, wall, final_counts)
    return result


class _TargetWatch:
    """What the runner reads of the emulated target (``/rig_emulator``) and of the nodes during a fault run."""

    TARGET = "/rig_emulator"

    def __init__(self, graph: RigGraph) -> None:
        self.graph, self.monitor = graph, graph.monitor
        self.history_client = self.monitor.create_client(Trigger, f"{self.TARGET}/output_history")

    def fresh(self, node: str) -> dict[str, str]:
        """The next /diagnostics report of ``node`` from now on (its key -> value). Raises RunFailed (timeout)."""
        self.monitor.status.pop(node, None)
        self.graph.spin_until(lambda: node in self.monitor.status, f"a report of {node}")
        return self.monitor.status[node]

    def target_int(self, key: str) -> int:
        """The integer ``key`` of the target's latest report."""
        return int(self.monitor.status[self.TARGET][key])

    def output_history(self) -> dict[str, list[Any]]:
        """The target's ``~/output_history``: ``transitions`` [(ns, safe)] and ``host_runs`` (``host_runs_around``)."""
        return json.loads(self.graph.call_idempotent(self.history_client, Trigger.Request(),
                                                     "reading the target's output history").message)

    def host_back(self, resume_ns: int) -> bool:
        """True once the target applies host voltages again from a run begun after ``resume_ns`` (steady ns)."""
        return self.fresh(self.TARGET)["output_safe"] == "False" and self.target_int("host_since_ns") > resume_ns


def _start_and_arm(watch: _TargetWatch) -> None:
    """Start the run (the hardware plant armed, ``RigGraph.start``) and wait until the host has driven the
    valves for 600 target cycles. Raises RunFailed (not in the run's time)."""
    watch.graph.start()
    watch.graph.spin_until(lambda: watch.fresh(watch.TARGET)["output_safe"] == "False"
                           and watch.target_int("step") > 600, "the host driving the loaded rig")


def _inject(graph: RigGraph, case: FaultCase, set_link: Callable[[bool], None] | None
            ) -> tuple[int, int, int | None, int]:
    """Inject ``case``: signal its victim (or take the link down with ``set_link(False)``); a freeze or a pulled
    link is ended after its duration (SIGCONT, ``set_link(True)``). Observers' earlier reports are forgotten first.

    Returns:
        (system time of the fault (ns), steady time of the fault (ns), steady time of its end (ns) or None
        when the fault does not end by itself, ns that taking the link down took). A pulled link's fault is
        when ``set_link(False)`` returned.
    """
    for node, _ in case.observers:     # forget reports from before the fault
        graph.monitor.status.pop(node, None)
    wall, took = time.time_ns(), 0
    if case.victim:
        sent = graph.signal(case.victim, case.signum)
    else:
        assert set_link is not None, f"{case.name}: run_fault needs set_link"
        asked = time.monotonic_ns()
        set_link(False)
        # timed from when the link is down for certain: the ``ip`` process that takes it down may start tens of
        # milliseconds late on a busy machine, and the loop runs on until it has
        sent, wall = time.monotonic_ns(), time.time_ns()
        took = sent - asked
    resume_ns: int | None = None
    if case.freeze_s or case.link_down_s:
        graph.spin_until(lambda: time.monotonic_ns() - sent >= (case.freeze_s or case.link_down_s) * 1e9,
                         "the fault's duration")
        if case.victim:
            resume_ns = graph.signal(case.victim, signal.SIGCONT)
        else:
            assert set_link is not None
            resume_ns = time.monotonic_ns()
            set_link(True)
    return wall, sent, resume_ns, took


def _reports_after(graph: RigGraph, case: FaultCase, wall: int, sent: int) -> dict[str, tuple[float, str]]:
    """Each observer's first /diagnostics report, stamped at or after ``wall`` (system ns), whose message holds
    its text, waited for up to ``2 SILENCE_REPORT_BOUND_S`` s after ``sent`` (steady ns).

    Returns:
        observer -> (s from the fault to the report's stamp, the message); an observer that said nothing is absent.
    """
    monitor = graph.monitor
    reported: dict[str, tuple[float, str]] = {}

    def observed() -> bool:
        for node, text in case.observers:
            s = monitor.status.get(node)
            if (node not in reported and s is not None and text in s["message"]
                    and monitor.stamps[node] >= wall):
                reported[node] = ((monitor.stamps[node] - wall) / 1e9, s["message"])
        return len(reported) == len(case.observers)
    graph.spin_until(lambda: observed() or time.monotonic_ns() - sent > SILENCE_REPORT_BOUND_S * 2e9,
                     f"the reports of {[n for n, _ in case.observers]}")
    return reported


def _path_to_safe(watch: _TargetWatch, case: FaultCase, sent: int, until: int) -> tuple[float, int]:
    """(s from ``sent`` until the valves went safe for good, safe episodes in between: ``time_to_safe``), from
    the target's output history up to ``until`` (steady ns). Raises RunFailed: not safe at ``until``."""
    history = watch.output_history()
    to_safe, flaps = time_to_safe([(int(t), bool(safe)) for t, safe in history["transitions"]], sent, until)
    if to_safe is None:
        raise RunFailed(f"{case.name}: the valves were not safe {(until - sent) / 1e9:.3f} s after the fault; "
                        f"target: {watch.monitor.status.get(watch.TARGET)}")
    return to_safe, flaps


def _restore(watch: _TargetWatch, case: FaultCase, result: FaultResult) -> int:
    """Start the killed victim again; one restarted but deaf (no command in ``DEAF_RESTART_S`` s) is killed and
    started once more, up to ``MAX_DEAF_RESTARTS`` times (counted in ``result.deaf_restarts``).

    Returns:
        The steady time (ns) of the last start. Raises RunFailed (the run's time is up).
    """
    graph = watch.graph
    resume_ns = graph.restart(case.victim)
    # an operator's remedy for Fast DDS's matched-but-deaf restart (graph_run.RigGraph.restart):
    # the restarted node heard no input at all in DEAF_RESTART_S, so it is started once more
    while result.deaf_restarts < MAX_DEAF_RESTARTS:
        given_up = time.monotonic() + DEAF_RESTART_S
        graph.spin_until(lambda until=given_up, since=resume_ns: watch.host_back(since) or time.monotonic() > until,
                         "the restarted node")
        if watch.fresh(f"/{case.victim}").get("commands") != "0":      # it hears: the host is back or will be
            break
        result.deaf_restarts += 1
        graph.signal(case.victim, signal.SIGKILL)
        resume_ns = graph.restart(case.victim)
    return resume_ns


def _check_resumed(watch: _TargetWatch, result: FaultResult, sent: int, resume_ns: int | None) -> None:
    """With a resume at ``resume_ns`` (steady ns): wait for the host to drive the valves again and 500 cycles
    more, and put the resume time (s) and the hand-over and running voltage steps (V) in ``result``. Without
    one: wait 300 target cycles of the run going on. Raises RunFailed (not in the run's time, no host run)."""
    graph = watch.graph
    if resume_ns is not None:
        graph.spin_until(lambda: watch.host_back(resume_ns), "the host taking over again")
        # the hand-over figure covers 50 cycles; then 0.5 s more to see the shaft settle
        settle_from = watch.target_int("step")
        graph.spin_until(lambda: int(watch.fresh(watch.TARGET)["step"]) > settle_from + 500, "settling")
        resumed, running = host_runs_around(watch.output_history()["host_runs"], sent, resume_ns)
        result.resumed_s = (resumed[0] - resume_ns) / 1e9
        result.handover_step_v = resumed[1]
        result.running_step_v = running[2] if running is not None else None
    else:
        later = watch.target_int("step") + 300
        graph.spin_until(lambda: int(watch.fresh(watch.TARGET)["step"]) > later, "the run going on")


def _read_back(bag_path: Path, result: FaultResult, wall: int, final_counts: Mapping[str, int]) -> None:
    """Read the run's bag into ``result``: messages per topic, non-finite values, shaft eccentricity (m) before
    and after the fault at ``wall`` (system ns) and at the end. Raises RunFailed: the bag holds fewer messages
    of a topic than the recorder received (``final_counts``)."""
    bag = read_series(bag_path)
    result.in_bag = {t: len(bag[t].stamp) for t in (STATE, PRESSURE, LOAD, COMMAND, VOLTAGE) if t in bag}
    finite = [np.isfinite(bag[t].values).all(axis=1) for t in (PRESSURE, LOAD, COMMAND, VOLTAGE) if t in bag]
    finite.append(np.isfinite(bag[STATE].values[:, [0, 2]]).all(axis=1))
    result.non_finite = int(sum((~f).sum() for f in finite))
    ecc = np.hypot(bag[STATE].values[:, 0], bag[STATE].values[:, 2])
    t = bag[STATE].stamp - wall / 1e9
    result.peak_before_m = float(ecc[(t >= -1.0) & (t < 0.0)].max(initial=0.0))
    result.peak_after_m = float(ecc[t >= 0.0].max(initial=0.0))     # none when the plant died
    result.final_eccentricity_m = float(ecc[-100:].max())
    missing = {t: n for t, n in final_counts.items() if t in result.in_bag and result.in_bag[t] < n}
    if missing:
        raise RunFailed(f"the bag holds fewer messages than the recorder received: {missing} vs {result.in_bag}")


def summarise(results: Sequence[FaultResult]) -> list[str]:
    """Markdown rows: case, bound, signal -> safe min / median / max (ms), reports, resume, hand-over step."""
    rows = ["| fault | bound (ms) | to safe: min / median / max (ms) | /diagnostics said (s after the fault) | "
            "resumed after (ms) | hand-over step, max (running loop's) (V) | stale commands at the target | "
            "peak eccentricity before / after, max (um) |", "|---|---|---|---|---|---|---|---|"]
    for case in dict.fromkeys(r.case for r in results):
        mine = [r for r in results if r.case == case]
        safe = sorted(1e3 * r.to_safe_s for r in mine)
        said = "; ".join(f"{node}: '{msg}' ({max(r.reported[node][0] for r in mine if node in r.reported):.2f})"
                         for node, (_, msg) in mine[0].reported.items())
        resumed = [1e3 * r.resumed_s for r in mine if r.resumed_s is not None]
        steps = [r.handover_step_v for r in mine if r.handover_step_v is not None]
        running = [r.running_step_v for r in mine if r.running_step_v is not None]
        ecc = [(r.peak_before_m * 1e6, r.peak_after_m * 1e6) for r in mine]
        rows.append(f"| {case.name} | {1e3 * case.bound_s:.0f} | {safe[0]:.1f} / {statistics.median(safe):.1f} / "
                    f"{safe[-1]:.1f} | {said} | {f'{max(resumed):.0f}' if resumed else '-'} | "
                    f"{f'{max(steps):.3f} ({max(running):.3f})' if steps else '-'} | "
                    f"{sum(r.stale_answers_after for r in mine)} | {max(e[0] for e in ecc):.3g} / "
                    f"{max(e[1] for e in ecc):.3g} |")
    return rows
