"""The commissioning stages on the rig: each runs the rig graph it needs and judges what it recorded.

Every stage starts its own graph (``RigGraph(plant="hardware")``: the hardware plant against the I/O
target, composed at real-time priority, the deployment ``plant:=hardware`` launches) in a folder of its
own under the run folder, with its bag, and ends it: between two stages the target holds its safe
voltages. So a stage can run again, or the run resume, without the state of an earlier graph.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import yaml
from hb_analysis.step_metrics import step_metrics
from hb_bag.bag import LOAD, STATE, Series, read_series, unique_by_stamp
from hb_common import topics
from hb_controller.config import CONTROLLER_PARAMETERS
from hb_core.param_files import node_parameters
from hb_model.bearing import SETTLING_BAND
from hb_plant.hardware_config import HARDWARE_PLANT_PARAMETERS

from hb_experiments.commission_figures import plot_step
from hb_experiments.commissioning import Figure, PlantTripped, StageOutcome, Verdict
from hb_experiments.graph_hardware import ARM_PATIENCE, plant_fault
from hb_experiments.graph_run import RigGraph
from hb_experiments.run_result import ArmingRefused, RunFailed
from hb_experiments.sensor_check import LoopFigures, SensorLimits, SensorRecord, check_sensors

__all__ = ["ACCEPTANCE_STEP", "ARM_HOLD", "SENSOR_WATCH", "STALL_RETRIES", "STEP_FIGURE", "acceptance_stage",
           "arm_stage", "edges", "fresh_folder", "longest_stall", "sensor_record", "sensor_stage", "stage_graph",
           "stalled_step_failed", "step_figures"]

SENSOR_WATCH = 2.0
"""s the lifted shaft is watched in stage 1 (the loop-health gate needs 1 s of history to judge)"""
ARM_HOLD = 2.0
"""s the armed shaft is held in stage 3"""
ACCEPTANCE_STEP = {"load_profile": "step", "load_magnitude": 100.0, "load_angle_deg": 35.0, "load_start": 0.1,
                   "load_duration": 0.5, "duration": 1.0}
"""the paper's step (Figure 7a: 100 N at 35 deg for 0.5 s from 0.1 s), as the rig's load device applies it"""
STEP_FIGURE = "7_acceptance_step.png"
"""stage 7's figure of the steps, in the run folder"""
SETTLE_LIMIT = 0.1
"""s after each load edge by which the shaft is back within SETTLING_BAND for good"""
STALL_RETRIES = 1
"""times a design's step that failed is run again when the host stalled during it beyond the design's
tolerated delay: the unstable shaft drifts while the target holds the last voltages (a 12.8 ms stall 0.28 s
after the load went off took it to 1.3 um in CI), so the record measured the host, not the design. The
stall is reported (``<design>.longest_host_stall``) and the first attempt's bag kept."""


def _on(series: Series, stamps: np.ndarray) -> np.ndarray:
    """``series``' values at ``stamps`` (each stamp once, as the plant published it)."""
    s = unique_by_stamp(series)
    return s.values[np.searchsorted(s.stamp, stamps)]


def sensor_record(bag: Path, bias_pressure: float, period: float, loop: LoopFigures) -> SensorRecord:
    """Stage 1's samples from a bag of the configured rig: the stamps every sensor topic has."""
    series = read_series(bag)
    state, pressure, load = (series[f"/{t}"] for t in (topics.STATE, topics.RECESS_PRESSURE, topics.LOAD))
    stamps = np.intersect1d(np.intersect1d(state.stamp, pressure.stamp), load.stamp)
    w = _on(load, stamps)
    load_xy = np.column_stack([w[:, 0] * np.cos(w[:, 1]), w[:, 0] * np.sin(w[:, 1])])
    return SensorRecord(stamps, _on(state, stamps)[:, [0, 2]], _on(pressure, stamps), load_xy, bias_pressure,
                        period, loop)


def fresh_folder(out: Path) -> Path:
    """``out``, made empty for a stage's attempt: an earlier attempt's folder (a failed or interrupted run
    resumed) is kept beside it as ``<name>.attempt<k>``, bag and all."""
    if out.exists():
        k = 1
        while (earlier := out.with_name(f"{out.name}.attempt{k}")).exists():
            k += 1
        out.rename(earlier)
    out.mkdir(parents=True)
    return out


