"""The recorder's disk fills up mid-run: it says so, its bag stays readable, the rig runs on.

The test mounts a 2 MiB tmpfs of its own (as root) and records a lockstep run into it
with a bag_recorder process, while the runner records the same run elsewhere. The run
writes about 1 kB a step, so the small file system is full a third of the way in.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from hb_bringup.config_files import step_load_files
from hb_experiments.graph_run import RigGraph
from hb_experiments.processes import NodeProcess, ros_args
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

pytestmark = pytest.mark.graph     # starts node processes over DDS

STEPS = 4000
RECORDER = "small_disk_recorder"
"""The test's recorder has a name of its own: the runner's recorder is /bag_recorder, and the monitor keys
status by node name (waiting on /bag_recorder started the run before this recorder had subscribed)."""


@pytest.fixture
def small_disk(tmp_path):
    mount = tmp_path / "small"
    mount.mkdir()
    out = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], capture_output=True,
                         text=True)
    if out.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (needs root): {out.stderr.strip()}")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=False)


def _mcap_messages(bag: Path) -> dict[str, list]:
    (mcap_file,) = sorted(bag.glob("*.mcap"))
    by_topic: dict[str, list] = {}
    with open(mcap_file, "rb") as f:
        for _, channel, message, _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append(message.log_time)
    return by_topic


def test_a_full_disk_stops_the_recorder_cleanly_and_nothing_else(tmp_path, small_disk):
    plant = {"duration": STEPS * 1e-3}
    bag = small_disk / "bag"
    args = ros_args(parameters={"output": str(bag), "use_sim_time": True}) + ["-r", f"__node:={RECORDER}"]
    recorder = NodeProcess("hb_bag", "bag_recorder", args, log_path=tmp_path / "recorder.log")
    status = f"/{RECORDER}"
    with RigGraph(tmp_path / "run", step_load_files(), plant_parameters=plant) as graph:
        recorder.start()
        graph.processes.append(recorder)         # watched for failure while spinning
        graph.spin_until(lambda: graph.monitor.value(status, "links_matched") == "True",
                         "the recorder matching")
        graph.start()
        result = graph.wait_complete(STEPS)
        graph.spin_until(lambda: (graph.monitor.value(status, "message") or "").startswith(
            "recording stopped") and int(graph.monitor.value(status, "dropped") or 0) > 0,
            "the recorder reporting the full disk and the messages it drops")
        report = dict(graph.monitor.status[status])
    # the rest of the graph: the whole run, recorded by the runner on the big disk
    assert all(n == STEPS + 1 for t, n in result.counts.items() if t != "/diagnostics"), result.counts
    # the recorder: ERROR on /diagnostics and in its log, still running (stopped cleanly above: exit 0)
    assert report["level"] == "2" and "disk full" in report["message"] and int(report["dropped"]) > 0
    print(f"recorder status after the disk filled: {report['message']}; dropped {report['dropped']}")
    log = (tmp_path / "recorder.log").read_text()
    assert "[ERROR]" in log and "recording stopped: disk full" in log and "FATAL" not in log
    # its bag: closed (metadata.yaml), readable by an independent reader, the run's start without a gap
    assert (bag / "metadata.yaml").exists()
    msgs = _mcap_messages(bag)
    clock = msgs["/clock"]
    assert 500 < len(clock) < STEPS, len(clock)
    voltages = msgs["/valve/voltage_command"]
    # every topic from the run's start to the cut, in order; where each one stops depends on how far
    # behind the recorder was when the disk filled (seen: 3,159 loads to 3,136 voltages of 3,148 steps)
    assert clock == sorted(clock) and voltages == sorted(voltages) and 500 < len(voltages) < 2 * STEPS
