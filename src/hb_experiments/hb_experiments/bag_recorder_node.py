"""``ros2 run hb_experiments bag_recorder``: records rig topics to an MCAP bag.

A stand-in for ``ros2 bag record``, which is not on the Python index: raw (CDR)
subscriptions written straight to a rosbags writer, so nothing is deserialised on
the way. Timestamps are receive times on the node clock (simulated with
``use_sim_time``), as ``ros2 bag record --use-sim-time`` does.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

from hb_common import qos, topics
from hb_common.diagnostics import OK, WARN, DiagnosticsPublisher, StatusReport
from hb_common.messages import TOPIC_TYPES, type_name
from hb_common.node_main import run_node
from hb_common.param_spec import ParamSpec
from hb_common.params import declare_parameters
from hb_model.errors import ParameterError
from rclpy.node import Node

from hb_experiments.bag import BagWriter

DEFAULT_TOPICS = topics.RIG_TOPICS + (topics.CLOCK, topics.DIAGNOSTICS)

RECORDER_PARAMETERS = (
    ParamSpec("output", "", "bag directory to create (empty: runs/<timestamp>/bag under the working directory)"),
    ParamSpec("topics", DEFAULT_TOPICS, f"topics to record, from {sorted(TOPIC_TYPES)}"),
)


class BagRecorder(Node):
    def __init__(self, node_name: str = "bag_recorder", **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        p = declare_parameters(self, RECORDER_PARAMETERS)
        unknown = [t for t in p["topics"] if t not in TOPIC_TYPES]
        if unknown or not p["topics"]:
            raise ParameterError("topics", p["topics"], f"a non-empty list from {sorted(TOPIC_TYPES)}")
        out = p["output"] or str(Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S") / "bag")
        names = {t: self.resolve_topic_name(t) for t in p["topics"]}
        self.writer = BagWriter(out, [(names[t], type_name(TOPIC_TYPES[t])) for t in p["topics"]])
        self.path = self.writer.path
        self._subs = []
        for t in p["topics"]:
            profile = qos.DIAGNOSTICS if t == topics.DIAGNOSTICS else qos.RIG_DATA
            self._subs.append(self.create_subscription(
                TOPIC_TYPES[t], t, self._writer_for(names[t]), profile, raw=True))
        self.diagnostics = DiagnosticsPublisher(self, self.report, period=0.2)
        self.get_logger().info(f"recording {len(names)} topics to {self.path}")

    def _writer_for(self, topic: str):
        clock = self.get_clock()
        write = self.writer.write

        def on_message(cdr: bytes) -> None:
            write(topic, clock.now().nanoseconds, cdr)
        return on_message

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.writer.counts)

    def links_matched(self) -> bool:
        return all(s.get_publisher_count() > 0 for s in self._subs if s.topic_name != topics.DIAGNOSTICS)

    def report(self) -> StatusReport:
        values = {f"count {t}": n for t, n in self.writer.counts.items()}
        values["links_matched"] = self.links_matched()
        values["bag"] = str(self.path)
        return (OK, "recording", values) if self.links_matched() else (WARN, "waiting for publishers", values)

    def destroy_node(self) -> None:
        self.writer.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(BagRecorder, args)


if __name__ == "__main__":
    raise SystemExit(main())
