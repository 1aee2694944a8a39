"""The hardware plant knows when it is not in control: its loop-health gate, with the real chain.

The emulated target runs free (``pacing: realtime``: a sample every millisecond whether the
host has answered or not, each command acting from the sample after it arrives), on a core
of its own at real-time priority where permitted: it plays the other machine. The host's
nodes share the other core with whatever load a test puts there. What is asserted is the
gate's behaviour (refused, tripped, armed) and the shaft, never a timing figure
(bench/realtime_loop.py measures those).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from hb_common import messages
from hb_experiments.graph_run import RigGraph, RunFailed
from hb_experiments.processes import fifo_permitted, real_time_prefix
from mcap_reading import mcap_messages

from test_hardware_plant import hardware_files

pytestmark = pytest.mark.graph     # starts node processes over DDS

HOST_CPU, TARGET_CPU = "0", "1"
HOGS = 2
"""Busy processes put beside the host's nodes on their core (at normal priority: each takes a fair share of it)."""
RIG_NODES = ("hardware_plant", "sfc_controller", "valve_driver")


def _pinned(cpu: str, prefix: list[str] | None = None) -> list[str]:
    return [*(prefix or []), "taskset", "-c", cpu]


def _layout(real_time_target: bool = True) -> dict[str, list[str]]:
    """node_prefix: the host's nodes on HOST_CPU at normal priority, the target alone on TARGET_CPU."""
    layout = {exe: _pinned(HOST_CPU) for exe in RIG_NODES}
    layout["rig_emulator"] = _pinned(TARGET_CPU, real_time_prefix() if real_time_target else None)
    return layout


BUSY = "while True: pass"
BURSTS = ("import time\nwhile True:\n    end = time.monotonic() + 0.004\n    while time.monotonic() < end:\n"
          "        pass\n    time.sleep(0.001)")
"""Busy 4 ms, idle 1 ms: at a real-time priority above the loop's, the loop's thread runs only in the gaps."""


class CpuLoad:
    """``count`` busy Python processes pinned to ``cpu`` (``prefix`` before them, e.g. chrt), stopped
    (by process group) on exit."""

    def __init__(self, cpu: str, program: str = BUSY, prefix: list[str] | None = None, count: int = HOGS) -> None:
        self.cpu, self.program, self.prefix, self.count = cpu, program, prefix or [], count
        self.procs: list[subprocess.Popen[bytes]] = []

    def start(self) -> None:
        for _ in range(self.count):
            self.procs.append(subprocess.Popen(_pinned(self.cpu, self.prefix) + [sys.executable, "-c", self.program],
                                               start_new_session=True))

    def __enter__(self) -> CpuLoad:
        return self

    def __exit__(self, *exc: object) -> None:
        for p in self.procs:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def _long_run(tmp_path: Path) -> list[Path]:
    """Free-running target, no load profile (the shaft centred: what moves it is the loop itself)."""
    files, _, _ = hardware_files(tmp_path)
    return files


def test_three_processes_at_normal_priority_beside_a_cpu_load_are_refused_arming(tmp_path):
    """One process per node at normal priority, sharing their core with a CPU load: the chain answers
    late, the gate measures it while configured, and activation is refused with its figures."""
    with CpuLoad(HOST_CPU) as load:
        load.start()
        with RigGraph(tmp_path / "run", _long_run(tmp_path), plant_parameters={"duration": 30.0,
                                                                               "load_profile": "none"},
                      timing_mode="realtime", plant="hardware", composed=False, thread_priority=0,
                      node_prefix=_layout(), record=False, timeout=180.0) as graph:
            with pytest.raises(RunFailed, match="activating /hardware_plant: transition refused") as refused:
                graph.start()
            graph.spin_until(lambda: graph.monitor.value("/hardware_plant", "activation_refused") not in (None, "-"),
                             "waiting for the refusal on /diagnostics")
            host = dict(graph.monitor.status["/hardware_plant"])
            target = dict(graph.monitor.status["/rig_emulator"])
    print(f"refused: {refused.value}")
    assert host["lifecycle_state"] == "inactive"
    assert "late for this design" in host["activation_refused"], host["activation_refused"]
    assert float(host["loop_delay_p99_samples"]) > float(host["tolerated_delay_samples"]) == 2
    assert target["armed_commands"] == "0" and target["applying_host_voltages"] == "False"


