"""What the stages' recorder costs the loop: commissioning's stage-3 graph with every rig topic recorded (the
previous version, the baseline) and with what the stage reads (``commission_stages.PLANT_TOPICS``), alternating.

    python bench/stage_recording.py [--runs 4] [--hold 5]      (after `source scripts/env.sh`; a private domain)

Each run starts the stage's graph on the emulated target (free-running at 1 kHz), arms the robust default
through the loop-health gate, holds the shaft ``--hold`` s and reads the hardware plant's loop figures over its
last 2 s: the delay the target acted with (p99, share beyond the tolerated 2 samples) and the delay until the
plant's I/O thread read a datagram (p99), with the steal of the run, and the largest eccentricity of the held
shaft from its bag (with no load and no sensor noise the emulated shaft stays at the centre: a run away shows,
a small disturbance does not). Prints each run, the means and their ratios (plant topics over every topic),
and the load average before and after.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np
from hb_bag.bag import STATE, read_series, unique_by_stamp
from hb_bringup.config_files import hardware_files
from hb_common import topics
from hb_core.cpu_steal import cpu_times, steal_share
from hb_experiments.commission_stages import PLANT_TOPICS, StageGraph
from hb_experiments.commissioning import PlantTripped

SETS = {"every topic": topics.RIG_TOPICS + (topics.DIAGNOSTICS,), "plant topics": PLANT_TOPICS}
FIGURES = {"delay p99 (samples)": "loop_delay_p99_samples", "beyond tolerated": "loop_delay_excess_share",
           "read p99 (us)": "receive_delay_p99_us"}


def one_run(out: Path, record: tuple[str, ...], hold: float) -> dict[str, float]:
    before = cpu_times()
    with StageGraph(out, hardware_files(out), plant="hardware", timing_mode="realtime", timeout=120.0,
                    record_topics=record, plant_parameters={"load_profile": "none", "duration": hold},
                    experiment={"kind": "bench", "bench": "stage_recording"}) as graph:
        graph.start()
        graph.wait_complete(round(hold * 1000))
        host = dict(graph.monitor.status["/hardware_plant"])
    after = cpu_times()
    figures = {name: float(host[key]) for name, key in FIGURES.items()}
    figures["steal"] = steal_share(before, after) if before and after else float("nan")
    state = unique_by_stamp(read_series(out / "bag")[STATE])
    figures["peak eccentricity (um)"] = float(np.hypot(state.values[:, 0], state.values[:, 2]).max()) * 1e6
    return figures


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--hold", type=float, default=5.0, help="s the shaft is held armed in each run")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()}")
    results: dict[str, list[dict[str, float]]] = {name: [] for name in SETS}
    refused = dict.fromkeys(SETS, 0)
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            for name, record in SETS.items():
                try:
                    r = one_run(Path(tmp) / f"{k}_{name.replace(' ', '_')}", record, args.hold)
                except PlantTripped as err:         # the gate refused, or the plant tripped: a figure too
                    print(f"{name:12s} run {k}: {err}", flush=True)
                    refused[name] += 1
                    continue
                results[name].append(r)
                print(f"{name:12s} run {k}: " + ", ".join(f"{key} {v:.4g}" for key, v in r.items()), flush=True)
    if not all(results.values()):
        raise SystemExit(f"no run armed with one of the sets: refused or tripped {refused}")
    mean = {name: {key: float(np.mean([r[key] for r in rs])) for key in rs[0]} for name, rs in results.items()}
    for name, m in mean.items():
        print(f"{name:12s} mean of {len(results[name])} armed runs ({refused[name]} refused or tripped): "
              + ", ".join(f"{key} {v:.4g}" for key, v in m.items()))
    plant, every = mean["plant topics"], mean["every topic"]
    print("ratio plant topics / every topic: " + ", ".join(
        f"{key} {plant[key] / every[key]:.2f}" for key in FIGURES if every[key] > 0))
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
