"""``ros2 run hb_console foxglove_server``: the rig live in the Foxglove app (WebSocket, foxglove-sdk).

Every rig topic is a channel of raw CDR with its ``ros2msg`` schema (the app decodes hb_msgs
without a plug-in). A topic is subscribed (raw: nothing deserialised) only while a client
subscribes to its channel, with a best-effort reader that the rig's writers never wait for;
the callback only rate-limits and queues, and the console's own thread sends. The parameters
of the rig nodes are read and set through their own parameter services (a refusal comes back
as an error status with the node's reason), and the operator's actions call the rig's own
services (``hb_console.services``); the commission buttons start and stop the commissioning command
(``hb_console.commission_run``), its progress lines sent to the app as status messages. Health on
/diagnostics: clients, messages sent, rate-limited and dropped, the commissioning's state.
"""

from __future__ import annotations

import os
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any, Callable, Sequence

import foxglove
from foxglove import Channel, Schema
from foxglove.websocket import (Capability, ChannelView, Client, MessageSchema, Parameter, ParameterType, Service,
                                ServiceRequest, ServiceSchema, StatusLevel)
from hb_common import qos, topics
from hb_common.diagnostics import OK, WARN, DiagnosticsPublisher, StatusReport
from hb_common.messages import TOPIC_TYPES, type_name
from hb_common.node_main import run_node
from hb_common.params import declare_parameters
from hb_common.readiness import ReadinessService
from hb_common.timer_callback import timer_callback
from hb_model.errors import ParameterError
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import Parameter as RosParameter
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node, NodeNameNonExistentError
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from hb_console.commission_run import CommissioningRun, commission_command
from hb_console.config import CONSOLE_PARAMETERS
from hb_console.parameters import FLOAT_TYPES, ConversionError, foxglove_name, from_ros, split_name, to_ros
from hb_console.rate import RateLimiter, SendQueue, parse_rate_limits
from hb_console.schema import installed_schema_text
from hb_console.services import ACTIONS, CONSOLE_NODE, CONSOLE_SERVICES, STATE_ACTIVE, response_json

LIVE_VIEW = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
"""The console's reader of rig data: best effort, so no rig writer ever waits for it or resends to it."""

SUBSCRIPTION_CHECK_PERIOD = 0.05
"""s between the executor thread's looks at what the clients subscribe to."""

_TRIGGER_SCHEMA = {"type": "object", "title": "std_srvs/srv/Trigger_Request", "properties": {}}
_RESPONSE_SCHEMA = {"type": "object", "title": "std_srvs/srv/Trigger_Response",
                    "properties": {"success": {"type": "boolean"}, "message": {"type": "string"}}}


def _json_schema(schema: dict[str, Any]) -> MessageSchema:
    import json
    return MessageSchema(encoding="json", schema=Schema(name=str(schema["title"]), encoding="jsonschema",
                                                        data=json.dumps(schema).encode()))


