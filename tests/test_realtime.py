"""Real time on the steady clock, composed: the loop closes every period and nothing is lost on the way out.

The three rig nodes run in one rig_container process (one executor); the runner's recorder,
in another process, records every rig topic. No timing figure is asserted here (they vary
with the machine; bench/realtime_loop.py prints them): the tests assert what must hold
whatever the timing: the shaft held, every published message in the bag, the counters of
the hot path and the real-time settings reported on /diagnostics.
"""

from __future__ import annotations

import signal
import struct
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
import yaml
from hb_common import qos, topics
from hb_core.cpu_steal import NOTICEABLE_STEAL
from hb_core.realtime import CPU_DMA_LATENCY
from hb_msgs.msg import RecessPressure, ShaftState
from hb_experiments.graph_run import RigGraph
from mcap_reading import mcap_messages
from hb_bringup.config_files import step_load_files

pytestmark = pytest.mark.graph     # starts node processes over DDS

DURATION = 1.0
RIG = (topics.STATE, topics.RECESS_PRESSURE, topics.LOAD, topics.PRESSURE_COMMAND, topics.VOLTAGE_COMMAND)


def _stamp(m) -> int:
    return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec


def _yaml(path: Path, sections: dict) -> Path:
    path.write_text(yaml.safe_dump({n: {"ros__parameters": v} for n, v in sections.items()}))
    return path


def test_composed_realtime_run_holds_the_shaft_and_records_every_message(tmp_path):
    with RigGraph(tmp_path / "run", step_load_files(), plant_parameters={"duration": DURATION}, timing_mode="realtime",
                  composed=True, timeout=120.0) as graph:
        graph.start()
        graph.wait_complete(round(DURATION * 1e3))
        monitor, recorder = graph.monitor, graph.recorder
        names = {t: monitor.resolve_topic_name(t) for t in RIG}

        def published(node: str, key: str) -> int:
            return int(monitor.value(node, key) or -1)
        # once the plant is done no state goes out; the nodes' next reports hold their final counts, and
        # the recorder must then hold exactly that many messages of each topic: nothing lost
        graph.spin_until(lambda: recorder.counts.get(names[topics.PRESSURE_COMMAND], 0)
                         == published("/sfc_controller", "commands")
                         and recorder.counts.get(names[topics.STATE], 0) == round(DURATION * 1e3) + 1,
                         "the recorder holding every message the nodes report")
        plant = dict(monitor.status["/sim_plant"])
        controller = dict(monitor.status["/sfc_controller"])
        driver = dict(monitor.status["/valve_driver"])
    msgs = mcap_messages(graph.recorder.path)
    n = round(DURATION * 1e3) + 1
    assert len(msgs["/bearing/state"]) == len(msgs["/bearing/load"]) == len(msgs["/bearing/recess_pressure"]) == n
    assert len(msgs["/controller/pressure_command"]) == int(controller["commands"]) > n // 2
    # the hot path's counters are on /diagnostics: cycles, late answers, stale inputs dropped, worst of the last second
    assert int(plant["cycles"]) == n
    for key in ("late_answers", "latency_worst_last_second_us", "missed_deadlines", "stale_voltages"):
        assert key in plant, key
    for status, prefix in ((controller, "state"), (driver, "command")):
        for key in ("stale_dropped", "skipped", "age_worst_last_second_us"):
            assert f"{prefix}_{key}" in status, (prefix, key)
    # composed, the control path was handed over in process (hb_common.in_process), each message once: the
    # DDS copies dropped, never answered twice (the commands counted equal the states answered, recorded above)
    for status, prefix in ((plant, "voltage"), (controller, "state"), (driver, "command")):
        assert int(status[f"{prefix}_in_process"]) > n // 2, (prefix, status)
        assert int(status[f"{prefix}_dds_copies_dropped"]) <= int(status[f"{prefix}_in_process"])
    assert int(controller["repeats"]) == 0 and int(driver["repeats"]) == 0
    # every command answers a state the plant published, every voltage a command (stamps carried through)
    states = {_stamp(m) for m in msgs["/bearing/state"]}
    commands = {_stamp(m) for m in msgs["/controller/pressure_command"]}
    assert commands <= states
    # the shaft: moved by the 100 N step, held within 1 um, re-centred
    d = np.array([list(m.displacement) for m in msgs["/bearing/state"]])
    ecc = np.hypot(d[:, 0], d[:, 1])
    w = np.array([m.magnitude for m in msgs["/bearing/load"]])
    on = np.flatnonzero(w > 50.0)
    assert 450 < on.size < 550
    assert 1e-8 < ecc[on[0]:on[-1]].max() < 1e-6
    assert ecc[-100:].max() < 0.1e-6       # re-centred (the robust default's integral tail: ~0.06 um)


def _short_composed_run(tmp_path: Path, sections: dict, reported: tuple[str, str],
                        while_running: Callable[[], Any] = lambda: None) -> tuple[dict[str, dict[str, str]], Any]:
    """A 0.3 s composed real-time run with ``sections`` added to the step's parameters, until node
    ``reported[0]`` reports key ``reported[1]``: every node's last status, and what ``while_running`` gave
    then (the graph still up)."""
    rt = _yaml(tmp_path / "rt.yaml", sections)
    with RigGraph(tmp_path / "run", [*step_load_files(), rt], plant_parameters={"duration": 0.3}, record=False,
                  timing_mode="realtime", composed=True, timeout=120.0) as graph:
        graph.start()
        graph.wait_complete(300)
        node, key = reported
        graph.spin_until(lambda: key in graph.monitor.status.get(node, {}), f"{node} reporting {key}")
        seen = while_running()
        return {n: dict(v) for n, v in graph.monitor.status.items()}, seen


