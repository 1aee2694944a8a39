"""Cores of hb_bag without ROS: QoS matching, recovery of a cut-off bag, replay grouping.

Bags here are real MCAP bags written by ``BagWriter`` (rosbags) and read back by rosbags."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from hb_bag.bag import BagError, BagWriter, rig_typestore
from hb_bag.recording import OfferedQos, matching_qos
from hb_bag.recovery import recover_bag
from hb_bag.replay import load_recording
from hb_common.messages import TOPIC_TYPES  # noqa: F401  (hb_msgs must be importable: the type store reads it)
from rosbags.rosbag2 import Reader

T = 1e-3


def _write_voltage_bag(path, samples: int, topics=("/clock", "/bearing/recess_pressure", "/valve/voltage_command")):
    """A real bag of ``samples`` lockstep steps of the given topics, each carrying the step index."""
    from hb_common import messages
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    types = {"/valve/voltage_command": "hb_msgs/msg/ValveVoltage", "/bearing/recess_pressure":
             "hb_msgs/msg/RecessPressure", "/clock": "rosgraph_msgs/msg/Clock"}
    with BagWriter(path, [(t, types[t]) for t in topics]) as w:
        for k in range(samples):
            stamp = k * 1_000_000
            if "/clock" in topics:
                w.write("/clock", stamp, serialize_message(Clock(clock=messages.ns_to_stamp(stamp))))
            if "/bearing/recess_pressure" in topics:
                msg = messages.pressure_msg(stamp, np.full(4, k))
                w.write("/bearing/recess_pressure", stamp, serialize_message(msg))
            if "/valve/voltage_command" in topics:
                w.write("/valve/voltage_command", stamp, serialize_message(messages.voltage_msg(stamp, np.full(4, k))))

def test_matching_qos_is_reliable_only_if_every_publisher_is():
    r, b = OfferedQos(True, False), OfferedQos(False, False)
    assert matching_qos([r, r]) == OfferedQos(True, False)
    assert matching_qos([r, b]).reliable is False
    assert matching_qos([OfferedQos(True, True), OfferedQos(True, False)]).transient_local is False
    assert matching_qos([OfferedQos(True, True)]).transient_local is True
    with pytest.raises(ValueError, match="no publisher"):
        matching_qos([])


def test_recover_rebuilds_a_bag_from_flushed_chunks_of_a_cut_off_file(tmp_path):
    from hb_common import messages
    from rclpy.serialization import serialize_message
    bag = tmp_path / "bag"
    w = BagWriter(bag, [("/valve/voltage_command", "hb_msgs/msg/ValveVoltage")])
    for k in range(300):
        w.write("/valve/voltage_command", k, serialize_message(messages.voltage_msg(k, np.full(4, k * 1.0))))
        if k in (99, 199):
            w.flush()
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    (crashed / mcap.name).write_bytes(data + b"\x05\x40\x00\x00")   # a record cut off after its header
    w.close()
    assert not (crashed / "metadata.yaml").exists()
    result = recover_bag(crashed)
    assert result.counts == {"/valve/voltage_command": 200} and result.stopped_at
    store = rig_typestore()
    with Reader(result.path) as r:
        got = [store.deserialize_cdr(raw, c.msgtype).voltage[0] for c, _, raw in r.messages()]
    assert got == [float(k) for k in range(200)]
    with pytest.raises(BagError, match=r"no \.mcap"):
        recover_bag(tmp_path / "nothing")
    shutil.rmtree(result.path)


def test_replay_groups_a_bag_into_steps_by_stamp_and_refuses_missing_topics(tmp_path):
    _write_voltage_bag(tmp_path / "bag", 50, topics=("/clock", "/bearing/recess_pressure", "/valve/voltage_command"))
    rec = load_recording(tmp_path / "bag", ["/clock", "/bearing/recess_pressure"])
    assert len(rec.steps) == 50
    assert [s.stamp_ns for s in rec.steps] == [k * 1_000_000 for k in range(50)]
    assert all([t for t, _ in s.messages] == ["/clock", "/bearing/recess_pressure"] for s in rec.steps)
    with pytest.raises(BagError, match="no topic"):
        load_recording(tmp_path / "bag", ["/bearing/state"])


class SmallDiskBagWriter(BagWriter):
    """A fake disk (the real one is far larger): ``budget`` bytes for the bag's files, the space left what they
    do not yet take. A file that would pass the budget is not refused here; the test checks it never did."""

    budget = 0

    def space_left(self) -> int:
        return self.budget - sum(f.stat().st_size for f in self.path.iterdir())


@pytest.mark.parametrize("flush_every", [50, 400, 100_000])
def test_a_full_disk_stops_the_writer_with_room_left_to_close_the_bag(tmp_path, flush_every):
    """The chunk may grow by 64 KiB between checks of the free space (flushed often, seldom, or only at 1 MiB):
    closing never needs more than the disk has left, and the bag is whole up to where it stopped."""
    from hb_common import messages
    from rclpy.serialization import serialize_message
    bag = tmp_path / "bag"
    budget = 2 << 20
    w = SmallDiskBagWriter(bag, [("/bearing/recess_pressure", "hb_msgs/msg/RecessPressure")])
    w.budget = budget
    k = 0
    while w.stopped is None:
        w.write("/bearing/recess_pressure", k, serialize_message(messages.pressure_msg(k, np.full(4, k))))
        k += 1
        if k % flush_every == 0:
            w.flush()
    for _ in range(10):
        w.write("/bearing/recess_pressure", k, b"")            # after the stop: dropped, counted (and the one
        #                                                      that stopped it, when a write did)
    used = sum(f.stat().st_size for f in bag.iterdir())
    assert w.stopped.startswith("disk full") and "closing failed" not in w.stopped, w.stopped
    assert used <= budget and w.dropped in (10, 11) and (bag / "metadata.yaml").exists(), (used, w.dropped)
    with Reader(bag) as r:
        assert sum(1 for _ in r.messages()) == w.counts["/bearing/recess_pressure"] > 5000