class FoxgloveConsole(Node):
    """The Foxglove WebSocket server beside the rig graph (also the foxglove-sdk ServerListener)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(CONSOLE_NODE, **kwargs)
        self.p: Any = declare_parameters(self, CONSOLE_PARAMETERS)
        self.limiter = RateLimiter(parse_rate_limits(self.p.topic_rate_limits, self.p.rate_limit), self.p.rate_limit)
        self.queue: SendQueue[tuple[Channel, bytes, int]] = SendQueue(self.p.queue_capacity)
        self.sent = 0
        self.parameter_refusals = 0
        self.last_refusal = "-"
        self.actions: Counter[str] = Counter()
        self.commissioning = CommissioningRun(self._commission_line)
        """the commission button's command: the console stopping or dying does not stop it (a Ctrl-C in the
        console's terminal does: it reaches the command too)"""
        self._lock = threading.Lock()
        self._wanted: Counter[str] = Counter()
        self._live: dict[str, Any] = {}
        # the server's threads only note what clients want; a steady 20 Hz timer of the executor thread
        # subscribes (rclpy's EventsExecutor has no guard conditions; nothing is ever created off its thread)
        self._changed = threading.Event()
        self.create_timer(SUBSCRIPTION_CHECK_PERIOD, timer_callback(self._update_subscriptions),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._types: dict[str, int] = {}
        # channels: one per rig topic, in this node's namespace
        self.topics: dict[str, tuple[type, QoSProfile]] = {
            self.resolve_topic_name(t): (cls, LIVE_VIEW) for t, cls in TOPIC_TYPES.items()}
        self.topics[self.resolve_topic_name(topics.DIAGNOSTICS)] = (TOPIC_TYPES[topics.DIAGNOSTICS], qos.DIAGNOSTICS)
        self.topics[self.resolve_topic_name(topics.OUTPUTS_APPLIED)] = (Bool, qos.LATCHED)
        self.channels: dict[str, Channel] = {}
        for topic, (cls, _) in self.topics.items():
            name = type_name(cls)
            self.channels[topic] = Channel(topic, message_encoding="cdr", schema=Schema(
                name=name, encoding="ros2msg", data=installed_schema_text(name).encode()))
        self._by_channel_id = {ch.id(): t for t, ch in self.channels.items()}
        # the rig's own services the console calls
        self.start_client = self.create_client(Trigger, self.p.start_service)
        self.change_state = self.create_client(ChangeState, f"{self.p.hardware_plant}/change_state")
        self.get_state = self.create_client(GetState, f"{self.p.hardware_plant}/get_state")
        self.param_clients = {n: (self.create_client(ListParameters, f"{n}/list_parameters"),
                                  self.create_client(GetParameters, f"{n}/get_parameters"),
                                  self.create_client(SetParameters, f"{n}/set_parameters"))
                              for n in self.p.parameter_nodes}
        services = [Service(name, schema=ServiceSchema(f"hbrig/{key}", request=_json_schema(_TRIGGER_SCHEMA),
                                                       response=_json_schema(_RESPONSE_SCHEMA)),
                            handler=self._action_handler(key)) for key, name in CONSOLE_SERVICES.items()]
        try:
            self.server = foxglove.start_server(
                name="hbrig", host=self.p.host, port=self.p.port, server_listener=self,
                capabilities=[Capability.Parameters, Capability.Services], supported_encodings=["json"],
                services=services, message_backlog_size=self.p.queue_capacity)
        except RuntimeError as err:     # the address is taken or cannot be bound
            raise ParameterError("port", self.p.port, f"a free TCP port on {self.p.host} ({err})") from err
        self.port = self.server.port
        self._sender = threading.Thread(target=self._send_loop, name="console-sender", daemon=True)
        self._sender.start()
        self.diagnostics = DiagnosticsPublisher(self, self.report)
        self.readiness = ReadinessService(self, lambda: (True, f"serving ws://{self.p.host}:{self.port}"))
        self.get_logger().info(f"Foxglove console on ws://{self.p.host}:{self.port} ({len(self.channels)} channels)")

    # --- topics ------------------------------------------------------------------------------------------
    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        topic = self._by_channel_id.get(channel.id)
        if topic is not None:
            with self._lock:
                self._wanted[topic] += 1
            self._changed.set()

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        topic = self._by_channel_id.get(channel.id)
        if topic is not None:
            with self._lock:
                self._wanted[topic] = max(0, self._wanted[topic] - 1)
            self._changed.set()

    def _update_subscriptions(self) -> None:
        """Executor thread: subscribe to the topics some client wants, drop the others."""
        if not self._changed.is_set():
            return
        self._changed.clear()
        with self._lock:
            wanted = {t for t, n in self._wanted.items() if n > 0}
        for topic in wanted - set(self._live):
            cls, profile = self.topics[topic]
            self._live[topic] = self.create_subscription(cls, topic, self._forwarder(topic), profile,
                                                                  raw=True)
        for topic in set(self._live) - wanted:
            self.destroy_subscription(self._live.pop(topic))

    def _forwarder(self, topic: str) -> Callable[[bytes], None]:
        channel, limiter, queue = self.channels[topic], self.limiter, self.queue
        # one clock read per message: the log time is the admission instant on the wall clock (an offset
        # fixed at start), so log times are spaced exactly as the limiter saw them (with a read of each of
        # two clocks, two admitted messages could be logged closer together than 1/rate)
        wall_offset_ns = time.time_ns() - time.monotonic_ns()

        def forward(data: bytes) -> None:
            now_ns = time.monotonic_ns()
            if limiter.admit(topic, now_ns):
                queue.put((channel, data, now_ns + wall_offset_ns))
        return forward

    def _send_loop(self) -> None:
        while not self.queue.closed:
            item = self.queue.get(0.2)
            if item is not None:
                channel, data, stamp = item
                channel.log(data, log_time=stamp)
                self.sent += 1

    # --- waiting on the rig's services from the server's threads ---------------------------------------------
    def _call(self, client: Any, request: Any) -> Any:
        """Call a rig service from a server thread (the executor thread completes it); None if no answer."""
        if not client.wait_for_service(timeout_sec=self.p.service_timeout):
            return None
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        if not done.wait(self.p.service_timeout):
            client.remove_pending_request(future)
            return None
        return future.result()

    # --- parameters ----------------------------------------------------------------------------------------
    def _node_parameters(self, node: str, names: Sequence[str] | None, wait: bool = False) -> list[Parameter]:
        """The values of ``names`` (None: all) of ``node``. Without ``wait`` a node whose parameter service is
        not (yet) discovered gives none at once (a listing must not stall on a node that is not running);
        with it, the call waits ``service_timeout`` for the service, as a set must."""
        list_client, get_client, _ = self.param_clients[node]
        if not (wait or get_client.service_is_ready()):
            return []
        if names is None:
            listed = self._call(list_client, ListParameters.Request())
            if listed is None:
                return []
            names = list(listed.result.names)
        got = self._call(get_client, GetParameters.Request(names=list(names)))
        if got is None:
            return []
        out = []
        for name, value in zip(names, got.values, strict=False):
            full = foxglove_name(node, name)
            self._types[full] = value.type
            native = from_ros(value)
            if native is None:
                continue
            hint = None
            if value.type in FLOAT_TYPES:
                hint = ParameterType.Float64 if isinstance(native, float) else ParameterType.Float64Array
            out.append(Parameter(full, value=native, type=hint))
        return out

    def _by_node(self, names: Sequence[str]) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {}
        for full in names:
            try:
                node, name = split_name(full)
            except ConversionError:
                continue
            if node in self.param_clients:
                out.setdefault(node, []).append(name)
        return out

    def on_get_parameters(self, client: Client, param_names: list[str],
                          request_id: str | None = None) -> list[Parameter]:
        if not param_names:
            return [p for node in self.param_clients for p in self._node_parameters(node, None)]
        return [p for node, names in self._by_node(param_names).items() for p in self._node_parameters(node, names)]

    def on_set_parameters(self, client: Client, parameters: list[Parameter],
                          request_id: str | None = None) -> list[Parameter]:
        values = {p.name: p.get_value() for p in parameters}
        for node, names in self._by_node(list(values)).items():
            unknown = [n for n in names if foxglove_name(node, n) not in self._types]
            if unknown:     # a set right after start-up: the node's service may not be discovered yet
                self._node_parameters(node, unknown, wait=True)
            request, asked = SetParameters.Request(), []
            for name in names:
                full = foxglove_name(node, name)
                try:
                    value = to_ros(values[full], self._types[full], full)
                except (ConversionError, KeyError) as err:
                    self._refused(full, str(err) if isinstance(err, ConversionError) else "no such parameter")
                    continue
                request.parameters.append(RosParameter(name=name, value=value))
                asked.append(full)
            if not asked:
                continue
            answer = self._call(self.param_clients[node][2], request)
            if answer is None:
                for full in asked:
                    self._refused(full, f"{node} did not answer within {self.p.service_timeout:g} s")
                continue
            for full, result in zip(asked, answer.results, strict=False):
                if not result.successful:
                    self._refused(full, result.reason)
        return self.on_get_parameters(client, list(values))

    def _refused(self, name: str, reason: str) -> None:
        self.parameter_refusals += 1
        self.last_refusal = f"{name}: {reason}"
        self.get_logger().warning(f"set refused: {self.last_refusal}")
        self.server.publish_status(f"parameter {name} not set: {reason}", StatusLevel.Error)

    # --- operator actions ----------------------------------------------------------------------------------
    def _action_handler(self, key: str) -> Callable[[ServiceRequest], bytes]:
        action = ACTIONS[key]

        def handle(_: ServiceRequest) -> bytes:
            self.actions[key] += 1
            success, message = self._act(action)
            self.get_logger().info(f"action {key}: {'done' if success else 'refused'}: {message}")
            if not success:
                self.server.publish_status(f"{key}: {message}", StatusLevel.Warning)
            return response_json(success, message)
        return handle

    def _act(self, action: Any) -> tuple[bool, str]:
        """Do ``action``: ``(success, message)`` for the operator. Waits up to ``service_timeout`` (s) for each
        rig service, except where the graph already shows it is not there (a free-running driver has no
        ``~/start``; the sim plant has no lifecycle node): then it answers at once."""
        if action.trigger:
            return self._start_run()
        if action.commissioning == "start":
            return self._start_commissioning()
        if action.commissioning == "stop":
            return self.commissioning.stop()
        plant = self.p.hardware_plant
        if self._without_lifecycle():
            if action.only_if_active:
                return True, f"no lifecycle node {plant} (the sim plant has none): nothing is armed, nothing to stop"
            return False, f"no lifecycle node {plant}: the sim plant has no lifecycle to change"
        if action.only_if_active:
            state = self._call(self.get_state, GetState.Request())
            if state is None:
                return False, f"no lifecycle node {plant} answers: with the sim plant nothing is armed"
            if state.current_state.id != STATE_ACTIVE:
                return True, f"{plant} is {state.current_state.label}: outputs already safe"
        answer = self._call(self.change_state, ChangeState.Request(transition=Transition(id=action.transition)))
        if answer is None:
            return False, f"{plant}/change_state did not answer within {self.p.service_timeout:g} s"
        state = self._call(self.get_state, GetState.Request())
        label = state.current_state.label if state is not None else "unknown"
        if not answer.success:
            return False, f"{plant} refused the transition (lifecycle state now {label})"
        return True, f"{plant} is now {label}"

    def _start_run(self) -> tuple[bool, str]:
        """start_run: call the driver's ``~/start``; a driver seen without one (``wait_for_start`` false) runs
        from its first step already, and the answer says so at once."""
        service = self.p.start_service
        driver = service.rsplit("/", 1)[0] or "/"
        if not self.start_client.service_is_ready():
            offered = self._services_of(driver)
            if offered and service not in offered:
                return True, (f"the run is already going: {driver} offers no {service} (wait_for_start is false: "
                              "it runs from its first step)")
        answer = self._call(self.start_client, Trigger.Request())
        if answer is None:
            return False, f"{service} did not answer within {self.p.service_timeout:g} s"
        if answer.message.startswith("already"):
            return bool(answer.success), f"the run is already going ({service}: {answer.message})"
        return bool(answer.success), f"{service}: {answer.message}"

    def _start_commissioning(self) -> tuple[bool, str]:
        """commission: refused while a rig node runs (the command starts each stage's graph itself: a second
        hardware plant on the link, a second controller on the topics); else started on this console's domain,
        which the command then takes as free but for this console."""
        if self.commissioning.running:
            return False, f"a commissioning is running already ({self.commissioning.folder}): stop it first"
        seen = {f"{ns.rstrip('/')}/{name}" for name, ns in self.get_node_names_and_namespaces()}
        running = sorted(seen & set(self.p.parameter_nodes))
        if running:
            return False, (f"a rig graph is running ({', '.join(running)}): commissioning starts the rig's graphs "
                           "itself; stop that graph first")
        files = [self.p.commission_params_file] if self.p.commission_params_file else []
        for f in files:
            if not Path(f).is_file():
                return False, f"commission_params_file {f}: no such file"
        env = {**os.environ, "ROS_DOMAIN_ID": str(self.context.get_domain_id())}
        runs = Path(self.p.commission_runs_dir)
        return self.commissioning.start(commission_command(files, runs), runs, env)

    def _commission_line(self, line: str) -> None:
        """A line of the commissioning's output: to the app as a status message, and to the log"""
        failed = "FAILED" in line or " failed" in line
        self.server.publish_status(line, StatusLevel.Warning if failed else StatusLevel.Info)
        self.get_logger().info(line)

    def _services_of(self, node: str) -> set[str]:
        """The service names ``node`` (a full name: "/sim_plant") offers as discovered now; empty while the node
        is not seen (not running, or not discovered yet)."""
        namespace, _, name = node.rpartition("/")
        try:
            return {s for s, _ in self.get_service_names_and_types_by_node(name, namespace or "/")}
        except NodeNameNonExistentError:
            return set()

    def _without_lifecycle(self) -> bool:
        """Whether the rig runs without the lifecycle plant: the driver is seen, ``hardware_plant`` is not."""
        driver = self.p.start_service.rsplit("/", 1)[0] or "/"
        return bool(self._services_of(driver)) and not self._services_of(self.p.hardware_plant)

    # --- health --------------------------------------------------------------------------------------------
    def report(self) -> StatusReport:
        values: dict[str, object] = {
            "url": f"ws://{self.p.host}:{self.port}", "subscribed_topics": ",".join(sorted(self._live)) or "-",
            "messages_sent": self.sent, "messages_rate_limited": sum(self.limiter.limited.values()),
            "queue_dropped": self.queue.dropped, "queue_length": len(self.queue),
            "parameter_refusals": self.parameter_refusals, "last_parameter_refusal": self.last_refusal,
            "commissioning": self.commissioning.state, "commissioning_folder": self.commissioning.folder,
            "commissioning_log": str(self.commissioning.log or "-"), "commissioning_pid": self.commissioning.pid or "-",
            "commissioning_last_line": self.commissioning.last_line,
            **{f"action_{k}": v for k, v in sorted(self.actions.items())}}
        if self.queue.dropped:
            return WARN, f"{self.queue.dropped} messages dropped for a slow client", values
        return OK, "serving", values

    def destroy_node(self) -> None:
        self.queue.close()
        if hasattr(self, "_sender"):
            self._sender.join(timeout=1.0)
        if hasattr(self, "server"):
            self.server.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(FoxgloveConsole, args)


if __name__ == "__main__":
    raise SystemExit(main())