def test_real_time_settings_not_permitted_are_reported_and_the_loop_runs_on(tmp_path):
    """A core that does not exist cannot be given (EINVAL, as a missing permission gives EPERM): the
    threads keep the default scheduling, the nodes say so on /diagnostics, and the loop runs."""
    status, _ = _short_composed_run(tmp_path, {"/**": {"cpu_affinity": [1023]},
                                               "sim_plant": {"realtime_loop": "thread"}},   # a loop thread too
                                    ("/sim_plant", "loop_rt_fallback"))
    plant, controller = status["/sim_plant"], status["/sfc_controller"]
    assert "cpu_affinity [1023] not applied" in plant["loop_rt_fallback"]
    assert "cpu_affinity [1023] not applied" in plant["executor_rt_fallback"]
    assert "cpu_affinity [1023] not applied" in controller["executor_rt_fallback"]
    assert plant["loop_cpus"] == "any" and plant["level"] == "1"       # WARN
    assert plant["complete"] == "True" and int(plant["cycles"]) == 301


def _effective_wakeup_latency_us() -> int:
    with open(CPU_DMA_LATENCY, "rb") as f:
        return struct.unpack("i", f.read(4))[0]


def test_a_real_time_process_holds_the_cpu_wakeup_latency_while_it_runs_and_lets_go_when_it_ends(tmp_path):
    """thread_priority above 0: the process asks the kernel that no core sleep deeper than polling
    (cpu_wakeup_latency 0), says so on /diagnostics, and the request ends with the process."""
    before = _effective_wakeup_latency_us()
    status, held = _short_composed_run(tmp_path, {"/**": {"thread_priority": 10}},
                                       ("/sfc_controller", "cpu_wakeup_latency"), _effective_wakeup_latency_us)
    controller = status["/sfc_controller"]
    assert controller["cpu_wakeup_latency"] == "held at 0 us" and controller["cpu_wakeup_rt_fallback"] == "-"
    assert controller["executor_scheduling"] == "SCHED_FIFO 10"
    assert held == 0
    assert _effective_wakeup_latency_us() == before


def test_stale_states_are_dropped_and_counted_never_answered(tmp_path):
    """A state whose stamp is a second old (a sample the plant sent long ago, as after a stall) is
    dropped by the controller and counted; no command ever answers it. The node keeps answering
    the plant's fresh states."""
    with RigGraph(tmp_path / "run", step_load_files(), plant_parameters={"duration": 3.0}, record=False,
                  timing_mode="realtime", composed=True, timeout=120.0) as graph:
        node = graph.monitor
        answered: list[int] = []
        node.create_subscription(RecessPressure, topics.PRESSURE_COMMAND, lambda m: answered.append(_stamp(m)),
                                 qos.RIG_DATA)
        pub = node.create_publisher(ShaftState, topics.STATE, qos.RIG_DATA)
        graph.spin_until(lambda: pub.get_subscription_count() >= 1, "matching the test's publisher")
        graph.start()
        graph.spin_until(lambda: len(answered) > 100, "the loop running")
        old_ns = node.get_clock().now().nanoseconds - 10**9
        msg = ShaftState(displacement=[0.0, 0.0], velocity=[0.0, 0.0])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(old_ns, 10**9)

        last_sent = [0]

        def counted() -> bool:
            # the control path reads the newest sample: the plant's next state may replace this one
            # unread, so it goes out again (every 20 ms, not to flood) until the controller has taken it
            if time.monotonic() - last_sent[0] > 0.02:
                pub.publish(msg)
                last_sent[0] = time.monotonic()
            return int(node.value("/sfc_controller", "state_stale_dropped") or 0) > 0
        graph.spin_until(counted, "the controller counting the stale state")
        before = len(answered)
        graph.spin_until(lambda: len(answered) > before + 100, "the loop answering fresh states again")
        graph.wait_complete(3000)
    assert old_ns not in answered
    assert answered == sorted(answered)


def test_a_loop_that_stops_answering_is_reported_late_and_its_cycle_runs_on(tmp_path):
    """Three processes in real time, the valve driver frozen (SIGSTOP) mid-run: no voltage answers a sample any
    more, and once a second has gone by the plant reports the loop late (WARN, none of the last second's samples
    answered within the period) while its cycle runs on. Continued, the run completes."""
    with RigGraph(tmp_path / "run", step_load_files(), plant_parameters={"duration": 5.0}, record=False,
                  timing_mode="realtime", timeout=120.0) as graph:
        monitor = graph.monitor
        graph.start()
        graph.spin_until(lambda: int(monitor.value("/sim_plant", "answered") or 0) > 200, "the loop answering")
        graph.signal("valve_driver", signal.SIGSTOP)
        try:
            graph.spin_until(lambda: (monitor.value("/sim_plant", "message") or "").startswith("loop late: 0 %"),
                             "the plant reporting the loop late")
            report = dict(monitor.status["/sim_plant"])
        finally:
            graph.signal("valve_driver", signal.SIGCONT)
        graph.wait_complete(5000)
    assert report["level"] == "1" and report["complete"] == "False", report         # WARN, while running
    assert "answered within the period" in report["message"], report
    steal = float(report["cpu_steal_share"])           # the hypervisor's share since the last report, beside it
    assert 0.0 <= steal <= 1.0, report
    assert ("(steal)" in report["message"]) == (steal >= NOTICEABLE_STEAL), report
