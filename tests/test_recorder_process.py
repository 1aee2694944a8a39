"""The bag_recorder as its own process in a lockstep run: counts, two readers, SIGTERM, SIGKILL + recover.

Two recorders (separate processes, the installed ``bag_recorder`` executable) record the
same run: one is stopped with SIGTERM at the end and must hold every message the plant
published; the other is SIGKILLed half-way and ``bag_recover`` must rebuild a bag that
rosbags' AnyReader reads, holding everything received up to one second before the kill.
"""

from __future__ import annotations

import pytest

import signal
import subprocess
import time
from pathlib import Path

import numpy as np
from hb_common import qos, topics
from hb_common.messages import TOPIC_TYPES
from hb_common.testing import DiagnosticsProbe
from hb_bag.recovery import recover_bag
from hb_experiments.graph_run import RigGraph
from hb_experiments.processes import NodeProcess, executable, ros_args
from hb_bringup.config_files import step_load_files
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

pytestmark = pytest.mark.graph     # starts node processes over DDS

STEPS = 2500
RIG = ["/bearing/state", "/bearing/recess_pressure", "/bearing/load", "/controller/pressure_command",
       "/valve/voltage_command", "/clock"]


def _recorder(name: str, out: Path, logs: Path) -> NodeProcess:
    return NodeProcess("hb_bag", "bag_recorder",
                       ros_args(parameters={"output": str(out), "use_sim_time": True}) + ["-r", f"__node:={name}"],
                       log_path=logs / f"{name}.log")


def _anyreader_counts(bag: Path) -> dict[str, int]:
    with AnyReader([bag]) as reader:
        counts: dict[str, int] = {}
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return counts


def test_recorder_processes_sigterm_complete_and_sigkill_recoverable(tmp_path):
    plant = {"duration": STEPS * 1e-3}
    with RigGraph(tmp_path, step_load_files(), plant_parameters=plant, record=False) as graph:
        keeper = _recorder("recorder_term", tmp_path / "term_bag", tmp_path / "logs").start()
        victim = _recorder("recorder_kill", tmp_path / "kill_bag", tmp_path / "logs").start()
        graph.processes += [keeper, victim]      # watched for failure while spinning
        graph.spin_until(lambda: all(graph.monitor.value(f"/{n}", "links_matched") == "True"
                                     for n in ("recorder_term", "recorder_kill")), "the recorders matching")
        monitor = graph.monitor
        voltages = [0]      # this test's own count of the voltage commands, as a third reader sees them

        def count_voltage(_: bytes) -> None:
            voltages[0] += 1
        monitor.create_subscription(TOPIC_TYPES[topics.VOLTAGE_COMMAND], topics.VOLTAGE_COMMAND, count_voltage,
                                    qos.RIG_DATA, raw=True)
        graph.spin_until(lambda: monitor.count_publishers(topics.VOLTAGE_COMMAND) > 0, "the driver's voltages")
        graph.start()
        timeline: list[tuple[float, int]] = []
        graph.spin_until(lambda: timeline.append((time.monotonic(), voltages[0])) or
                         voltages[0] >= STEPS // 2, "running half the steps")
        killed_at = time.monotonic()
        victim.process.send_signal(signal.SIGKILL)
        victim.process.wait(10)
        graph.processes.remove(victim)
        result = graph.wait_complete(STEPS)
        graph.spin_until(lambda: monitor.value("/recorder_term", "count /clock") == str(STEPS + 1),
                         "the SIGTERM recorder receiving every step")
        graph.processes.remove(keeper)
        keeper.process.send_signal(signal.SIGTERM)
        assert keeper.process.wait(20) == 0
    assert result.plant_status.get("retransmissions") == "0"
    log = keeper.log_path.read_text()
    assert "closed" in log and f"/bearing/state {STEPS + 1}" in log

    # SIGTERM: complete bag, every message, read by mcap-ros2-support and by rosbags
    term = tmp_path / "term_bag"
    assert (term / "metadata.yaml").is_file()
    by_topic: dict[str, list] = {}
    with open(next(term.glob("*.mcap")), "rb") as f:
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append(msg)
    # every message through the last step: SIGTERM lost nothing at the end. The first one may be missing
    # (seen once in CI: /valve/voltage_command 2500 of 2501): the recorder's reader had matched the driver's
    # writer, but discovery matches each side on its own, and the writer may not have matched it yet at step 0
    for topic in RIG:
        assert STEPS <= len(by_topic[topic]) <= STEPS + 1, topic
    for topic in (t for t in RIG if t != "/clock"):
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in by_topic[topic]]
        assert stamps == [k * 1_000_000 for k in range(STEPS + 1 - len(stamps), STEPS + 1)], topic
    counts = _anyreader_counts(term)
    assert all(counts[t] == len(by_topic[t]) for t in RIG)

    # SIGKILL: no metadata; recover gives a readable bag with all but (at most) the last second
    kill = tmp_path / "kill_bag"
    assert not (kill / "metadata.yaml").exists()
    recovered = recover_bag(kill)
    before = [n for t, n in timeline if t <= killed_at - 1.0]
    must_have = before[-1] if before else 0
    got = _anyreader_counts(recovered.path)
    assert got.get("/valve/voltage_command", 0) >= must_have, (got, must_have)
    assert got.get("/valve/voltage_command", 0) <= STEPS // 2 + 1 + 50
    cli = subprocess.run([str(executable("hb_bag", "bag_recover")), str(kill), "-o", str(tmp_path / "cli")],
                         capture_output=True, text=True, timeout=60)
    assert cli.returncode == 0 and "wrote" in cli.stdout, cli.stderr
    assert _anyreader_counts(tmp_path / "cli") == got
    with AnyReader([recovered.path]) as reader:
        conn = next(c for c in reader.connections if c.topic == "/bearing/state")
        stamps = [reader.deserialize(raw, conn.msgtype).header.stamp.nanosec for _, _, raw in
                  reader.messages(connections=[conn])]
    head = min(900, must_have)                             # the first (up to) 0.9 s of sim time: in order, no gap
    assert len(stamps) >= head and np.all(np.diff(stamps[:head]) == 1_000_000)
    assert topics.DIAGNOSTICS in got


