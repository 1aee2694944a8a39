"""The non-default branch of every ``HB_*`` switch (docs/realtime.md#comparison-switches): the same run as the
default, and, where a run can show it, proof that the branch was taken.

Lockstep rows: the recorded pressure commands equal the in-process loop's to 1e-9 and every rig topic holds
one message per step. Where the links report on /diagnostics, the controller's state input says whether it
subscribed over DDS and how many DDS copies of its handed-over states it dropped: a copy arrives only if the
plant published the state over DDS. The hardware row runs the I/O thread's other branch against the emulated
target and checks that every sample's messages reach the recorder.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import hardware_files, step_load_files
from hb_common import messages, topics
from hb_experiments.graph_run import RUNNER_PRIORITY, RigGraph, run_graph
from hb_experiments.processes import real_time_prefix
from mcap_reading import mcap_messages

ROOT = Path(__file__).resolve().parent.parent
STEPS = 1000
LOCKSTEP_TOPICS = (*topics.RIG_TOPICS, topics.CLOCK, topics.DIAGNOSTICS)
"""what the recorder takes in lockstep by default"""
STATE_UNHEARD = tuple(t for t in LOCKSTEP_TOPICS if t != topics.STATE)
"""recorded without the state: composed, no reader outside the container then reads it"""


def _bag_name(topic: str) -> str:
    return topic if topic.startswith("/") else f"/{topic}"


def _last_status(diagnostics: list, node: str) -> dict[str, str]:
    """The values of ``node``'s last /diagnostics status in a recorded list of DiagnosticArrays."""
    found = [s for array in diagnostics for s in array.status if s.name == node]
    assert found, f"no report of {node} in the bag"
    return {kv.key: kv.value for kv in found[-1].values}


# (environment, composed, recorded topics, the controller's state input: None for no links, else
# (subscribed over DDS, DDS copies dropped > 0))
LOCKSTEP_ROWS = {
    "HB_EXECUTOR=single": ({"HB_EXECUTOR": "single"}, False, LOCKSTEP_TOPICS, None),
    "HB_RIG_CDR=rclpy": ({"HB_RIG_CDR": "rclpy"}, False, LOCKSTEP_TOPICS, None),
    "HB_IN_PROCESS=off": ({"HB_IN_PROCESS": "off"}, True, LOCKSTEP_TOPICS, None),
    "HB_IN_PROCESS_DEFER=off": ({"HB_IN_PROCESS_DEFER": "off"}, True, LOCKSTEP_TOPICS, (False, False)),
    "HB_IN_PROCESS_DDS=always": ({"HB_IN_PROCESS_DDS": "always"}, True, LOCKSTEP_TOPICS, (True, True)),
    # the control for the next row: subscribed, but the state has no reader outside, so it is not published
    "HB_IN_PROCESS_DDS=always,state unheard": ({"HB_IN_PROCESS_DDS": "always"}, True, STATE_UNHEARD,
                                               (True, False)),
    "HB_IN_PROCESS_UNHEARD=publish": ({"HB_IN_PROCESS_DDS": "always", "HB_IN_PROCESS_UNHEARD": "publish"}, True,
                                      STATE_UNHEARD, (True, True)),
}


@pytest.mark.graph
@pytest.mark.parametrize("row", LOCKSTEP_ROWS)
def test_a_switched_lockstep_run_is_the_in_process_loop(tmp_path, row):
    """HB_EXECUTOR=single: SingleThreadedExecutor in every process. HB_RIG_CDR=rclpy: rclpy converts the rig
    messages in every process (the previous encoding). Composed: HB_IN_PROCESS=off (every link over
    DDS, no link values on /diagnostics); HB_IN_PROCESS_DEFER=off (a chain publishes over DDS at once);
    HB_IN_PROCESS_DDS=always (the linked inputs subscribe over DDS from the start, and drop the copies of the
    recorded state); HB_IN_PROCESS_UNHEARD=publish (the state goes out over DDS with no reader outside the
    container: its copies reach the controller's DDS subscription, which the row before shows they do not
    without it)."""
    switches, composed, recorded, state_input = LOCKSTEP_ROWS[row]
    result = run_graph(tmp_path, step_load_files(), STEPS, timeout=240.0, composed=composed,
                       record_topics=recorded, env={**os.environ, **switches})
    msgs = mcap_messages(result.bag)
    command = np.array([list(m.pressure) for m in msgs["/controller/pressure_command"]])
    ref = run_in_process(step_load_files(), STEPS)
    assert command.shape == ref.pressure_command.shape, (command.shape, ref.pressure_command.shape)
    assert np.abs(command - ref.pressure_command).max() <= 1e-9 * np.abs(ref.pressure_command).max()
    # one message per step on every recorded topic: none lost, none published twice
    counts = {t: len(msgs.get(_bag_name(t), [])) for t in recorded if t != topics.DIAGNOSTICS}
    assert counts == dict.fromkeys(counts, STEPS + 1), counts
    controller = _last_status(msgs["/diagnostics"], "/sfc_controller")
    if state_input is None:
        assert "state_in_process" not in controller, controller
        return
    subscribed, copies = state_input
    assert int(controller["state_in_process"]) == STEPS + 1, controller
    assert controller["state_dds_subscribed"] == str(subscribed), controller
    assert (int(controller["state_dds_copies_dropped"]) > 0) == copies, controller


