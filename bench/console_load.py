"""The Foxglove console beside the 1 kHz loop: the loop's real-time figures with and without it.

    python bench/console_load.py [--duration 30] [--repeats 2] [--deployed]   (after `source scripts/env.sh`)

Rows, one after the other on this machine, alternating so that a change of the machine's load
falls on both: the real-time rig graph (sim_plant, sfc_controller, valve_driver as three
processes, or with ``--deployed`` composed under ``chrt -f 50``, the recommended deployment, the
console at normal priority beside it) for ``--duration`` s at 1 kHz, without the console; and with the console and a
WebSocket client connected and subscribed to every channel. For each: the plant's latency from
the state publish to the answering voltage (p50/p99/max), the share of cycles answered within
the period, missed deadlines, the 1-minute load average at the end; with the console also its
CPU share (of one core, from /proc over the run), the messages the client received and the
console's rate-limited and dropped counts. A last pair of rows runs the 1,000-step lockstep
step load with and without the console and client, and prints the largest difference of the
recorded commands (the loop's results must be identical) and each run's wall time.
Target (issue 12): with the console, p99 and on-time share within 10 % of the row without it.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from hb_bag.bag import COMMAND, read_series
from hb_bringup.config_files import step_load_files
from hb_console.client import FoxgloveClient, free_tcp_port
from hb_experiments.processes import real_time_prefix
from hb_experiments.graph_run import RigGraph

TICKS = os.sysconf("SC_CLK_TCK")


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS     # utime + stime


def _subscribe_all(graph: RigGraph, port: int) -> FoxgloveClient:
    client = FoxgloveClient(port)
    client.wait_for(lambda: len(client.channels) >= 8, "the console's channels", graph.spin_until)
    for topic in list(client.channels):
        client.subscribe(topic)
    return client


def realtime_row(duration: float, console: bool, deployed: bool = False) -> dict[str, Any]:
    """One real-time row; ``deployed``: the rig composed under ``chrt -f 50`` (the recommended deployment),
    the console at normal priority beside it, as ``RigGraph`` starts it."""
    port = free_tcp_port()
    with tempfile.TemporaryDirectory() as tmp:
        with RigGraph(Path(tmp), step_load_files(), plant_parameters={"duration": duration}, record=False,
                      timing_mode="realtime", timeout=duration + 120.0, console=console,
                      console_port=port, composed=deployed,
                      prefix=real_time_prefix() if deployed else ()) as graph:
            client = _subscribe_all(graph, port) if console else None
            proc = next((p for p in graph.processes if p.name == "foxglove_server"), None)
            pid = proc.process.pid if proc is not None and proc.process is not None else None
            cpu0 = _cpu_seconds(pid) if pid else 0.0
            graph.start()
            wall0 = os.times().elapsed
            graph.wait_complete(round(duration * 1e3))
            wall = os.times().elapsed - wall0
            cpu = (_cpu_seconds(pid) - cpu0) / wall if pid else None
            graph.spin_until(lambda: "latency_p99_us" in graph.monitor.status.get("/sim_plant", {}),
                             "reading the plant's timing figures")
            s = graph.monitor.status["/sim_plant"]
            out: dict[str, Any] = {
                "p50_us": float(s["latency_p50_us"]), "p99_us": float(s["latency_p99_us"]),
                "max_us": float(s["latency_max_us"]), "on_time": float(s["on_time_share"]),
                "missed": int(s["missed_deadlines"]), "load": os.getloadavg()[0], "cpu": cpu}
            if client is not None:
                graph.spin_until(lambda: "messages_sent" in graph.monitor.status.get("/hb_console", {}),
                                 "the console's report")
                c = graph.monitor.status["/hb_console"]
                out.update(received=client.received(), limited=c["messages_rate_limited"],
                           dropped=c["queue_dropped"])
                client.close()
            return out


def lockstep_commands(console: bool) -> tuple[np.ndarray, float]:
    port = free_tcp_port()
    with tempfile.TemporaryDirectory() as tmp:
        with RigGraph(Path(tmp), step_load_files(), console=console, console_port=port, timeout=240.0) as graph:
            client = _subscribe_all(graph, port) if console else None
            graph.start()
            result = graph.wait_complete(1000)
            if client is not None:
                client.close()
        assert result.bag is not None
        return read_series(result.bag)[COMMAND].values, result.wall_time


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0, help="s at 1 kHz per real-time row")
    parser.add_argument("--repeats", type=int, default=2, help="pairs of rows (without, with)")
    parser.add_argument("--deployed", action="store_true",
                        help="the rig composed under chrt -f 50 (the recommended deployment) instead of 3 processes")
    args = parser.parse_args(argv)
    rig = "composed, chrt -f 50" if args.deployed else "3 processes"
    print(f"console_load: {args.duration:g} s per row, rig {rig}, 1-min load average at start {os.getloadavg()[0]:.2f}")
    print("| row | p50 us | p99 us | max us | on time % | missed | load avg | console CPU % | client msgs | "
          "rate-limited | dropped |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    rows: dict[bool, list[dict[str, Any]]] = {False: [], True: []}
    for i in range(args.repeats):
        for console in (False, True):
            f = realtime_row(args.duration, console, args.deployed)
            rows[console].append(f)
            extra = (f"{100 * f['cpu']:.1f} | {f['received']} | {f['limited']} | {f['dropped']}" if console
                     else "- | - | - | -")
            print(f"| {'with console + client' if console else 'without console'} ({i + 1}) | {f['p50_us']:.0f} | "
                  f"{f['p99_us']:.0f} | {f['max_us']:.0f} | {100 * f['on_time']:.2f} | {f['missed']} | "
                  f"{f['load']:.2f} | {extra} |", flush=True)
    for key in ("p99_us", "on_time"):
        without = np.median([f[key] for f in rows[False]])
        with_ = np.median([f[key] for f in rows[True]])
        change = f" ({100 * (with_ / without - 1):+.1f} %)" if without > 0 else ""
        print(f"median {key}: without {without:.4g}, with {with_:.4g}{change}")
    plain, t_plain = lockstep_commands(False)
    served, t_served = lockstep_commands(True)
    diff = float(np.abs(plain - served).max()) if plain.shape == served.shape else float("inf")
    print(f"lockstep 1000 steps: max |command difference| with/without console = {diff:g} Pa "
          f"(wall {t_plain:.2f} s without, {t_served:.2f} s with); load average {os.getloadavg()[0]:.2f}")
    return 0 if diff == 0.0 else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