def test_recorder_matches_best_effort_and_transient_local_publishers(tmp_path, probe):
    """A best-effort publisher (which a reliable reader would not match) and a latched one are both recorded."""
    from hb_common import messages
    from hb_msgs.msg import BearingLoad, ShaftState
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    best_effort = probe.node.create_publisher(ShaftState, "qos_test/best_effort", QoSProfile(
        depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    latched = probe.node.create_publisher(BearingLoad, "qos_test/latched", QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    latched.publish(messages.load_msg(123, (42.0, 0.5)))        # before the recorder exists
    recorder = DiagnosticsProbe(probe.node).of("/bag_recorder")
    bag = tmp_path / "bag"
    rec = NodeProcess("hb_bag", "bag_recorder", ros_args(parameters={
        "output": str(bag), "topics": "[qos_test/best_effort, qos_test/latched]"}), log_path=tmp_path / "rec.log")

    def seen() -> str:
        return f"{recorder} {rec.output_tail()}"
    try:
        rec.start()
        probe.spin_until(lambda: recorder.flag("links_matched"), "the recorder matching both publishers", rec, 60.0,
                         seen=seen)
        for k in range(20):
            best_effort.publish(messages.state_msg(k, np.zeros(4)))
            probe.executor.spin_once(timeout_sec=0.01)       # pacing, so best effort is not a burst
        probe.spin_until(lambda: recorder.int_value("count /qos_test/best_effort", 0) >= 15
                         and recorder.int_value("count /qos_test/latched") == 1, "the recorder receiving the messages",
                         rec, 60.0, seen=seen)
        rec.process.send_signal(signal.SIGTERM)
        assert rec.process.wait(20) == 0
    finally:
        if rec.process is not None and rec.process.poll() is None:
            rec.process.kill()
    import yaml
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    offered = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
               for t in meta["topics_with_message_count"]}
    assert offered["/qos_test/best_effort"][0]["reliability"] == "best_effort"
    assert offered["/qos_test/latched"][0]["durability"] == "transient_local"
    counts = _anyreader_counts(bag)
    assert counts["/qos_test/latched"] == 1
    assert counts["/qos_test/best_effort"] >= 15     # best effort over loopback: nearly all 20
