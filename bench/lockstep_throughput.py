"""Lockstep throughput: steps per second through the DDS graph, and the same loop in-process.

    make bench                     # all benchmarks
    python bench/lockstep_throughput.py [--steps 5000]   (after `source scripts/env.sh`)

Prints steps/s of (a) the in-process loop of the same core objects, (b) the three node
processes over DDS without the recorder, (c) with the bag recorder, and the ratios.
Target: >= 1,000 steps/s through the graph.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from hb_experiments.graph_run import run_graph
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import step_load_files


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    files, n = step_load_files(), args.steps
    plant = {"duration": n * 1e-3}

    t0 = time.perf_counter()
    run_in_process(files, n, duration=n * 1e-3)
    in_process = n / (time.perf_counter() - t0)
    print(f"in-process loop:            {in_process:8.0f} steps/s")
    with tempfile.TemporaryDirectory() as tmp:
        for record in (False, True):
            rates = []
            for i in range(args.repeats):
                r = run_graph(Path(tmp) / f"run{record:d}{i}", files, n, plant_parameters=plant, record=record)
                rates.append(n / r.wall_time)
            best, label = max(rates), "DDS graph + recorder:" if record else "DDS graph, no recorder:"
            print(f"{label:27s} {best:8.0f} steps/s (best of {args.repeats}: "
                  f"{', '.join(f'{x:.0f}' for x in rates)}); graph / in-process = {best / in_process:.3f}; "
                  f"target 1000 steps/s: {'met' if best >= 1000 else 'NOT met'}")


if __name__ == "__main__":
    main()
