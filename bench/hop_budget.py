"""Where each hop of the control path spends its time, beside a bare baseline's: one run, one clock.

    python bench/hop_budget.py [--duration 15] [--rows chain,hardware] [--idle held|free]
    (after `source scripts/env.sh`)

Every row runs ``--duration`` s at 1 kHz with every process under ``chrt -f 50``, one after the other.

- The chain: the bare rclpy ring (bench/support/ring_baseline.py, three processes), then the
  project's graph (sim_plant in real time, sfc_controller, valve_driver: one process each) with the
  rig messages converted by ``hb_core.rig_cdr`` (``hb_common.rig_wire``), and again by rclpy
  (``HB_RIG_CDR=rclpy``, the previous encoding). Every process stamps each message's steps on
  ``CLOCK_MONOTONIC`` (the project's nodes with ``HB_HOP_TRACE``, ``hb_common.hop_trace``; the
  ring's relays the same way): arrived (the executor woke and took it), deserialised, the next
  publish called, serialised, sent. The table joins them by sample
  (``hb_core.hop_budget.stage_table``) for each hop: transport, wake-up and take; deserialise; the
  node's work; serialise; send. The ring's relays do no work, so their rows are what a hop costs
  with no project code. The controller's "work" row includes waiting for the load of the same
  sample when it comes after the state (load feedforward pairs the two).
- The hardware path composed (hardware_plant, sfc_controller, valve_driver in one process) against
  the free-running emulated target, beside the bare UDP round trip with 250 µs of host work
  (bench/support/udp_baseline.py). The host's stages run from the measurement datagram in the
  kernel (its arrival stamp) to the command datagram's ``sendto``: read, decoded, the state
  published, each node's work between the in-process hand-overs, the command sent
  (``hb_core.hop_budget.hardware_stage_table``).

The stamps themselves cost a few microseconds a message, so each traced run's own end-to-end
figures are printed with it.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from hb_bringup.config_files import hardware_files, step_load_files
from hb_common import hop_trace, rig_wire, topics
from hb_core.hop_budget import format_table, hardware_stage_table, load_logs, stage_table
from hb_experiments.graph_run import RigGraph

sys.path.insert(0, str(Path(__file__).resolve().parent / "support"))
from machine_state import add_idle_option, hold_for_run  # bench/ is no package: support/ on the path
from ring_baseline import TOPICS, run_ring
from udp_baseline import HOST_WORK_US, run_udp

RT = ["chrt", "-f", "50"]
GRAPH_CHAIN = (("sim_plant", "/" + topics.STATE), ("sfc_controller", "/" + topics.PRESSURE_COMMAND),
               ("valve_driver", "/" + topics.VOLTAGE_COMMAND))
HARDWARE_CHAIN = (("hardware_plant", "/" + topics.STATE), *GRAPH_CHAIN[1:])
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


def traced_hardware_path(duration: float, folder: Path) -> tuple[dict[str, str], dict[str, str]]:
    """The hardware path composed against the free-running emulated target, traced: (target's, host's) figures."""
    env = dict(os.environ, **{hop_trace.ENVIRONMENT: str(folder)})
    files = hardware_files(folder / "config")      # ports of their own
    with RigGraph(folder / "run", files, plant_parameters={"duration": duration}, record=False,
                  timing_mode="realtime", plant="hardware", composed=True, prefix=RT, env=env,
                  timeout=duration + 120.0) as graph:
        graph.start()
        graph.wait_complete(round(duration * 1e3))
        graph.spin_until(lambda: "latency_p99_us" in graph.monitor.status.get("/rig_emulator", {}),
                         "reading the target's figures")
        return dict(graph.monitor.status["/rig_emulator"]), dict(graph.monitor.status["/hardware_plant"])


def chain_rows(duration: float, tmp: Path) -> None:
    folders = {name: tmp / name for name in ("ring", "struct", "rclpy")}
    for folder in folders.values():
        folder.mkdir()
    ring = run_ring("three_rt", duration, trace=folders["ring"])
    print(f"bare ring, traced: p50 {ring['p50_us']:.0f} us, p99 {ring['p99_us']:.0f} us, "
          f"{100 * ring['on_time']:.2f} % within 1 ms; load average {os.getloadavg()[0]:.2f}", flush=True)
    for conversion, label in (("struct", "hb_core.rig_cdr"), ("rclpy", "rclpy's, the previous encoding")):
        plant = traced_graph(duration, folders[conversion], conversion)
        print(f"hbrig graph, traced, messages converted by {label}: p50 {plant['latency_p50_us']} us, "
              f"p99 {plant['latency_p99_us']} us, {100 * float(plant['on_time_share']):.2f} % within 1 ms; "
              f"load average {os.getloadavg()[0]:.2f}", flush=True)
    ring_stages = stage_table(load_logs(folders["ring"]), RING_CHAIN)
    graph_stages = stage_table(load_logs(folders["struct"]), GRAPH_CHAIN)
    previous = stage_table(load_logs(folders["rclpy"]), GRAPH_CHAIN)
    print("three processes under chrt -f 50:")
    print(format_table(graph_stages, [("previous encoding", previous), ("bare ring", ring_stages)]))


def hardware_rows(duration: float, tmp: Path) -> None:
    udp = run_udp(duration, HOST_WORK_US)
    print(f"bare UDP round trip, chrt -f 50, host work {HOST_WORK_US:g} us: p50 {udp['p50_us']:.0f} us, p99 "
          f"{udp['p99_us']:.0f} us, {100 * udp['on_time']:.2f} % within 1 ms; load average "
          f"{os.getloadavg()[0]:.2f}", flush=True)
    folder = tmp / "hardware"
    folder.mkdir()
    target, host = traced_hardware_path(duration, folder)
    print(f"hardware path composed, traced (target side): p50 {target['latency_p50_us']} us, p99 "
          f"{target['latency_p99_us']} us, {100 * float(target['on_time_share']):.2f} % within 1 ms; host side p50 "
          f"{host['latency_p50_us']} us, p99 {host['latency_p99_us']} us; load average {os.getloadavg()[0]:.2f}")
    print("hardware path composed, the host's stages:")
    print(format_table(hardware_stage_table(load_logs(folder), "hardware_plant", HARDWARE_CHAIN)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=15.0, help="seconds of each row")
    parser.add_argument("--rows", default="chain,hardware", help="which groups to run (chain,hardware)")
    add_idle_option(parser)
    args = parser.parse_args()
    hold = hold_for_run(args.idle, "hop_budget")
    print(f"hop budget at 1 kHz, every process under chrt -f 50, {args.duration:g} s per row; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}; CPU wake-up latency "
          f"{hold.values()['cpu_wakeup_latency']}")
    with tempfile.TemporaryDirectory() as tmp:
        if "chain" in args.rows.split(","):
            chain_rows(args.duration, Path(tmp))
        if "hardware" in args.rows.split(","):
            hardware_rows(args.duration, Path(tmp))
    print(f"load average at end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