class StageGraph(RigGraph):
    """A stage's ``RigGraph``: leaving it raises ``PlantTripped`` when the hardware plant reported a fault while it
    ran, or its loop-health gate refused arming (in place of whatever the stage raised then: the trip or the
    refusal is why its record is not the one asked for)."""

    def __exit__(self, *exc: object) -> None:
        monitor = getattr(self, "monitor", None)       # None: the graph never came up
        fault = plant_fault(monitor.status.get("/hardware_plant", {})) if monitor is not None else None
        super().__exit__(*exc)
        kind = exc[0]
        if isinstance(exc[1], ArmingRefused):
            raise PlantTripped(f"arming refused: {exc[1].refusal}") from exc[1]
        # Ctrl-C goes on as it is (the run stops there; the target may well have gone with the same signal)
        if fault is not None and (kind is None or (isinstance(kind, type) and issubclass(kind, Exception))):
            raise PlantTripped(fault)


PLANT_TOPICS = (topics.STATE, topics.RECESS_PRESSURE, topics.LOAD, topics.DIAGNOSTICS)
"""What every stage's bag records: the hardware plant's own topics and the graph's health. A stage adds what
its judgement or its figure reads (the valve voltages, the held voltages); the commands it does not read stay
out: the recorder beside the rig on two cores makes the host late (docs/realtime.md, "Known limits"), the
more so the more of the controller's and the valve driver's topics it takes from the loop's process."""


def stage_graph(out: Path, files: Sequence[Path], target: Mapping[str, object], timeout: float, stage: str,
                held_voltage: bool = False, voltages: bool = False) -> StageGraph:
    """A stage's graph: the default deployment on the hardware path, PLANT_TOPICS recorded into ``out``;
    ``target``: the emulated target's parameters. ``held_voltage``: the hardware plant also publishes, and the
    bag records, ``/rig/held_voltage`` (an identification stage's input); ``voltages``: the bag records the
    valve driver's voltages too."""
    record_topics = PLANT_TOPICS + ((topics.VOLTAGE_COMMAND,) if voltages else ())
    if held_voltage:
        held = out / "held_voltage.yaml"
        held.write_text(yaml.safe_dump({"hardware_plant": {"ros__parameters": {"publish_held_voltage": True}}}))
        files = [*files, held]
        record_topics += (topics.HELD_VOLTAGE,)
    return StageGraph(out, files, plant="hardware", timing_mode="realtime", timeout=timeout,
                      record_topics=record_topics, plant_parameters=dict(target),
                      experiment={"kind": "commissioning", "stage": stage, "target": dict(target)})


def sensor_stage(folder: Path, files: Sequence[Path], *, watch: float = SENSOR_WATCH,
                 limits: SensorLimits | None = None, target_parameters: Mapping[str, object] | None = None,
                 timeout: float = 120.0) -> StageOutcome:
    """Stage 1: configure the hardware plant (safe voltages out, the shaft lifted at the bias), watch for
    ``watch`` s and judge the sensors and the loop's delay (``check_sensors``). Arms nothing.

    ``files``: the rig's parameter files (the hardware plant's link and calibration); ``target_parameters``
    go to the emulated target, when there is one (``RigGraph``'s ``plant_parameters``).

    Raises:
        RunFailed: the graph did not come up (a node died, the link stayed down, time up).
    """
    out = fresh_folder(folder / "1_sensors")
    with stage_graph(out, files, target_parameters or {}, timeout, "sensors") as graph:
        began = time.monotonic()

        def watched() -> bool:
            """``watch`` s over, the gate's figures in, and the loop in time or ARM_PATIENCE over: as arming
            waits, so that a stall of the start-up is not taken for the loop's delay"""
            host = graph.monitor.status.get("/hardware_plant", {})
            elapsed = time.monotonic() - began
            return (elapsed >= watch and "loop_delay_p99_samples" in host
                    and host.get("tolerated_delay_samples", "-") != "-"
                    and (host.get("arming_refusal") == "-" or elapsed >= watch + ARM_PATIENCE))
        graph.spin_until(watched, f"watching the lifted shaft for {watch:g} s")
        host = dict(graph.monitor.status["/hardware_plant"])
    p = node_parameters(files, "hardware_plant", HARDWARE_PLANT_PARAMETERS)
    loop = LoopFigures(float(host["loop_delay_p99_samples"]), float(host["loop_delay_excess_share"]),
                       host["arming_refusal"], float(host["loop_delay_p50_samples"]))
    record = sensor_record(out / "bag", p["bias_pressure"], p["control_period"], loop)
    outcome = check_sensors(record, limits or SensorLimits())
    outcome.files = ["1_sensors/bag"]
    return outcome