HARDWARE_DURATION = 1.0
HARDWARE_TOPICS = (topics.LOAD, topics.RECESS_PRESSURE, topics.STATE, topics.PRESSURE_COMMAND,
                   topics.VOLTAGE_COMMAND)
"""a composed cycle's DDS publishes, all made by the I/O thread"""
PATIENT = {"command_timeout": 0.5}
"""s: the target's watchdog and the host's stale-command limit, widened past a loaded machine's stalls (the
shipped 20 and 50 ms trip the run on one): this row tests what reaches the recorder, not the timing"""


@pytest.mark.graph
def test_the_io_thread_publishing_at_the_end_of_each_chain_records_every_sample(tmp_path):
    """HB_IO_DEFER_DDS=off: the hardware plant's I/O thread (composed, against the free-running emulated
    target) makes each chain's DDS publishes when the chain ends instead of once no datagram is waiting.
    The loop closes (the target applied the host's voltages, nothing tripped, no datagram lost), and within
    the stretch every topic was recorded, every sample's load, pressures and state are in the bag, and every
    state the controller answered has its command and voltages there, each once."""
    prefix = real_time_prefix()
    files = hardware_files(tmp_path / "config", emulator=PATIENT,
                           plant={**PATIENT, "link_timeout": 0.5, "loop_health_gate": False})
    design = tmp_path / "design.yaml"      # the design with the largest delay margin (test_hardware_plant.py)
    design.write_text(yaml.safe_dump({"sfc_controller": {"ros__parameters": {
        "design_method": "pole_placement", "design_film": "paper", "design_delay": 1}}}))
    with RigGraph(tmp_path / "run", [*files, design], plant_parameters={"duration": HARDWARE_DURATION},
                  timing_mode="realtime", plant="hardware", composed=True, prefix=prefix, timeout=120.0,
                  runner_priority=RUNNER_PRIORITY if prefix else 0,
                  env={**os.environ, "HB_IO_DEFER_DDS": "off"}) as graph:
        graph.start()
        result = graph.wait_complete(round(HARDWARE_DURATION * 1e3))
        target = dict(graph.monitor.status["/rig_emulator"])
        host = dict(graph.monitor.status["/hardware_plant"])
        controller = dict(graph.monitor.status["/sfc_controller"])
    assert int(target["armed_commands"]) > 500, target
    assert host["fault"] == "-" and host["link_up"] == "True" and int(host["samples_lost"]) == 0, host
    assert int(host["voltage_in_process"]) > 500, host
    msgs = mcap_messages(result.bag)
    stamps = {t: [messages.stamp_to_ns(m.header.stamp) for m in msgs.get(_bag_name(t), [])] for t in HARDWARE_TOPICS}
    assert all(len(s) > 500 for s in stamps.values()), {t: len(s) for t, s in stamps.items()}
    for t in (topics.LOAD, topics.RECESS_PRESSURE, topics.STATE, topics.PRESSURE_COMMAND):
        assert len(set(stamps[t])) == len(stamps[t]), f"{t} recorded twice"
    # the stretch every topic was recorded over: from the latest first stamp to the earliest last one
    start, end = max(s[0] for s in stamps.values()), min(s[-1] for s in stamps.values())
    within = {t: {x for x in s if start <= x <= end} for t, s in stamps.items()}
    state = within[topics.STATE]
    assert len(state) > 500 and within[topics.LOAD] == state and within[topics.RECESS_PRESSURE] == state
    commands = within[topics.PRESSURE_COMMAND]
    assert commands <= state and commands <= within[topics.VOLTAGE_COMMAND]
    # a state not answered is one the controller dropped (stale, or skipped), and counted
    unanswered = len(state - commands)
    print(f"HB_IO_DEFER_DDS=off: {len(state)} samples in the stretch, {unanswered} unanswered; host superseded "
          f"{host['samples_superseded']}, target armed commands {target['armed_commands']}")
    assert unanswered <= int(controller["state_stale_dropped"]) + int(controller["state_skipped"]), (
        unanswered, controller)


SWITCH_READ = re.compile(r'environ\.get\(\s*"(HB_\w+)",\s*"([^"]*)"\s*\)')
SWITCH_ROW = re.compile(r"^\| `(HB_\w+)` \| `([^`]*)` \| `([^`]*)` \|", re.MULTILINE)
PATHS = {"HB_ROOT", "HB_HOP_TRACE"}
"""``HB_*`` variables that are paths, not switches (set by scripts/env.sh; the hop trace's folder)"""
TESTED = {name for switches, *_ in LOCKSTEP_ROWS.values() for name in switches} | {"HB_IO_DEFER_DDS"}


def test_every_switch_read_in_src_is_listed_with_its_default_and_tested_here():
    """Each ``HB_*`` name under src/ is a switch read with its default (or a path), has a row with that default in
    docs/realtime.md, and has its other branch run above: a new switch without a test or a row fails here."""
    names = {n for path in (ROOT / "src").rglob("*.py") for n in re.findall(r'"(HB_\w+)"', path.read_text())}
    read = {n: d for path in (ROOT / "src").rglob("*.py") for n, d in SWITCH_READ.findall(path.read_text())
            if n not in PATHS}
    listed = {n: d for n, d, _ in SWITCH_ROW.findall((ROOT / "docs/realtime.md").read_text())}
    assert names - PATHS == set(read), "an HB_* name in src/ that is not read as os.environ.get(name, default)"
    assert listed == read, "docs/realtime.md#comparison-switches: one row per switch, with its default"
    assert set(read) == TESTED, "a switch whose other branch this file does not run"
