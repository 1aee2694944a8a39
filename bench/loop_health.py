"""The loop-health gate's figures for each deployment of the hardware path, against the free-running target.

    python bench/loop_health.py [--watch 5] [--hold 5] [--load]    (after `source scripts/env.sh`)

For each deployment (composed or one process per node; real-time threads at SCHED_FIFO 50
or normal priority), the emulated I/O target free-running at 1 kHz (``pacing: realtime``,
one sample of delay when the host answers in time) on a core of its own at SCHED_FIFO 50,
the host's nodes on the other core: the gate watches the configured loop for ``--watch``
s, then the runner asks to arm. Printed per row: the loop's delay the gate measured
(p50 / p99 / max, samples), the share beyond the design's tolerated delay, the worst 50 ms
window's share, and the verdict: refused (with the gate's reason) or armed; once armed,
``--hold`` s more, and whether the gate tripped meanwhile. ``--load`` adds two busy
processes at normal priority on the host's core. No target: this prints figures.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml
from ament_index_python.packages import get_package_share_directory
from hb_experiments.graph_run import RigGraph, RunFailed
from hb_experiments.processes import real_time_prefix
from hb_plant.io_link import free_udp_ports

HOST_CPU, TARGET_CPU = "0", "1"
RIG = ("hardware_plant", "sfc_controller", "valve_driver")
DEPLOYMENTS = (("composed, FIFO 50 (default)", True, 50), ("composed, normal priority", True, 0),
               ("3 processes, FIFO 50", False, 50), ("3 processes, normal priority", False, 0))
KEYS = ("loop_delay_p50_samples", "loop_delay_p99_samples", "loop_delay_max_samples", "loop_delay_excess_share",
        "loop_delay_worst_window_share", "tolerated_delay_samples")


def files(out: Path) -> list[Path]:
    share = Path(get_package_share_directory("hb_bringup")) / "config"
    host_port, target_port = free_udp_ports(2)
    run = out / "ports.yaml"
    def pin() -> dict[str, list[int]]:     # a new list each time: the ROS parameter parser refuses YAML aliases
        return {"cpu_affinity": [int(HOST_CPU)]}
    run.write_text(yaml.safe_dump({
        "hardware_plant": {"ros__parameters": {"local_port": host_port, "target_port": target_port,
                                               "target_source_port": target_port, **pin()}},
        "sfc_controller": {"ros__parameters": pin()}, "valve_driver": {"ros__parameters": pin()},
        "rig_emulator": {"ros__parameters": {"host_port": host_port, "local_port": target_port}}}))
    return [share / "rig.yaml", share / "hardware.yaml", run]


def row(name: str, composed: bool, priority: int, args: argparse.Namespace, out: Path) -> str:
    target = [*real_time_prefix(), "taskset", "-c", TARGET_CPU]
    node_prefix = {"rig_emulator": target}
    if not composed:        # the host's processes on their core (composed: the real-time threads, cpu_affinity)
        node_prefix.update({exe: ["taskset", "-c", HOST_CPU] for exe in RIG})
    hogs = [subprocess.Popen(["taskset", "-c", HOST_CPU, sys.executable, "-c", "while True: pass"])
            for _ in range(2 if args.load else 0)]
    verdict, figures, tripped = "", {}, "-"
    try:
        with RigGraph(out / "run", files(out), plant_parameters={"duration": 3600.0, "load_profile": "none"},
                      timing_mode="realtime", plant="hardware", composed=composed, thread_priority=priority,
                      node_prefix=node_prefix, record=False, timeout=120.0 + args.watch + args.hold) as graph:
            watch_until = time.monotonic() + args.watch
            graph.spin_until(lambda: time.monotonic() > watch_until, "watching the configured loop")
            status = graph.monitor.status
            try:
                graph.start()
                verdict = "armed"
                hold_until = time.monotonic() + args.hold
                graph.spin_until(lambda: time.monotonic() > hold_until
                                 or status["/hardware_plant"].get("lifecycle_state") == "inactive", "holding")
                if status["/hardware_plant"].get("lifecycle_state") == "inactive":
                    tripped = status["/hardware_plant"].get("fault", "?")
            except RunFailed as err:
                verdict = "refused" if "refused" in str(err) else f"failed: {str(err)[:120]}"
            figures = dict(status.get("/hardware_plant", {}))
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    cells = " | ".join(figures.get(k, "-") for k in KEYS)
    reason = figures.get("arming_refusal", "-") if verdict == "refused" else tripped
    return f"| {name} | {cells} | {verdict} | {reason[:160]} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--watch", type=float, default=5.0, help="s the gate watches the configured loop first")
    parser.add_argument("--hold", type=float, default=5.0, help="s armed, watching for a trip")
    parser.add_argument("--load", action="store_true", help="two busy processes on the host's core")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()}; load beside the host: {'2 busy' if args.load else 'none'}")
    print("| deployment | delay p50 | p99 | max | share beyond | worst window | tolerated | verdict | reason |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, composed, priority in DEPLOYMENTS:
        with tempfile.TemporaryDirectory() as tmp:
            print(row(name, composed, priority, args, Path(tmp)), flush=True)
    print(f"load average at the end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
