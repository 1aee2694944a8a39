"""Recorder throughput and CPU share: the bag_recorder process against a 1 kHz and a flat-out publisher.

    python bench/recorder_throughput.py [--seconds 10] [--flood 20000]   (after `source scripts/env.sh`)

Starts the installed ``bag_recorder`` as its own process and, in this process, publishes
the five hb rig topics (a) at 1 kHz each for ``--seconds`` (absolute deadlines), then
(b) ``--flood`` messages per topic as fast as possible. Prints, per phase, messages
published and recorded per topic (read back from the bag), the recorder's receive rate
and its CPU share (user + system time of its process over the wall time of the phase,
from /proc; 100 % = one core).
"""

from __future__ import annotations

import argparse
import os
import signal
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from hb_common import messages, qos, topics
from hb_experiments.processes import NodeProcess, ros_args
from hb_msgs.msg import BearingLoad, RecessPressure, ShaftState, ValveVoltage
from rosbags.rosbag2 import Reader

TOPICS = {topics.STATE: ShaftState, topics.RECESS_PRESSURE: RecessPressure, topics.LOAD: BearingLoad,
          topics.PRESSURE_COMMAND: RecessPressure, topics.VOLTAGE_COMMAND: ValveVoltage}


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def sample(topic: str, k: int):
    stamp = k * 1_000_000
    if topic == topics.STATE:
        return messages.state_msg(stamp, np.array([1e-6, 0.0, -1e-6, 0.0]))
    if topic == topics.LOAD:
        return messages.load_msg(stamp, (100.0, 0.6))
    if topic == topics.VOLTAGE_COMMAND:
        return messages.voltage_msg(stamp, np.full(4, 3.0))
    return messages.pressure_msg(stamp, np.full(4, 1.5e6))


def run_phase(name: str, count: int, period: float | None, out: Path) -> None:
    rec = NodeProcess("hb_bag", "bag_recorder",
                      ros_args(parameters={"output": str(out), "topics": "[" + ",".join(TOPICS) + "]"}),
                      log_path=out.with_suffix(".log")).start()
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_publisher", context=context)
    pubs = {t: node.create_publisher(cls, t, qos.RIG_DATA) for t, cls in TOPICS.items()}
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            raise RuntimeError("the recorder did not subscribe within 30 s")
        time.sleep(0.05)
    time.sleep(0.5)                      # let the last reader finish matching every writer
    msgs = {t: [sample(t, k) for k in range(min(count, 1000))] for t in TOPICS}
    cpu0, t0 = cpu_seconds(rec.process.pid), time.monotonic()
    next_t = t0
    for k in range(count):
        for t, p in pubs.items():
            p.publish(msgs[t][k % len(msgs[t])])
        if period is not None:
            next_t += period
            pause = next_t - time.monotonic()
            if pause > 0:
                time.sleep(pause)
    wall = time.monotonic() - t0
    time.sleep(1.0)                      # the recorder drains its queues
    cpu = cpu_seconds(rec.process.pid) - cpu0
    rec.process.send_signal(signal.SIGTERM)
    rec.process.wait(30)
    node.destroy_node()
    rclpy.shutdown(context=context)
    with Reader(out) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    total = sum(counts.values())
    print(f"{name}: published {count} per topic ({5 * count} in {wall:.2f} s, {5 * count / wall:,.0f} msg/s); "
          f"recorded {counts}; lost {5 * count - total}; recorder CPU {100 * cpu / wall:.0f} % of one core "
          f"({cpu:.2f} s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--flood", type=int, default=20000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run_phase("1 kHz on 5 topics", round(args.seconds * 1000), 1e-3, Path(tmp) / "rate")
        run_phase("flat out on 5 topics", args.flood, None, Path(tmp) / "flood")


if __name__ == "__main__":
    main()
