"""``ros2 run hb_bag bag_recorder``: records topics to an MCAP bag, as received.

A stand-in for ``ros2 bag record``, which is not on the Python index. Each topic is
subscribed to once a publisher of it appears, with the QoS that matches its publishers
(``recording.matching_qos``) and the type they publish; the serialized (CDR) message is
written straight to the bag, nothing is deserialised. Message definitions go into the bag
(hb_msgs from the installed .msg files, the rest from rosbags' Kilted store). Timestamps
are receive times on the node clock (simulated with ``use_sim_time``), as
``ros2 bag record --use-sim-time`` does.

Every ``flush_period`` of wall time the messages so far are written out as a complete
MCAP chunk, so a killed recorder loses at most that much (``bag_recover`` rebuilds the
bag). SIGINT and SIGTERM close the bag cleanly. Per-topic counts go to /diagnostics
and, at exit, to the log.
"""

from __future__ import annotations

import importlib
from datetime import datetime
from pathlib import Path
from typing import Callable

from hb_common import qos, topics
from hb_common.clock import ros_now_ns
from hb_common.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher, StatusReport
from hb_common.node_main import run_node
from hb_core.param_spec import ParamSpec
from hb_common.params import declare_parameters
from hb_common.timer_callback import timer_callback
from hb_model.errors import ParameterError
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from hb_bag.bag import BagError, BagWriter
from hb_bag.recording import OfferedQos, count_summary, matching_qos

DEFAULT_TOPICS = topics.RIG_TOPICS + (topics.CLOCK, topics.DIAGNOSTICS)

RECORDER_PARAMETERS = (
    ParamSpec("output", "", "bag directory to create (empty: runs/<timestamp>/bag under the working directory)"),
    ParamSpec("topics", DEFAULT_TOPICS, "topics to record (relative names resolve in the node's namespace); "
                                        "each is subscribed to when its first publisher appears"),
    ParamSpec("flush_period", 0.5, "wall time between writing the buffered messages to the file as a complete "
                                   "chunk: what a killed recorder can lose at most", "s", low=0.01, high=10.0),
    ParamSpec("discovery_period", 0.05, "wall time between looks for publishers of topics not yet subscribed",
              "s", low=0.01, high=10.0),
)


def message_class(msgtype: str) -> type:
    """The generated Python class of 'pkg/msg/Name'."""
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


class BagRecorder(Node):
    def __init__(self, node_name: str = "bag_recorder", **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        p = declare_parameters(self, RECORDER_PARAMETERS)
        if not p["topics"] or any(not t for t in p["topics"]):
            raise ParameterError("topics", p["topics"], "a non-empty list of topic names")
        out = p["output"] or str(Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S") / "bag")
        self.wanted = {self.resolve_topic_name(t) for t in p["topics"]}
        try:
            self.writer = BagWriter(out, [])
        except (OSError, BagError) as err:
            raise ParameterError("output", out, f"a bag directory that can be created ({err})") from err
        self.path = self.writer.path
        self.subscriptions_by_topic: dict[str, Subscription] = {}
        self.refused: dict[str, str] = {}
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p["discovery_period"], timer_callback(self.discover), clock=steady)
        self.create_timer(p["flush_period"], timer_callback(self.flush), clock=steady)
        self._stop_logged = False
        self.discover()
        self.diagnostics = DiagnosticsPublisher(self, self.report, period=0.2)
        self.get_logger().info(f"recording {sorted(self.wanted)} to {self.path}")

    def discover(self) -> None:
        """Subscribe to every wanted topic that has publishers now, with their QoS and type."""
        for topic in sorted(self.wanted - self.subscriptions_by_topic.keys() - self.refused.keys()):
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            types = {i.topic_type for i in infos}
            if len(types) > 1:
                self.refused[topic] = f"publishers of {len(types)} types: {sorted(types)}"
                self.get_logger().error(f"not recording {topic}: {self.refused[topic]}")
                continue
            msgtype = types.pop()
            offered = [OfferedQos(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE,
                                  i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL) for i in infos]
            match = matching_qos(offered)
            profile = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=qos.RIG_DATA_DEPTH,
                reliability=ReliabilityPolicy.RELIABLE if match.reliable else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if match.transient_local else DurabilityPolicy.VOLATILE)
            try:
                self.writer.add_connection(topic, msgtype, [_bag_qos(i.qos_profile) for i in infos[:1]])
                cls = message_class(msgtype)
            except (BagError, ImportError, AttributeError, ValueError) as err:
                self.refused[topic] = str(err)
                self.get_logger().error(f"not recording {topic}: {err}")
                continue
            self.subscriptions_by_topic[topic] = self.create_subscription(
                cls, topic, self._writer_for(topic), profile, raw=True)

    def flush(self) -> None:
        """Periodic flush; a writer that stopped (disk full) is reported once, loudly, and the node runs on."""
        self.writer.flush()
        if self.writer.stopped and not self._stop_logged:
            self._stop_logged = True
            self.get_logger().error(f"recording stopped: {self.writer.stopped}; {self.path} closed with "
                                    f"{count_summary(self.writer.counts)}; later messages are dropped and counted")
            self.diagnostics.publish()

    def _writer_for(self, topic: str) -> Callable[[bytes], None]:
        now_ns = ros_now_ns(self)       # real time: the system clock read directly (hb_common.clock)
        write = self.writer.write

        def on_message(cdr: bytes) -> None:
            write(topic, now_ns(), cdr)
        return on_message

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.writer.counts)

    def ready(self, expected: set[str] | None = None) -> bool:
        """Every topic of ``expected`` (resolved names; default: all wanted) subscribed and matched."""
        want = self.wanted if expected is None else expected
        subs = self.subscriptions_by_topic
        return all(t in subs and subs[t].get_publisher_count() > 0 for t in want)

    def links_matched(self) -> bool:
        return self.ready(self.wanted - {topics.DIAGNOSTICS})

    def report(self) -> StatusReport:
        values: dict[str, object] = {f"count {t}": n for t, n in sorted(self.writer.counts.items())}
        waiting = sorted(self.wanted - self.subscriptions_by_topic.keys() - self.refused.keys())
        values["links_matched"] = self.links_matched()
        values["bag"] = str(self.path)
        values["waiting_for"] = ", ".join(waiting) or "-"
        values.update({f"refused {t}": why for t, why in self.refused.items()})
        values["dropped"] = self.writer.dropped
        values["space_left_bytes"] = self.writer.space_left() if self.path.exists() else 0
        if self.writer.stopped:
            return ERROR, f"recording stopped: {self.writer.stopped}", values
        if self.refused:
            return WARN, f"not recording {sorted(self.refused)}", values
        return (OK, "recording", values) if not waiting else (WARN, "waiting for publishers", values)

    def destroy_node(self) -> None:
        if not self.writer.closed and not self.writer.stopped:
            self.writer.close()
            self.get_logger().info(f"closed {self.path}: {count_summary(self.writer.counts)}")
        super().destroy_node()


def _bag_qos(profile: QoSProfile) -> Qos:
    """rosbags' record of an offered QoS profile (stored in the bag's metadata); the enums share rmw's values."""
    default = QosTime(0, 0)
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)), deadline=default, lifespan=default,
               liveliness=QosLiveliness(int(profile.liveliness)), liveliness_lease_duration=default,
               avoid_ros_namespace_conventions=False)


def main(args: list[str] | None = None) -> int:
    return run_node(BagRecorder, args)


if __name__ == "__main__":
    raise SystemExit(main())
