"""Real time at 1 kHz: the project's loop beside the bare rclpy ring, in one invocation.

    python bench/realtime_loop.py [--duration 60] [--soak-minutes 10]   (after `source scripts/env.sh`)
    make bench-realtime                                                 # the same, quiet-machine run

Rows, each ``--duration`` seconds at 1 kHz, one after the other on this machine:

- the bare rclpy ring (bench/support/ring_baseline.py): three processes; three under ``chrt -f 50``;
  one process, one EventsExecutor; three under ``chrt -f 50`` with the rig's messages (``--shape rig``:
  a load before each state and a pressure after it, no project code), so that the graph's ratio to it
  is the project's code alone, against the same messages (printed beside the issue's ratio);
- the project's graph (sim_plant in real time, sfc_controller, valve_driver): three processes;
  three under ``chrt -f 50``, with the rig messages converted by ``hb_core.rig_cdr`` and by rclpy
  (``HB_RIG_CDR=rclpy``: the previous encoding); composed (``rig_container``); composed under
  ``chrt -f 50``;
- the bare UDP round trip (bench/support/udp_baseline.py): a 1 kHz Python "target" and a Python
  "host" answering each datagram, no rclpy, both under ``chrt -f 50``; the host's answer at once,
  then after 250 us of pure-Python work (about the hardware path's host side at the median);
- the hardware path: hardware_plant + controller + driver composed, against rig_emulator with
  ``pacing: realtime`` (a free-running target), both under ``chrt -f 50``; then the same with the
  runner's recorder taking every rig topic, as an experiment would.

The other rows run without a recorder: nothing outside the rig reads its topics.

For each: latency from the state publish (hardware path: the measurement datagram leaving the
target) to the voltage answering it arriving (p50/p99/max), the share of cycles answered
within the 1 ms period, missed deadlines of the loop, the share of CPU time the hypervisor took
during the row (``steal`` in /proc/stat: on a virtual machine it stalls a loop whatever its
priority) and the 1-minute load average when the row ended. The graph rows also give their p99
as a ratio to the bare ring's in the same mode, the hardware rows to the bare UDP round trip's
with the host's work.
The whole run holds ``/dev/cpu_dma_latency`` at 0 (no core sleeps deeper than polling; ``--idle free``:
the cores may idle, as in the runs before 2026-12-25), so the baselines wake as fast as the project's
real-time processes, which hold it themselves (bench/support/machine_state.py).
With ``--soak-minutes``, a last row runs the composed rig with the recorder that long and
prints messages lost in the bag and the container's resident-memory growth from minute 1.
Targets (issue 26), each a ratio to a baseline of the same run, printed at the end; the exit status is 1
when one is missed (a benchmark's verdict, not a test): three processes under chrt, p99 <= 1.5x the bare
three-process ring's under chrt and within 1 point of its share within the period; the hardware path
composed, p99 <= 1.3x the bare UDP round trip's with the host's work and within 0.1 point of its share;
with the recorder, within 0.5 point of its own share without. Timing figures: run on a quiet machine.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from hb_bringup.config_files import hardware_files, step_load_files
from hb_common import rig_wire, topics
from hb_core.cpu_steal import cpu_times, steal_share
from hb_experiments.graph_run import RUNNER_PRIORITY, RigGraph

sys.path.insert(0, str(Path(__file__).resolve().parent / "support"))
from machine_state import add_idle_option, hold_for_run  # bench/ is no package: support/ on the path
from ring_baseline import run_ring
from targets import Target, exit_status, report
from udp_baseline import HOST_WORK_US, run_udp

RT = ["chrt", "-f", "50"]




def _row(name: str, f: dict[str, float], since: list[int], baseline_p99: float | None = None,
         baseline: str = "ring") -> None:
    ratio = f" ({f['p99_us'] / baseline_p99:.2f}x {baseline})" if baseline_p99 else ""
    print(f"| {name} | {f['p50_us']:.0f} | {f['p99_us']:.0f}{ratio} | {f['max_us']:.0f} | "
          f"{100 * f['on_time']:.2f} | {f['missed']} | {100 * steal_share(since, cpu_times()):.2f} | "
          f"{os.getloadavg()[0]:.2f} |", flush=True)


def _plant_figures(s: dict[str, str]) -> dict[str, float]:
    return {"p50_us": float(s["latency_p50_us"]), "p99_us": float(s["latency_p99_us"]),
            "max_us": float(s["latency_max_us"]), "on_time": float(s["on_time_share"]),
            "missed": int(s["missed_deadlines"]), "cycles": int(s["cycles"])}


def sim_graph(duration: float, composed: bool, prefix: list[str],
              env: dict[str, str] | None = None) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        with RigGraph(Path(tmp), step_load_files(), plant_parameters={"duration": duration}, record=False,
                      timing_mode="realtime", timeout=duration + 120.0, composed=composed, prefix=prefix,
                      env=env) as graph:
            graph.start()
            graph.wait_complete(round(duration * 1e3))
            graph.spin_until(lambda: "latency_p99_us" in graph.monitor.status.get("/sim_plant", {}),
                             "reading the plant's timing figures")
            return _plant_figures(graph.monitor.status["/sim_plant"])


def hardware_path(duration: float, prefix: list[str], record: bool = False) -> tuple[dict[str, float], dict[str, str]]:
    """The hardware row; with ``record``, the runner's recorder takes every rig topic (the runner then at
    ``RUNNER_PRIORITY``, as in the soak: at normal priority beside the real-time rig it falls behind)."""
    with tempfile.TemporaryDirectory() as tmp:
        files = hardware_files(Path(tmp))     # ports of their own: another run's target may be on the defaults
        with RigGraph(Path(tmp) / "run", files, plant_parameters={"duration": duration}, record=record,
                      timing_mode="realtime", plant="hardware", composed=True, prefix=prefix,
                      timeout=duration + 120.0, runner_priority=RUNNER_PRIORITY if record else 0) as graph:
            graph.start()
            graph.wait_complete(round(duration * 1e3))
            graph.spin_until(lambda: "latency_p99_us" in graph.monitor.status.get("/rig_emulator", {}),
                             "reading the target's figures")
            target = dict(graph.monitor.status["/rig_emulator"])
            host = dict(graph.monitor.status["/hardware_plant"])
    return _plant_figures(target), host


def _rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for {pid}")


def soak(minutes: float, prefix: list[str]) -> None:
    duration = minutes * 60.0
    since = cpu_times()
    with tempfile.TemporaryDirectory() as tmp:
        with RigGraph(Path(tmp), step_load_files(), plant_parameters={"duration": duration}, record=True,
                      timing_mode="realtime", timeout=duration + 300.0, composed=True, prefix=prefix,
                      runner_priority=RUNNER_PRIORITY if prefix else 0) as graph:
            (container,) = [p for p in graph.processes if p.name == "rig_container"]
            pid = container.process.pid     # chrt execs the node: the same pid
            graph.start()
            t0 = time.monotonic()
            graph.spin_until(lambda: time.monotonic() - t0 >= 60.0, "the soak's first minute")
            rss_1 = _rss_kb(pid)
            graph.wait_complete(round(duration * 1e3))
            done_ns = time.time_ns()
            rss_end = _rss_kb(pid)
            monitor, recorder = graph.monitor, graph.recorder
            cmd = monitor.resolve_topic_name(topics.PRESSURE_COMMAND)
            state = monitor.resolve_topic_name(topics.STATE)
            # counts from reports made after the run ended (stamps: system time in real time), else the last
            # commands are missing from the controller's count and the bag looks as if it had more
            graph.spin_until(lambda: all(monitor.stamps.get(n, 0) > done_ns for n in ("/sim_plant", "/sfc_controller")),
                             "reports made after the run ended")
            graph.spin_until(lambda: recorder.counts.get(cmd, 0) >= int(monitor.value("/sfc_controller", "commands"))
                             or time.monotonic() - t0 > duration + 30.0, "the recorder catching up")
            plant = _plant_figures(monitor.status["/sim_plant"])
            commands = int(monitor.value("/sfc_controller", "commands"))
            lost = (plant["cycles"] - recorder.counts.get(state, 0)) + (commands - recorder.counts.get(cmd, 0))
    _row(f"soak, composed + recorder (runner at FIFO {RUNNER_PRIORITY}), {minutes:g} min", plant, since)
    print(f"soak: {lost} messages lost in the bag (states and commands published vs recorded; target 0); "
          f"container RSS {rss_1} kB at minute 1, {rss_end} kB at the end: {100 * (rss_end / rss_1 - 1):+.1f} % "
          f"(target <= 5 %)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of each row")
    parser.add_argument("--soak-minutes", type=float, default=0.0, help="also the composed soak with the recorder")
    parser.add_argument("--rows", default="ring,graph,hardware", help="which groups to run (ring,graph,hardware)")
    add_idle_option(parser)
    args, _ = parser.parse_known_args()
    groups = set(args.rows.split(","))
    hold = hold_for_run(args.idle, "realtime_loop")
    print(f"real-time loop at 1 kHz, {args.duration:g} s per row; load average at start "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}; {os.cpu_count()} cores; CPU wake-up latency "
          f"{hold.values()['cpu_wakeup_latency']} for the whole run")
    print("| row | p50 (us) | p99 (us) | max (us) | within 1 ms (%) | missed deadlines | steal (%) "
          "| load avg (1 min) |")
    print("|---|---|---|---|---|---|---|---|")
    ring: dict[str, float] = {}         # mode -> the bare ring's p99 (us)
    ring_share: dict[str, float] = {}   # mode -> the bare ring's share within the period
    if "ring" in groups:
        for key, mode, shape, label in (
                ("three", "three", "ring", "bare ring, 3 processes"),
                ("three_rt", "three_rt", "ring", "bare ring, 3 processes, chrt -f 50"),
                ("one", "one", "ring", "bare ring, 1 process"),
                ("rig_rt", "three_rt", "rig", "bare ring with the rig's messages, 3 processes, chrt -f 50")):
            since = cpu_times()
            f = run_ring(mode, args.duration, shape=shape)
            ring[key] = f["p99_us"]
            ring_share[key] = f["on_time"]
            _row(label, f, since)
    targets: list[Target] = []
    if "graph" in groups:
        previous = dict(os.environ, **{rig_wire.ENVIRONMENT: "rclpy"})
        for label, composed, prefix, mode, env in (
                ("hbrig graph, 3 processes", False, [], "three", None),
                ("hbrig graph, 3 processes, chrt -f 50", False, RT, "three_rt", None),
                ("hbrig graph, 3 processes, chrt -f 50, previous encoding (rclpy's)", False, RT, "three_rt", previous),
                ("hbrig composed (rig_container)", True, [], "one", None),
                ("hbrig composed, chrt -f 50", True, RT, "one", None)):
            since = cpu_times()
            f = sim_graph(args.duration, composed, prefix, env)
            _row(label, f, since, ring.get(mode))
            if mode == "three_rt" and "rig_rt" in ring and env is None:
                print(f"  the same against the bare ring with the rig's messages: p99 "
                      f"{f['p99_us'] / ring['rig_rt']:.2f}x, within 1 ms "
                      f"{100 * (ring_share['rig_rt'] - f['on_time']):.2f} points below", flush=True)
            if mode == "three_rt" and mode in ring and env is None:
                targets += [Target(label, "p99 / bare ring's (3 processes, chrt)", f["p99_us"] / ring[mode], 1.5),
                            Target(label, "within 1 ms, points below the bare ring's",
                                   100 * (ring_share[mode] - f["on_time"]), 1.0, unit=" pt")]
    if "hardware" in groups:
        udp = {}
        for work in (0.0, HOST_WORK_US):
            since = cpu_times()
            udp[work] = run_udp(args.duration, work)
            _row(f"bare UDP round trip, 2 processes, chrt -f 50, host work {work:g} us", udp[work], since)
        hosts = []
        shares = {}
        for record, label in ((False, ""), (True, " + recorder")):
            since = cpu_times()
            target, host = hardware_path(args.duration, RT, record)
            row = f"hardware path composed{label} vs free-running rig_emulator, chrt -f 50 (target side)"
            _row(row, target, since, udp[HOST_WORK_US]["p99_us"], "bare UDP")
            hosts.append((label, host))
            shares[record] = target["on_time"]
            if not record:
                targets += [Target(row, f"p99 / bare UDP round trip's (host work {HOST_WORK_US:g} us)",
                                   target["p99_us"] / udp[HOST_WORK_US]["p99_us"], 1.3),
                            Target(row, "within 1 ms, points below the bare UDP round trip's",
                                   100 * (udp[HOST_WORK_US]["on_time"] - target["on_time"]), 0.1, unit=" pt")]
            else:
                targets.append(Target(row, "within 1 ms, points below the path without the recorder",
                                      100 * (shares[False] - target["on_time"]), 0.5, unit=" pt"))
        for label, host in hosts:
            print(f"hardware path{label}, host side (sample received -> valve command for it): p50 "
                  f"{host['latency_p50_us']} us, p99 {host['latency_p99_us']} us, max {host['latency_max_us']} us; "
                  f"datagram arrival -> read by the I/O thread: p50 {host.get('receive_delay_p50_us')} us, "
                  f"p99 {host.get('receive_delay_p99_us')} us; {host.get('samples_superseded')} samples superseded")
    if args.soak_minutes:
        soak(args.soak_minutes, RT)
    print(f"load average at end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if targets:
        print("targets (issue 26: ratios to the same run's baselines)")
        print(report(targets))
    sys.exit(exit_status(targets))


if __name__ == "__main__":
    main()