@pytest.mark.skipif(not fifo_permitted(), reason="needs SCHED_FIFO (root or CAP_SYS_NICE) for the load")
def test_a_cpu_load_that_starts_while_armed_trips_the_plant_before_the_shaft_moves_10_um(tmp_path):
    """Armed in the default deployment (composed, real-time threads at SCHED_FIFO 50), the loop's thread
    on one core; then a load of higher real-time priority arrives there, in bursts that leave the loop
    only the gaps: the chain falls behind, the gate sees a sustained excess, and the plant sends safe
    voltages and deactivates, ERROR with the reason. (A normal-priority load cannot make a FIFO thread
    late, and one process per node at normal priority is refused arming on this machine already.)

    Starved like this the composed process also stalls outright, 40 to 70 ms at a time (its threads wait on
    each other in the gaps). A stall past the target's 50 ms watchdog makes the target go safe first; the
    host, hearing it no longer apply its voltages, trips on that instead (target_session); a stall of the I/O
    thread itself past ``link_timeout`` trips it on a lost link. Either way the plant leaves control, says why,
    and the shaft has not moved; which path won is asserted consistently."""
    files = _long_run(tmp_path)
    pin = tmp_path / "pin.yaml"     # the composed process's real-time threads (I/O, executor) on HOST_CPU
    pin.write_text(yaml.safe_dump({exe: {"ros__parameters": {"cpu_affinity": [int(HOST_CPU)]}} for exe in RIG_NODES}))
    # one burst process: two would fill each other's gaps, and a loop thread that never runs cannot trip
    # (the target's own watchdog covers that host: docs/io_target_protocol.md)
    # the load is stopped first (it leaves the graph's processes no time to stop otherwise)
    with RigGraph(tmp_path / "run", [*files, pin], plant_parameters={"duration": 30.0, "load_profile": "none"},
                  timing_mode="realtime", plant="hardware", composed=True,
                  node_prefix={"rig_emulator": _layout()["rig_emulator"]}, record=False, timeout=90.0) as graph:
        with CpuLoad(HOST_CPU, BURSTS, prefix=["chrt", "-f", "60"], count=1) as load:
            graph.start()
            monitor = graph.monitor
            graph.spin_until(lambda: monitor.value("/hardware_plant", "lifecycle_state") == "active",
                             "waiting for the report of the armed plant")
            load.start()
            graph.spin_until(lambda: monitor.value("/hardware_plant", "lifecycle_state") == "inactive",
                             "waiting for the gate to trip")
            graph.spin_until(lambda: monitor.value("/hardware_plant", "fault") not in (None, "-"),
                             "waiting for the fault on /diagnostics")
            host = dict(monitor.status["/hardware_plant"])
            graph.spin_until(lambda: monitor.value("/rig_emulator", "applying_host_voltages") == "False",
                             "waiting for the target to apply safe voltages")
            target = dict(monitor.status["/rig_emulator"])
    fault = host["fault"]
    print(f"tripped: {fault}; host {host}; target {target}")
    if fault.startswith("loop late:"):                  # the gate
        assert "the design tolerates" in fault and int(host["loop_health_trips"]) == 1
    elif fault.startswith("target not applying the host's voltages"):      # the target's watchdog first
        assert int(target["watchdog_trips"]) >= 1 and int(host["loop_health_trips"]) == 0
    else:       # the I/O thread itself held off past link_timeout: no datagram taken (seen once in CI)
        assert fault.startswith("link lost: no datagram for"), fault
        assert int(host["link_losses"]) >= 1 and int(host["loop_health_trips"]) == 0
    assert host["level"] == "2" and host["message"].startswith(host["fault"])     # ERROR, the reason first
    assert int(target["armed_commands"]) > 0
    assert float(target["peak_eccentricity_m"]) < 10e-6


def test_the_default_hardware_deployment_arms_and_holds_the_papers_step(tmp_path):
    """RigGraph(plant="hardware") as plant:=hardware launches it: composed, real-time threads at
    SCHED_FIFO 50. It arms (the gate finds the loop in time) and holds the paper's 100 N step:
    back within 1 um 0.1 s after each edge."""
    files, _, _ = hardware_files(tmp_path)
    with RigGraph(tmp_path / "run", files, plant_parameters={"duration": 1.0}, timing_mode="realtime",
                  plant="hardware", timeout=120.0) as graph:
        assert [p.name for p in graph.processes] == ["rig_emulator", "rig_container"]
        graph.start()
        result = graph.wait_complete(1000)
        host = dict(graph.monitor.status["/hardware_plant"])
    print(f"default deployment: host {host}")
    assert host["tolerated_delay_samples"] == "2" and host["fault"] == "-"
    msgs = mcap_messages(result.bag)
    state, load = msgs["/bearing/state"], msgs["/bearing/load"]
    t = np.array([messages.stamp_to_ns(m.header.stamp) for m in state]) / 1e9
    ecc = np.array([np.hypot(*m.displacement) for m in state])
    loaded = np.array([messages.stamp_to_ns(m.header.stamp) for m in load if m.magnitude > 50.0]) / 1e9
    assert loaded.size > 300
    on, off = loaded[0], loaded[-1]
    assert ecc[(t >= on) & (t < off)].max() > 1e-8          # the load moved the shaft
    for edge, until in ((on, off), (off, t[-1] + 1.0)):
        settled = (t >= edge + 0.1) & (t < until)
        assert settled.any() and ecc[settled].max() < 1e-6, (edge, ecc[settled].max())
