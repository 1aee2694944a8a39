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
from hb_bag.bag import Series, read_series, unique_by_stamp
from hb_common import topics
from hb_core.param_files import node_parameters
from hb_plant.hardware_config import HARDWARE_PLANT_PARAMETERS

from hb_experiments.commissioning import StageOutcome
from hb_experiments.graph_hardware import ARM_PATIENCE
from hb_experiments.graph_run import RigGraph
from hb_experiments.sensor_check import LoopFigures, SensorLimits, SensorRecord, check_sensors

__all__ = ["SENSOR_WATCH", "sensor_record", "sensor_stage"]

SENSOR_WATCH = 2.0
"""s the lifted shaft is watched in stage 1 (the loop-health gate needs 1 s of history to judge)"""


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
    out = folder / "1_sensors"
    with RigGraph(out, files, plant="hardware", timing_mode="realtime", timeout=timeout,
                  plant_parameters=dict(target_parameters or {}),
                  experiment={"kind": "commissioning", "stage": "sensors", "watch_s": watch}) as graph:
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
                       host["arming_refusal"])
    record = sensor_record(out / "bag", p["bias_pressure"], p["control_period"], loop)
    outcome = check_sensors(record, limits or SensorLimits())
    outcome.files = ["1_sensors/bag"]
    return outcome
