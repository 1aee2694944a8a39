"""The rig graph over real DDS in lockstep, the paper's step load, a real bag: three node
processes, and the same three nodes composed in one process (``rig_container``).

The bag is recorded by another process (the runner) and read back with mcap-ros2-support,
a reader independent of rosbags (which wrote it), and compared with an in-process run of
the same core objects: composed or not, every topic is there and the loop is the same.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import step_load_files
from hb_experiments.graph_run import RigGraph
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

pytestmark = pytest.mark.graph     # starts node processes over DDS

STEPS = 1000   # tests/conftest.py runs the 1 s experiment at 1 kHz

RIG = ["/bearing/state", "/bearing/recess_pressure", "/bearing/load", "/controller/pressure_command",
       "/valve/voltage_command", "/clock"]


@pytest.fixture(scope="module", params=["processes", "composed"])
def run(request):
    """The lockstep step run, one process per node or composed."""
    return request.getfixturevalue("step_run" if request.param == "processes" else "composed_step_run")


def test_composed_run_is_one_rig_process(composed_step_run, step_run):
    assert set(composed_step_run.node_logs) == {"rig_container"}
    assert set(step_run.node_logs) == {"sfc_controller", "valve_driver", "sim_plant"}
    # composed, the lockstep chain is handed over in process (hb_common.in_process): every answer the plant
    # stepped on came that way, and the DDS copy of each was dropped, not answered twice
    status = composed_step_run.plant_status
    assert int(status["voltage_in_process"]) == STEPS + 1, status
    assert int(status["voltage_dds_copies_dropped"]) <= STEPS + 1 and status["retransmissions"] == "0", status
    assert "voltage_in_process" not in step_run.plant_status


def test_composed_with_no_clock_reader_outside_sends_clock_once_a_batch(tmp_path):
    """Composed and unrecorded, nothing outside the process reads /clock: the plant sends it once per batch of
    ``lockstep_steps_per_task`` (10) samples, which is all the nodes' time sources take at the executor's
    turn. The chain runs on stamps, so every step is still answered, none resent, no watchdog trips. (The
    recorded runs get /clock with every sample: test_every_topic_has_the_expected_message_count.)"""
    with RigGraph(tmp_path, step_load_files(), record=False, composed=True, timeout=240.0) as graph:
        graph.start()
        status = graph.wait_complete(STEPS).plant_status
        graph.spin_until(lambda: graph.monitor.value("/valve_driver", "commands") == str(STEPS + 1),
                         "the valve driver reporting every command")
        driver = graph.monitor.status["/valve_driver"]
    batches = -(-(STEPS + 1) // 10)
    assert batches - 1 <= int(status["clock_messages"]) <= batches, status
    assert int(status["answers"]) == STEPS + 1 and status["retransmissions"] == "0", status
    assert driver["watchdog_trips"] == "0", driver


@pytest.fixture(scope="module")
def bag_messages(run):
    mcap_files = sorted(Path(run.bag).glob("*.mcap"))
    assert len(mcap_files) == 1
    by_topic: dict[str, list] = {}
    with open(mcap_files[0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append(msg)
    return by_topic


def test_metadata_is_rosbag2_version_9_mcap(run):
    import yaml
    meta = yaml.safe_load((Path(run.bag) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"


def test_every_topic_has_the_expected_message_count(bag_messages, run):
    assert run.steps == STEPS
    assert run.plant_status.get("retransmissions") == "0"
    for topic in RIG:
        assert len(bag_messages.get(topic, [])) == STEPS + 1, topic
    assert run.plant_status["clock_messages"] == str(STEPS + 1)     # with a reader outside: every sample
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in bag_messages["/bearing/state"]]
    assert stamps == [k * 1_000_000 for k in range(STEPS + 1)]
    reporters = {s.name for a in bag_messages["/diagnostics"] for s in a.status}
    assert {"/sim_plant", "/sfc_controller", "/valve_driver"} <= reporters


def _array(msgs, field):
    return np.array([list(getattr(m, field)) for m in msgs], dtype=float)


def test_shaft_recentred_within_1um_within_100ms_of_the_step(bag_messages, step_run):
    """With the rig's sample of command delay in the plant (the default) and in the design."""
    assert step_run.plant_status.get("command_delay") == "1"
    d = _array(bag_messages["/bearing/state"], "displacement")
    t = np.arange(STEPS + 1) * 1e-3
    eccentricity = np.hypot(d[:, 0], d[:, 1])
    for t_step in (0.1, 0.6):   # load on, load off
        after = eccentricity[(t >= t_step + 0.1 - 1e-9) & (t < t_step + 0.5)]
        assert after.size and after.max() < 1e-6, t_step
    load = np.array([m.magnitude for m in bag_messages["/bearing/load"]])
    assert load[(t >= 0.1 - 1e-9) & (t < 0.6 - 1e-9)].min() == 100.0 and load[t < 0.1 - 1e-9].max() == 0.0
    p = _array(bag_messages["/controller/pressure_command"], "pressure")
    assert p.min() > 0.0 and p.max() < 3.0e6
    assert np.ptp(p) > 1e4   # the controller did act on the load


def test_lockstep_over_dds_reproduces_the_in_process_loop(bag_messages):
    ref = run_in_process(step_load_files(), STEPS)
    d = _array(bag_messages["/bearing/state"], "displacement")
    v = _array(bag_messages["/bearing/state"], "velocity")
    state = np.column_stack([d[:, 0], v[:, 0], d[:, 1], v[:, 1]])
    for name, got, want in (("state", state, ref.state),
                            ("recess_pressure", _array(bag_messages["/bearing/recess_pressure"], "pressure"),
                             ref.recess_pressure),
                            ("pressure_command", _array(bag_messages["/controller/pressure_command"], "pressure"),
                             ref.pressure_command),
                            ("voltage", _array(bag_messages["/valve/voltage_command"], "voltage"), ref.voltage)):
        scale = np.abs(want).max()
        assert np.abs(got - want).max() <= 1e-9 * scale, name
