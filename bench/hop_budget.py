"""Where each hop of the three-process chain spends its time, beside the bare rclpy ring's: one run, one clock.

    python bench/hop_budget.py [--duration 15] [--idle held|free]   (after `source scripts/env.sh`)

Three rows, each ``--duration`` s at 1 kHz with every process under ``chrt -f 50``, one after the other:
the bare rclpy ring (bench/support/ring_baseline.py, three processes), and the project's graph
(sim_plant in real time, sfc_controller, valve_driver: one process each) with the rig messages
converted by ``hb_core.rig_cdr`` (``hb_common.rig_wire``) and by rclpy (``HB_RIG_CDR=rclpy``, the
previous encoding). In both, every process
stamps each message's steps on ``CLOCK_MONOTONIC`` (the project's nodes with ``HB_HOP_TRACE``,
``hb_common.hop_trace``; the ring's relays the same way): arrived (the executor woke and took it),
deserialised, the next publish called, serialised, sent. The table joins them by sample
(``hb_core.hop_budget.stage_table``) for each hop: transport, wake-up and take; deserialise; the
node's work; serialise; send. The ring's relays do no work, so their rows are what a hop costs
with no project code. The stamps themselves cost a few microseconds a message, so each traced
run's own end-to-end figures are printed with it. The controller's "work" row includes waiting for
the load of the same sample when it comes after the state (load feedforward pairs the two).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from hb_bringup.config_files import step_load_files
from hb_common import hop_trace, rig_wire, topics
from hb_core.hop_budget import format_table, load_logs, stage_table
from hb_experiments.graph_run import RigGraph

sys.path.insert(0, str(Path(__file__).resolve().parent / "support"))
from machine_state import add_idle_option, hold_for_run  # bench/ is no package: support/ on the path
from ring_baseline import TOPICS, run_ring

RT = ["chrt", "-f", "50"]
GRAPH_CHAIN = (("sim_plant", "/" + topics.STATE), ("sfc_controller", "/" + topics.PRESSURE_COMMAND),
               ("valve_driver", "/" + topics.VOLTAGE_COMMAND))
RING_CHAIN = (("ring plant", "/" + TOPICS[0]), ("relay 0", "/" + TOPICS[1]), ("relay 1", "/" + TOPICS[2]))


def traced_graph(duration: float, folder: Path, conversion: str) -> dict[str, str]:
    env = dict(os.environ, **{hop_trace.ENVIRONMENT: str(folder), rig_wire.ENVIRONMENT: conversion})
    with RigGraph(folder / "run", step_load_files(), plant_parameters={"duration": duration}, record=False,
                  timing_mode="realtime", timeout=duration + 120.0, composed=False, prefix=RT, env=env) as graph:
        graph.start()
        graph.wait_complete(round(duration * 1e3))
        graph.spin_until(lambda: "latency_p99_us" in graph.monitor.status.get("/sim_plant", {}),
                         "reading the plant's timing figures")
        return dict(graph.monitor.status["/sim_plant"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=15.0, help="seconds of each row")
    add_idle_option(parser)
    args = parser.parse_args()
    hold = hold_for_run(args.idle, "hop_budget")
    print(f"hop budget, three processes under chrt -f 50 at 1 kHz, {args.duration:g} s per row; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}; CPU wake-up latency "
          f"{hold.values()['cpu_wakeup_latency']}")
    with tempfile.TemporaryDirectory() as tmp:
        folders = {name: Path(tmp) / name for name in ("ring", "struct", "rclpy")}
        for folder in folders.values():
            folder.mkdir()
        ring = run_ring("three_rt", args.duration, trace=folders["ring"])
        print(f"bare ring, traced: p50 {ring['p50_us']:.0f} us, p99 {ring['p99_us']:.0f} us, "
              f"{100 * ring['on_time']:.2f} % within 1 ms; load average {os.getloadavg()[0]:.2f}", flush=True)
        for conversion, label in (("struct", "hb_core.rig_cdr"), ("rclpy", "rclpy's, the previous encoding")):
            plant = traced_graph(args.duration, folders[conversion], conversion)
            print(f"hbrig graph, traced, messages converted by {label}: p50 {plant['latency_p50_us']} us, "
                  f"p99 {plant['latency_p99_us']} us, {100 * float(plant['on_time_share']):.2f} % within 1 ms; "
                  f"load average {os.getloadavg()[0]:.2f}", flush=True)
        ring_stages = stage_table(load_logs(folders["ring"]), RING_CHAIN)
        graph_stages = stage_table(load_logs(folders["struct"]), GRAPH_CHAIN)
        previous = stage_table(load_logs(folders["rclpy"]), GRAPH_CHAIN)
    print(format_table(graph_stages, [("previous encoding", previous), ("bare ring", ring_stages)]))
    print(f"load average at end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