def arm_stage(folder: Path, files: Sequence[Path], *, hold: float = ARM_HOLD,
              target_parameters: Mapping[str, object] | None = None, timeout: float = 120.0) -> StageOutcome:
    """Stage 3: arm the design of ``files`` (the robust default unless they set another) through the
    loop-health gate and hold the shaft, no load, for ``hold`` s: passed when it armed, did not trip, and
    the shaft was within SETTLING_BAND of the centre over the hold's second half (the peak over the whole
    record, arming included, is reported)."""
    out = fresh_folder(folder / "3_arm")
    target = {**(target_parameters or {}), "load_profile": "none", "duration": hold}
    try:
        with stage_graph(out, files, target, timeout, "arm_default") as graph:
            graph.start()
            graph.wait_complete(round(hold * 1000))
            host = dict(graph.monitor.status["/hardware_plant"])
    except RunFailed as err:
        return StageOutcome("arm_default", Verdict.FAILED, f"not armed and held: {err}", files=["3_arm"])
    state = unique_by_stamp(read_series(out / "bag")[STATE])
    ecc = np.hypot(state.values[:, 0], state.values[:, 2])
    held = float(ecc[state.stamp >= state.stamp[-1] - hold / 2.0].max())
    figures = {"peak_eccentricity": Figure(float(ecc.max()), "m"),
               "held_eccentricity": Figure(held, "m", None, f"<= {SETTLING_BAND:g} m", held <= SETTLING_BAND),
               "loop_delay_p99": Figure(float(host["loop_delay_p99_samples"]), "samples"),
               "trips": Figure(float(host["loop_health_trips"]), "", None, "= 0", host["loop_health_trips"] == "0")}
    return StageOutcome.judged("arm_default", figures, ["3_arm/bag"])


def edges(load: Series, threshold: float) -> tuple[float, float]:
    """(on, off): the stamps (s) of the first and of the one after the last sample with a load above
    ``threshold`` (N)."""
    s = unique_by_stamp(load)
    on = np.flatnonzero(s.values[:, 0] > threshold)
    if on.size == 0:
        raise ValueError(f"no load above {threshold:g} N in the record")
    return float(s.stamp[on[0]]), float(s.stamp[min(on[-1] + 1, s.stamp.size - 1)])


def step_figures(series: dict[str, Series], magnitude: float) -> dict[str, Figure]:
    """The step's figures from a record (``hb_analysis.step_metrics``, its edges found from the recorded load at
    half the step's ``magnitude``): peak eccentricity, and the time back within SETTLING_BAND for good after each
    edge (limit SETTLE_LIMIT; infinite when it never came back)."""
    on, off = edges(series[LOAD], magnitude / 2.0)
    metrics = step_metrics(series, load_start=on, load_duration=off - on)
    figures = {"peak_eccentricity": Figure(metrics["peak_eccentricity_m"], "m")}
    for name in ("load_on", "load_off"):
        settle = metrics[f"settling_time_{name}_s"]
        value = np.inf if settle is None else settle
        figures[f"back_within_band_after_{name}"] = Figure(value, "s", None, f"<= {SETTLE_LIMIT:g} s",
                                                           value <= SETTLE_LIMIT)
    return figures


