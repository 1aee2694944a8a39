"""Lockstep throughput: steps per second through the DDS graph, and the same loop in-process.

    make bench                     # all benchmarks
    python bench/lockstep_throughput.py [--steps 5000]   (after `source scripts/env.sh`)

Prints steps/s of (a) the in-process loop of the same core objects, (b) the three node
processes over DDS without and with the bag recorder, (c) the three nodes composed in one
process (rig_container) without and with the recorder, the ratios and the load average;
and, as the baseline in the same invocation, (d) the bare rclpy ring paced by its answers
(bench/support/ring_baseline.py --pace answer): the rounds per second a three-hop Python
ring with no project code closes here, in three processes and in one; and (e) the composed
rows with the in-process links off (``HB_IN_PROCESS=off``: each hop over DDS inside the
process), which shows what the links save; and (f) the bare ring shaped like the rig
(``--shape rig``: a load before each state, a pressure and a /clock after it, no project code), so
that the three-process rows' ratio to it is the project's code alone, against the same messages.
Targets (issue 26), ratios to the bare three-process ring of the same run, printed at the end; the exit
status is 1 when one is missed (a benchmark's verdict, not a test): three processes >= 0.9x, three
processes with the recorder >= 0.7x. The absolute figures of issue 9 (2,000 steps/s three processes, 4,000
composed, 1,000 with the recorder) are printed beside each row.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from hb_experiments.graph_run import run_graph
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import step_load_files

sys.path.insert(0, str(Path(__file__).resolve().parent / "support"))
from machine_state import add_idle_option, hold_for_run  # bench/ is no package: support/ on the path
from ring_baseline import run_ring
from targets import Target, exit_status, report

RATIO_TARGETS = {(False, False, "on"): 0.9, (False, True, "on"): 0.7}
"""(composed, record, in-process links) -> the least steps/s as a share of the bare three-process ring's rounds/s"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--ring-duration", type=float, default=10.0, help="seconds of each bare-ring run")
    add_idle_option(parser)
    args = parser.parse_args()
    hold = hold_for_run(args.idle, "lockstep_throughput")
    print(f"CPU wake-up latency {hold.values()['cpu_wakeup_latency']} for the whole run")
    files, n = step_load_files(), args.steps
    plant = {"duration": n * 1e-3}

    t0 = time.perf_counter()
    run_in_process(files, n, duration=n * 1e-3)
    in_process = n / (time.perf_counter() - t0)
    print(f"in-process loop:            {in_process:8.0f} steps/s; load average {os.getloadavg()[0]:.2f}")
    ring = {}
    for key, mode, shape, label in (("three", "three", "ring", "bare ring, 3 processes:"),
                                    ("one", "one", "ring", "bare ring, 1 process:"),
                                    ("rig", "three", "rig", "bare ring, rig's messages:")):
        ring[key] = run_ring(mode, args.ring_duration, pace="answer", shape=shape)["rounds_per_s"]
        print(f"{label:27s} {ring[key]:8.0f} rounds/s (paced by its answers); "
              f"load average {os.getloadavg()[0]:.2f}", flush=True)
    targets: list[Target] = []
    with tempfile.TemporaryDirectory() as tmp:
        for composed, record, links, label, target in (
                (False, False, "on", "3 processes, no recorder:", 2000),
                (False, True, "on", "3 processes + recorder:", 1000),
                (True, False, "on", "composed, no recorder:", 4000),
                (True, True, "on", "composed + recorder:", 1000),
                (True, False, "off", "composed, links off:", 4000),
                (True, True, "off", "composed + rec, links off:", 1000)):
            rates = []
            for i in range(args.repeats):
                r = run_graph(Path(tmp) / f"run{composed:d}{record:d}{links}{i}", files, n, plant_parameters=plant,
                              record=record, composed=composed, env=dict(os.environ, HB_IN_PROCESS=links))
                rates.append(n / r.wall_time)
            best = max(rates)
            baseline = ring["one" if composed else "three"]
            shaped = "" if composed else f"graph / bare ring with the rig's messages = {best / ring['rig']:.2f}; "
            print(f"{label:27s} {best:8.0f} steps/s (best of {args.repeats}: "
                  f"{', '.join(f'{x:.0f}' for x in rates)}); graph / in-process = {best / in_process:.3f}; "
                  f"graph / bare ring = {best / baseline:.2f}; {shaped}"
                  f"target {target} steps/s: {'met' if best >= target else 'NOT met'}; "
                  f"load average {os.getloadavg()[0]:.2f}", flush=True)
            if (composed, record, links) in RATIO_TARGETS:
                targets.append(Target(f"lockstep, {label.rstrip(':')}", "steps/s / bare 3-process ring's rounds/s",
                                      best / ring["three"], RATIO_TARGETS[composed, record, links], at_most=False))
    print("targets (issue 26: ratios to the same run's baselines)")
    print(report(targets))
    sys.exit(exit_status(targets))

if __name__ == "__main__":
    main()
