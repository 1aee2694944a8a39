"""``ros2 run hb_bag bag_replay``: publishes a bag's topics into the graph.

``mode: lockstep`` publishes one recorded step (all messages of one stamp, ``/clock``
included when it is replayed) and waits until the graph answers it on ``answer_topic``
with the same stamp, as the lockstep plant does (resending a step that stays
unanswered for ``retry_period``); the graph then runs as fast as it can. ``mode: timed``
publishes every message at its recorded receive time divided by ``rate``. Messages go
out as recorded (raw CDR). With ``wait_for_start`` the node waits for ``~/start``.
"""

from __future__ import annotations

import time

from hb_common import messages, qos, topics
from hb_common.messages import TOPIC_TYPES
from hb_common.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher, StatusReport
from hb_common.node_main import run_node
from hb_core.param_spec import ParamSpec
from hb_common.params import declare_parameters
from hb_common.readiness import ReadinessService, input_waits, links_ready, output_waits, waiting_for
from hb_common.timer_callback import timer_callback
from hb_core.run_span import RunSpan
from hb_model.errors import ParameterError
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_srvs.srv import Trigger

from hb_bag.bag import BagError
from hb_bag.recorder_node import message_class
from hb_bag.replay import load_recording

REPLAY_PARAMETERS = (
    ParamSpec("bag", "", "bag directory to replay"),
    ParamSpec("topics", (topics.CLOCK, topics.LOAD, topics.RECESS_PRESSURE, topics.STATE),
              "topics to publish from the bag (default: the plant's outputs, for controller-in-the-loop)"),
    ParamSpec("mode", "lockstep", "lockstep: next step once the graph answered; timed: recorded timing / rate",
              choices=("lockstep", "timed")),
    ParamSpec("rate", 1.0, "timed mode: speed-up factor of the recorded timing", low=1.0e-3, high=1.0e3),
    ParamSpec("answer_topic", topics.VOLTAGE_COMMAND, "lockstep: the topic whose message of stamp t_k "
                                                      "releases step k+1"),
    ParamSpec("wait_for_start", False, "wait for a call of ~/start (std_srvs/Trigger) before the first step"),
    ParamSpec("retry_period", 0.5, "lockstep: wall time after which an unanswered step is sent again", "s",
              low=0.01, high=60.0),
)


class BagReplay(Node):
    def __init__(self) -> None:
        super().__init__("bag_replay")
        p = declare_parameters(self, REPLAY_PARAMETERS)
        if not p["bag"]:
            raise ParameterError("bag", p["bag"], "the path of a bag directory")
        names = [self.resolve_topic_name(t) for t in p["topics"]]
        try:
            self.recording = load_recording(p["bag"], names)
        except BagError as err:
            raise ParameterError("bag", p["bag"], f"a readable bag with the topics {names} ({err})") from err
        self.p = p
        self.lockstep = p["mode"] == "lockstep"
        self.publishers_by_topic = {t: self.create_publisher(message_class(m), t, qos.RIG_DATA)
                                    for t, m in self.recording.msgtypes.items()}
        answer = self.resolve_topic_name(p["answer_topic"])
        if p["answer_topic"] not in TOPIC_TYPES:
            raise ParameterError("answer_topic", p["answer_topic"], f"one of {sorted(TOPIC_TYPES)}")
        self.sub_answer = self.create_subscription(TOPIC_TYPES[p["answer_topic"]], answer, self.on_answer,
                                                   qos.RIG_DATA) if self.lockstep else None
        self.next_step = 0
        self.started = False
        self.complete = False
        self.retransmissions = 0
        self.start_requested = not p["wait_for_start"]
        self._last_send = 0.0
        self.run_span = RunSpan()
        """from the start to the last step answered (lockstep) or published"""
        if p["wait_for_start"]:
            self.create_service(Trigger, "~/start", self.on_start)
        self.create_timer(0.001 if not self.lockstep else 0.01, timer_callback(self.tick),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.diagnostics = DiagnosticsPublisher(self, self.report)
        self.readiness = ReadinessService(self, links_ready(self.links_waiting))
        self.get_logger().info(f"bag_replay: {len(self.recording.steps)} steps of {names} from {p['bag']}, "
                               f"{p['mode']}")

    def on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = True, "started"
        self.start_requested = True
        return response

    def links_waiting(self) -> list[str]:
        """Someone takes the replayed data (not every topic need have a subscriber), every reader known is
        matched and, in lockstep, an answer is heard."""
        subscribed = any(pub.get_subscription_count() > 0 for t, pub in self.publishers_by_topic.items()
                         if t != topics.CLOCK)
        return waiting_for(None if subscribed else "a reader of the replayed topics",
                           *(output_waits(self, pub) for pub in self.publishers_by_topic.values()),
                           input_waits(self.sub_answer) if self.sub_answer is not None else None)

    def links_matched(self) -> bool:
        return not self.links_waiting()

    def publish_step(self, k: int) -> None:
        for topic, cdr in self.recording.steps[k].messages:
            self.publishers_by_topic[topic].publish(cdr)
        self._last_send = time.monotonic()

    def tick(self) -> None:
        if self.complete:
            return
        if not self.started:
            if self.start_requested and self.links_matched():
                self.started = True
                self.run_span.start()
                if self.lockstep:
                    self.publish_step(0)
            return
        if self.lockstep:
            if time.monotonic() - self._last_send > self.p.retry_period:
                self.retransmissions += 1
                self.publish_step(self.next_step)
            return
        steps = self.recording.steps
        first = steps[0].log_time_ns
        elapsed_ns = (time.monotonic_ns() - self.run_span.started_ns) * self.p.rate
        while self.next_step < len(steps) and steps[self.next_step].log_time_ns - first <= elapsed_ns:
            self.publish_step(self.next_step)
            self.next_step += 1
        if self.next_step >= len(steps):
            self.run_span.end()
            self.complete = True

    def on_answer(self, msg: object) -> None:
        if not self.started or self.complete:
            return
        if messages.stamp_to_ns(msg.header.stamp) != self.recording.steps[self.next_step].stamp_ns:  # type: ignore[attr-defined]
            return
        self.next_step += 1
        if self.next_step >= len(self.recording.steps):
            self.run_span.end()
            self.complete = True
            self.get_logger().info(f"replay complete after {self.next_step} steps")
            return
        self.publish_step(self.next_step)

    def report(self) -> StatusReport:
        values: dict[str, object] = {"step": self.next_step, "steps": len(self.recording.steps),
                                     "complete": self.complete, "links_matched": self.links_matched(),
                                     "retransmissions": self.retransmissions}
        if self.complete:
            values.update(self.run_span.values())
            return OK, "experiment complete", values
        if not self.started:
            return WARN, "waiting for start" if not self.start_requested else "waiting for links", values
        if self.lockstep and time.monotonic() - self._last_send > 1.0:
            return ERROR, f"stalled: no answer for step {self.next_step}", values
        return OK, "replaying", values


def main(args: list[str] | None = None) -> int:
    return run_node(BagReplay, args)


if __name__ == "__main__":
    raise SystemExit(main())
