"""How often a valve stage's held voltages are ambiguous, and whether they come in the 5 ms pattern: commissioning's
stage-2 deployment (the robust default armed on the emulated target, free-running at 1 kHz, the hardware plant
publishing ``/rig/held_voltage``, the stage's topics recorded), held ``--hold`` s per run, ``--runs`` times.

    python bench/held_voltage_timing.py [--runs 5] [--hold 10]      (after `source scripts/env.sh`; a private domain)

Per run, from its bag: the share of samples whose command was sent less than ``target_grid.AMBIGUOUS`` before
the sample arrived (a stage-2 window leaves out each of these and the ``MASK_AFTER`` after it), the
correlation of those flags 1 and 5 samples apart, and the share of them at the most common position of the
host clock's 5 ms; with the emulated target's share of cycles answered in time and the plant's p99 of
reading a datagram. A run whose lag-5 correlation exceeds ``FIVE_MS_PATTERN`` is counted as in the 5 ms
pattern: one command in five late, every 5 ms (what an executor timer at 200 Hz did, docs/realtime.md,
"Executor timers"). Prints each run, the counts, and the load average before and after.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np
import yaml
from hb_bag.bag import HELD, read_series
from hb_bringup.config_files import hardware_files
from hb_common import topics
from hb_experiments.commission_stages import PLANT_TOPICS, StageGraph
from hb_experiments.target_grid import AMBIGUOUS

FIVE_MS_PATTERN = 0.15
"""lag-5 correlation of the ambiguous flags above which a run is in the 5 ms pattern (runs out of it: -0.01
to 0.07 here, in it: 0.17 to 0.38)"""


def _lag(flags: np.ndarray, k: int) -> float:
    return float(np.corrcoef(flags[:-k], flags[k:])[0, 1]) if flags.any() else 0.0


def one_run(out: Path, hold: float) -> dict[str, float]:
    out.mkdir(parents=True)
    held = out / "held_voltage.yaml"
    held.write_text(yaml.safe_dump({"hardware_plant": {"ros__parameters": {"publish_held_voltage": True}}}))
    with StageGraph(out / "run", [*hardware_files(out), held], plant="hardware", timing_mode="realtime",
                    timeout=hold + 120.0, record_topics=PLANT_TOPICS + (topics.HELD_VOLTAGE,),
                    plant_parameters={"load_profile": "none", "duration": hold},
                    experiment={"kind": "bench", "bench": "held_voltage_timing"}) as graph:
        graph.start()
        graph.wait_complete(round(hold * 1000))
        graph.spin_until(lambda: "on_time_share" in graph.monitor.status.get("/rig_emulator", {}),
                         "reading the target's figures")
        target, host = dict(graph.monitor.status["/rig_emulator"]), dict(graph.monitor.status["/hardware_plant"])
    series = read_series(out / "run" / "bag")[HELD]
    order = np.argsort(series.values[:, 4], kind="stable")
    margin, stamps = series.values[order, 5], series.stamp[order]
    ambiguous = (margin >= 0.0) & (margin < AMBIGUOUS)
    phases = np.bincount(np.round(stamps[ambiguous] * 1e3).astype(np.int64) % 5, minlength=5)
    return {"ambiguous": float(ambiguous.mean()), "lag 1": _lag(ambiguous, 1), "lag 5": _lag(ambiguous, 5),
            "top phase": float(phases.max() / max(1, phases.sum())),
            "target in time": float(target["on_time_share"]), "read p99 (us)": float(host["receive_delay_p99_us"])}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--hold", type=float, default=10.0, help="s the shaft is held armed in each run")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()}")
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            r = one_run(Path(tmp) / str(k), args.hold)
            runs.append(r)
            print(f"run {k}: " + ", ".join(f"{key} {v:.3g}" for key, v in r.items()), flush=True)
    in_pattern = sum(r["lag 5"] > FIVE_MS_PATTERN for r in runs)
    ambiguous = [r["ambiguous"] for r in runs]
    print(f"{in_pattern} of {len(runs)} runs in the 5 ms pattern; ambiguous share median {np.median(ambiguous):.3f}, "
          f"max {max(ambiguous):.3f}")
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
