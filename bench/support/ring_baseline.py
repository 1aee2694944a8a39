"""The bare rclpy ring: what 1 kHz costs on this machine with no project code (the baseline).

    python bench/support/ring_baseline.py [--duration 60]      (after `source scripts/env.sh`)

A timer-driven "plant" publishes a 4-double message (std_msgs/Float64MultiArray, reliable)
every millisecond; two relay nodes pass it on; the plant times each message back (the
latency of that cycle). Three ways: three processes, the same under ``chrt -f 50``, and
the three nodes in one process with one EventsExecutor. bench/realtime_loop.py runs these
rows beside the project's graph in the same invocation; this file is also the node
process (``--role``).

``--shape rig`` sends the rig's messages instead of one per hop, still with no project code: the
plant publishes a load (3 doubles) before each state and a pressure (4 doubles, no reader) after it,
and in lockstep a /clock-typed message on a topic of its own after the state, which both relays read
as a time source does (best effort, depth 1, a callback that keeps it); the first relay answers once
it has the load and the state of a count. So a ratio to this ring is the project's code against the
same messages per step, where a ratio to the plain ring also counts the contract's extra messages.

``--pace answer`` is the lockstep counterpart: the plant sends the next message as soon as
the previous one is back, so rounds per second is the most a three-hop Python ring closes
here (bench/lockstep_throughput.py prints it beside the graph's steps per second).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TOPICS = ("ring/a", "ring/b", "ring/c")
"""plant -> a -> relay 1 -> b -> relay 2 -> c -> plant"""
RIG_SHAPE_TOPICS = ("ring/load", "ring/pressure", "ring/clock")
"""--shape rig: the load before a, the pressure after it, the clock (lockstep) after it"""


def _nodes(role: str, duration: float, out: Path | None, pace: str = "timer", trace: Path | None = None,
           shape: str = "ring"):
    import rclpy
    from hb_core.hop_budget import ARRIVED, DESERIALISED, PUBLISH_CALLED, SENT, SERIALISED, EventLog
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message, serialize_message
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock as ClockMsg
    from std_msgs.msg import Float64MultiArray
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    time_source_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    rig = shape == "rig"
    clock = rig and pace == "answer"
    log = EventLog()

    def traced_publish(pub, msg) -> None:
        """The project's traced publish (hb_common.hop_trace), keyed by the ring's count, data[0]."""
        called = time.monotonic_ns()
        raw = serialize_message(msg)
        serialised = time.monotonic_ns()
        pub.publish(raw)
        sent = time.monotonic_ns()
        topic = log.topic_index(pub.topic_name)
        for event, t in ((PUBLISH_CALLED, called), (SERIALISED, serialised), (SENT, sent)):
            log.add(int(msg.data[0]), topic, event, t)

    def traced_subscription(node, topic: str, callback) -> None:
        index = log.topic_index(node.resolve_topic_name(topic))

        def on_raw(raw: bytes) -> None:
            arrived = time.monotonic_ns()
            msg = deserialize_message(raw, Float64MultiArray)
            log.add(int(msg.data[0]), index, ARRIVED, arrived)
            log.add(int(msg.data[0]), index, DESERIALISED, time.monotonic_ns())
            callback(msg)
        node.create_subscription(Float64MultiArray, topic, on_raw, qos, raw=True)

    def publisher(node, topic: str):
        """(the publisher, its publish: traced or rclpy's own)"""
        pub = node.create_publisher(Float64MultiArray, topic, qos)
        return pub, ((lambda msg: traced_publish(pub, msg)) if trace else pub.publish)

    def subscription(node, topic: str, callback) -> None:
        if trace:
            traced_subscription(node, topic, callback)
        else:
            node.create_subscription(Float64MultiArray, topic, callback, qos)

    class Relay(Node):
        def __init__(self, i: int) -> None:
            super().__init__(f"ring_relay{i}")
            self.pub, publish = publisher(self, TOPICS[i + 1])
            if rig and i == 0:      # the controller's place: answers once the load and the state of a count are in
                self.loads: set[float] = set()
                self.states: dict[float, Float64MultiArray] = {}

                def paired(k: float) -> None:
                    if k in self.loads and k in self.states:
                        self.loads.discard(k)
                        publish(self.states.pop(k))
                subscription(self, RIG_SHAPE_TOPICS[0], lambda m: (self.loads.add(m.data[0]), paired(m.data[0])))
                subscription(self, TOPICS[i], lambda m: (self.states.__setitem__(m.data[0], m), paired(m.data[0])))
            else:
                subscription(self, TOPICS[i], publish)
            if clock:
                self.time = None
                self.create_subscription(ClockMsg, RIG_SHAPE_TOPICS[2], lambda m: setattr(self, "time", m.clock),
                                         time_source_qos)

    class Plant(Node):
        def __init__(self) -> None:
            super().__init__("ring_plant")
            self.pub, self.publish = publisher(self, TOPICS[0])
            if rig:
                self.pub_load = self.create_publisher(Float64MultiArray, RIG_SHAPE_TOPICS[0], qos)
                self.pub_pressure = self.create_publisher(Float64MultiArray, RIG_SHAPE_TOPICS[1], qos)
                self.pub_clock = self.create_publisher(ClockMsg, RIG_SHAPE_TOPICS[2], qos)
            subscription(self, TOPICS[2], self.on_back)
            self.sent: dict[int, int] = {}
            self.latency: list[int] = []
            self.k = 0
            self.missed = 0
            self.next_ns = 0
            self.started = False
            self.done = False
            self.timer = self.create_timer(1e-3, self.tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

        def links(self) -> bool:
            return self.pub.get_subscription_count() > 0 and self.count_publishers(TOPICS[2]) > 0

        def tick(self) -> None:
            now = time.monotonic_ns()
            if not self.started:
                if not self.links():
                    return
                self.started, self.t0, self.next_ns = True, now, now
                if pace == "answer":
                    self.send(now)
                    return
            if pace == "answer":
                if now - self.last_send_ns > 200_000_000:       # lost while the ring matched: send anew
                    self.missed += 1
                    self.send(now)
                return
            if now - self.next_ns >= 1_000_000:
                skipped = (now - self.next_ns) // 1_000_000
                self.missed += skipped
                self.next_ns += skipped * 1_000_000
            self.next_ns += 1_000_000
            self.send(now)

        def send(self, now: int) -> None:
            self.sent[self.k] = self.last_send_ns = now
            if rig:
                self.pub_load.publish(Float64MultiArray(data=[float(self.k), 0.0, 0.0]))
            self.publish(Float64MultiArray(data=[float(self.k), 0.0, 0.0, 0.0]))
            if clock:
                self.pub_clock.publish(ClockMsg(clock=Time(sec=self.k // 1000, nanosec=self.k % 1000 * 1_000_000)))
            if rig:
                self.pub_pressure.publish(Float64MultiArray(data=[float(self.k), 0.0, 0.0, 0.0, 0.0]))
            self.k += 1
            if now - self.t0 >= duration * 1e9:
                self.done = True

        def on_back(self, msg) -> None:
            now = time.monotonic_ns()
            sent = self.sent.pop(int(msg.data[0]), None)
            if sent is not None:
                self.latency.append(now - sent)
            if pace == "answer" and not self.done:
                self.send(now)

        def result(self) -> dict[str, object]:
            return {"cycles": self.k, "missed_deadlines": int(self.missed), "latency_ns": self.latency,
                    "wall_s": (time.monotonic_ns() - self.t0) / 1e9}

    make = {"plant": [Plant], "relay1": [lambda: Relay(1)], "relay0": [lambda: Relay(0)],
            "all": [Plant, lambda: Relay(0), lambda: Relay(1)]}[role]
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    with rclpy.init():
        nodes = [m() for m in make]
        executor = EventsExecutor()
        for n in nodes:
            executor.add_node(n)
        plant = nodes[0] if isinstance(nodes[0], Plant) else None
        try:
            while rclpy.ok() and not (plant is not None and plant.done):
                executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass        # the runner stops the relays with SIGINT once the plant is done
        if plant is not None and out is not None:
            out.write_text(json.dumps(plant.result()))
        if trace is not None:
            log.save(trace / f"{role}-{os.getpid()}.npz")
        executor.shutdown()


def figures(result: dict, period_ns: int = 1_000_000) -> dict[str, float]:
    """p50/p99/max (us), share of cycles answered within the period, missed deadlines."""
    lat = np.asarray(result["latency_ns"], dtype=float)
    cycles = max(int(result["cycles"]), 1)
    return {"p50_us": float(np.percentile(lat, 50) / 1e3), "p99_us": float(np.percentile(lat, 99) / 1e3),
            "max_us": float(lat.max() / 1e3), "on_time": float(np.count_nonzero(lat <= period_ns) / cycles),
            "missed": int(result["missed_deadlines"]), "cycles": cycles}


def stop_all(procs: list[subprocess.Popen[bytes]], roles: list[str], grace: float = 10.0) -> None:
    """SIGINT to every process still running; one not ended ``grace`` s later is killed and named on stderr
    (a relay left behind would relay the next ring's messages too, and skew every later row)."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p, role in zip(procs, roles, strict=True):
        try:
            p.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            print(f"ring_baseline: the {role} process did not end {grace:g} s after SIGINT; killed", file=sys.stderr)
            p.kill()
            p.wait()


def run_ring(mode: str, duration: float, pace: str = "timer", trace: Path | None = None,
             shape: str = "ring") -> dict[str, float]:
    """One ring run: mode 'three' (three processes), 'three_rt' (the same, chrt -f 50), 'one' (one process);
    pace 'timer' (1 kHz) or 'answer' (lockstep: the next message once the last is back; adds rounds_per_s);
    with ``trace``, each process stamps every step as the project's traced nodes do (hb_common.hop_trace) and
    leaves its log there; ``shape`` 'rig': the rig's messages per step (the module's docstring)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "ring.json"
        me = [sys.executable, str(Path(__file__).resolve()), "--duration", str(duration), "--pace", pace,
              "--shape", shape, *(["--trace", str(trace)] if trace else [])]
        prefix = ["chrt", "-f", "50"] if mode == "three_rt" else []
        roles = ["all"] if mode == "one" else ["relay1", "relay0", "plant"]
        procs = [subprocess.Popen([*prefix, *me, "--role", r, "--out", str(out)], stdin=subprocess.DEVNULL)
                 for r in roles]
        try:
            procs[-1].wait(timeout=duration + 60)
        finally:
            stop_all(procs, roles)
        result = json.loads(out.read_text())
        f = figures(result)
        if pace == "answer":
            f["rounds_per_s"] = len(result["latency_ns"]) / result["wall_s"]
        return f


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of each ring run")
    parser.add_argument("--role", choices=("plant", "relay0", "relay1", "all"), help=argparse.SUPPRESS)
    parser.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--trace", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--pace", choices=("timer", "answer"), default="timer",
                        help="timer: 1 kHz; answer: lockstep, the next message once the last is back")
    parser.add_argument("--shape", choices=("ring", "rig"), default="ring",
                        help="ring: one message a hop; rig: the rig's messages per step, no project code")
    args, _ = parser.parse_known_args()
    if args.role:
        _nodes(args.role, args.duration, args.out, args.pace, args.trace, args.shape)
        return
    if args.pace == "answer":
        for mode in ("three", "one"):
            f = run_ring(mode, args.duration, "answer", shape=args.shape)
            print(f"bare ring lockstep {mode:5s} load {os.getloadavg()[0]:.2f}: {f['rounds_per_s']:.0f} rounds/s, "
                  f"round p50 {f['p50_us']:.0f} us, p99 {f['p99_us']:.0f} us")
        return
    for mode in ("three", "three_rt", "one"):
        f = run_ring(mode, args.duration, shape=args.shape)
        print(f"bare ring {mode:8s} load {os.getloadavg()[0]:.2f}: p50 {f['p50_us']:.0f} us, p99 {f['p99_us']:.0f} "
              f"us, max {f['max_us']:.0f} us, {100 * f['on_time']:.2f} % within 1 ms, {f['missed']} missed")


if __name__ == "__main__":
    main()