def longest_stall(state: Series, after: float) -> float:
    """The most samples in a row missing from the recorded states from stamp ``after`` (s) on, from the gaps
    between their stamps: samples the host skipped (superseded while it was late), or, should it drop any,
    that the recorder lost (the hardware plant publishes a state for every sample it answers)."""
    stamps = unique_by_stamp(state).stamp
    gaps = np.diff(stamps)
    skipped = np.rint(gaps / np.median(gaps)) - 1.0
    late = skipped[stamps[1:] >= after]
    return float(late.max()) if late.size else 0.0


def stalled_step_failed(step: Mapping[str, Figure], stall: float, tolerated: int) -> bool:
    """Whether a design's step (its ``step_figures``) failed with the host late beyond the design's
    ``tolerated`` delay (samples) in ``stall`` samples in a row: its record measured the host as much as the
    design (STALL_RETRIES)."""
    return stall > tolerated and any(f.passed is False for f in step.values())


def acceptance_stage(folder: Path, files: Sequence[Path], designs: Mapping[str, Sequence[Path]], *,
                     predicted_peak: float | None = None, target_parameters: Mapping[str, object] | None = None,
                     timeout: float = 120.0) -> StageOutcome:
    """Stage 7: the paper's step (ACCEPTANCE_STEP, from the rig's load device) with each design of ``designs``
    (name -> controller parameter files added to ``files``; e.g. "default": [], "commissioned": [yaml]),
    one graph each. Figures per design (``step_figures``, and the longest host stall from the load on),
    named "<design>.<figure>"; passed when every design armed and each is back within the band in time. A
    design's step that failed with the host stalled beyond the design's ``tolerated_delay`` runs once more
    (STALL_RETRIES). The steps recorded are drawn in ``7_acceptance_step.png``, beside ``predicted_peak``
    (m, stage 5's; None: none)."""
    target = {**(target_parameters or {}), **ACCEPTANCE_STEP}
    magnitude = float(ACCEPTANCE_STEP["load_magnitude"])
    figures: dict[str, Figure] = {}
    kept: list[str] = []
    runs: dict[str, dict[str, Series]] = {}

    def drawn(outcome: StageOutcome) -> StageOutcome:
        if runs:
            plot_step(folder / STEP_FIGURE, runs, magnitude, predicted_peak)
            outcome.files.insert(0, STEP_FIGURE)
        return outcome
    stalls: list[str] = []
    for name, extra in designs.items():
        tolerated = int(node_parameters([*files, *extra], "sfc_controller", CONTROLLER_PARAMETERS)["tolerated_delay"])
        for attempt in range(STALL_RETRIES + 1):
            out = fresh_folder(folder / f"7_acceptance_{name}")
            try:
                with stage_graph(out, [*files, *extra], target, timeout, f"acceptance_{name}",
                                 voltages=True) as graph:
                    graph.start()
                    graph.wait_complete(round(float(ACCEPTANCE_STEP["duration"]) * 1000))
            except RunFailed as err:
                return drawn(StageOutcome("acceptance", Verdict.FAILED, f"design {name}: {err}", figures, kept))
            runs[name] = read_series(out / "bag")
            step = step_figures(runs[name], magnitude)
            stall = longest_stall(runs[name][STATE], edges(runs[name][LOAD], magnitude / 2.0)[0])
            again = stalled_step_failed(step, stall, tolerated)
            step["longest_host_stall"] = Figure(stall, "samples", None, f"the step once more when it failed and "
                                                f"this exceeds the tolerated {tolerated}")
            step["step_attempts"] = Figure(float(attempt + 1), "")
            if not again or attempt == STALL_RETRIES:
                break
            failed = ", ".join(f"{k} {f.value:.3g} {f.unit}" for k, f in step.items() if f.passed is False)
            stalls.append(f"design {name}: the step once more: it failed ({failed}) with the host {stall:.0f} "
                          f"samples late in a row (the design tolerates {tolerated}); that attempt's folder kept "
                          f"beside it ({out.name}.attempt<k>)")
        kept.append(f"{out.name}/bag")
        figures.update({f"{name}.{k}": v for k, v in step.items()})
    outcome = StageOutcome.judged("acceptance", figures, kept)
    if stalls:
        outcome.reason = "; ".join(filter(None, [outcome.reason, *stalls]))
    return drawn(outcome)
