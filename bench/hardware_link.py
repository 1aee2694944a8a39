"""The hardware path in real time: controller + valve driver + hardware_plant + rig emulator at 1 kHz.

    python bench/hardware_link.py [--duration 10] [--trials 10]    (after `source scripts/env.sh`)

1. Loop figures as the emulated I/O target measures them (free-running steady 1 kHz,
   ``pacing: realtime``, no load): latency from a measurement datagram leaving the
   target to the command computed from it arriving back (p50/p99/max), the cycles whose
   applied command did not answer the previous sample (late), and the target loop's own
   missed deadlines; the host's latency (sample published -> valve command for it back).
2. Link loss -> safe outputs: ``trials`` times each, the emulator stops sending (fault
   ``stop``) or corrupts every datagram (``corrupt``); the figure is the time from the
   last intact datagram leaving the target to the first safe (unarmed) command reaching
   it. After each trial the link is restored and the plant activated again.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import yaml
from ament_index_python.packages import get_package_share_directory
from hb_experiments.graph_run import RigGraph, RunFailed
from lifecycle_msgs.msg import Transition
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters


def set_fault(graph: RigGraph, client, fault: str) -> None:
    future = client.call_async(SetParameters.Request(parameters=[ParameterMsg(
        name="fault", value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=fault))]))
    graph.spin_until(future.done, f"setting fault {fault}")


def fresh(graph: RigGraph, node: str) -> dict[str, str]:
    graph.monitor.status.pop(node, None)
    graph.spin_until(lambda: node in graph.monitor.status, f"a fresh report of {node}")
    return graph.monitor.status[node]


def rearm(graph: RigGraph) -> None:
    """Activate the plant until the target applies its voltages (a spontaneous link loss on a
    loaded machine deactivates it again; each is counted in the plant's ``link_losses``)."""
    while fresh(graph, "/rig_emulator")["applying_host_voltages"] != "True":
        plant = fresh(graph, "/hardware_plant")
        if plant["lifecycle_state"] == "inactive" and plant["link_up"] == "True":
            try:
                graph.transition_hardware_plant(Transition.TRANSITION_ACTIVATE, "re-activating /hardware_plant")
            except RunFailed:
                pass        # the link dropped again between the report and the request: retry


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="seconds of free-running 1 kHz loop")
    parser.add_argument("--trials", type=int, default=10, help="link-loss trials per fault")
    args = parser.parse_args()
    share = Path(get_package_share_directory("hb_bringup")) / "config"
    with tempfile.TemporaryDirectory() as tmp:
        extra = Path(tmp) / "bench.yaml"
        extra.write_text(yaml.safe_dump({"rig_emulator": {"ros__parameters": {"load_profile": "none"}}}))
        with RigGraph(Path(tmp) / "run", [share / "rig.yaml", share / "hardware.yaml", extra], record=False,
                      timing_mode="realtime", plant="hardware", timeout=args.duration + 60.0 * (1 + args.trials),
                      plant_parameters={"duration": args.duration}) as graph:
            graph.start()
            graph.wait_complete(round(args.duration * 1e3))
            target, host = fresh(graph, "/rig_emulator"), fresh(graph, "/hardware_plant")
            client = graph.monitor.create_client(SetParameters, "/rig_emulator/set_parameters")
            graph.spin_until(client.service_is_ready, "the emulator's parameter service")
            to_safe: dict[str, list[float]] = {"stop": [], "corrupt": []}
            for fault in to_safe:
                for _ in range(args.trials):
                    set_fault(graph, client, fault)
                    graph.spin_until(lambda f=fault: graph.monitor.value("/hardware_plant", "lifecycle_state")
                                     == "inactive"
                                     and graph.monitor.value("/rig_emulator", "fault_to_safe_ms") is not None
                                     and graph.monitor.value("/rig_emulator", "fault") == f,
                                     f"the plant to give up the link ({fault})")
                    to_safe[fault].append(float(graph.monitor.value("/rig_emulator", "fault_to_safe_ms")))
                    set_fault(graph, client, "none")
                    rearm(graph)
            losses = int(fresh(graph, "/hardware_plant")["link_losses"])
    cycles = int(target["cycles"])
    print(f"free-running 1 kHz target, {args.duration:g} s after start: {cycles} cycles, "
          f"{target['missed_deadlines']} missed deadlines of the target loop, "
          f"{target['late_cycles']} late cycles (command for the previous sample not back in time)")
    print(f"target-side latency measurement out -> command for it in: p50 {float(target['latency_p50_us']):.0f} us, "
          f"p99 {float(target['latency_p99_us']):.0f} us, max {float(target['latency_max_us']):.0f} us "
          f"({target['answered']} answered)")
    print(f"host-side latency sample published -> valve command for it: p50 {float(host['latency_p50_us']):.0f} us, "
          f"p99 {float(host['latency_p99_us']):.0f} us; samples superseded (burst, newest published) "
          f"{host['samples_superseded']}, lost {host['samples_lost']}")
    print(f"link losses seen by the plant: {losses}, of which {losses - 2 * args.trials} spontaneous "
          f"(no fault injected: the machine stalled a process for more than link_timeout)")
    for fault, ms in to_safe.items():
        a = np.asarray(ms)
        print(f"link loss by '{fault}' -> first safe datagram at the target ({a.size} trials, link_timeout 20 ms): "
              f"min {a.min():.2f} ms, median {np.median(a):.2f} ms, max {a.max():.2f} ms")


if __name__ == "__main__":
    main()
