"""Real-time mode: per-cycle latency from the plant's state publish to the voltage command for it
reaching the plant, and the share of cycles answered within the 1 ms period.

    make bench
    python bench/realtime_latency.py [--duration 30]    (after `source scripts/env.sh`)

The plant runs its steady-clock 1 kHz loop with absolute deadlines; controller and
valve driver run on wall time. The plant measures every cycle itself (``timing.CycleTimer``)
and reports the figures on /diagnostics, which this script reads at the end.
Target: p99 <= 1 ms and >= 99.9 % of cycles on time.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from hb_experiments.graph_run import RigGraph
from hb_bringup.config_files import step_load_files


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0, help="seconds of real-time loop")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        with RigGraph(Path(tmp), step_load_files(), plant_parameters={"duration": args.duration},
                      record=False, timing_mode="realtime", timeout=args.duration + 120.0) as graph:
            graph.start()
            graph.wait_complete(round(args.duration * 1e3))
            # the plant's last diagnostics after completion hold the whole run's figures
            graph.spin_until(lambda: "latency_p99_us" in graph.monitor.status.get("/sim_plant", {})
                             and graph.monitor.value("/sim_plant", "complete") == "True",
                             "reading the plant's timing figures")
            s = graph.monitor.status["/sim_plant"]
    cycles, answered = int(s["cycles"]), int(s["answered"])
    print(f"real-time loop, {args.duration:g} s at 1 kHz: {cycles} cycles, {s['missed_deadlines']} missed deadlines, "
          f"{answered} answered")
    print(f"latency state publish -> voltage at plant: p50 {float(s['latency_p50_us']):.0f} us, "
          f"p99 {float(s['latency_p99_us']):.0f} us, max {float(s['latency_max_us']):.0f} us")
    share = float(s["on_time_share"])
    print(f"cycles answered within the 1 ms period: {100 * share:.3f} %  "
          f"(target p99 <= 1000 us: {'met' if float(s['latency_p99_us']) <= 1000 else 'NOT met'}; "
          f">= 99.9 % on time: {'met' if share >= 0.999 else 'NOT met'})")


if __name__ == "__main__":
    main()
