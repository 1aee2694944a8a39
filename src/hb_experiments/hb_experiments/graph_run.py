"""Running the rig graph as separate node processes, recorded, until a lockstep run ends.

The runner process holds the bag recorder and a small monitor node. It starts the
controller, valve driver and plant as processes (``ros2 run`` paths), waits until
every node reports on /diagnostics that its links are matched, calls the plant's
``~/start`` service, and waits until the plant reports the run complete and the
recorder holds every message of it. Any node that dies is named with its last output.

One graph per run: without ``ROS_DOMAIN_ID`` in its environment a run leases a domain no
other hbrig run on the machine holds (``hb_core.domain_lease``); on a domain it is given
it first listens for another graph (a rig node's name, a publisher on a rig topic) and
refuses to start beside one. While it runs, a second node of one of its nodes' names
ends it too. Either way no other graph's message gets into its bag.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from hb_common import qos, topics
from hb_core.domain_lease import DomainLease, DomainsExhausted, lease_domain
from hb_common.messages import stamp_to_ns
from hb_common.node_main import make_executor
from hb_common.readiness import READY_SERVICE
from hb_core.run_span import RunSpan
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from hb_bag.recorder_node import DEFAULT_TOPICS, BagRecorder
from hb_plant.loop_health import NO_TOLERANCE, NOT_YET
from hb_experiments.processes import NodeFailed, NodeProcess, ros_args

RIG_NODES = (("hb_controller", "sfc_controller"), ("hb_valve_driver", "valve_driver"), ("hb_plant", "sim_plant"))
"""(package, executable) of the rig graph; the executable is also the node name."""

HARDWARE_PLANT_NODES = (("hb_plant", "rig_emulator"), ("hb_plant", "hardware_plant"))
"""plant="hardware": the hardware plant (a lifecycle node) and the emulated I/O target in place of sim_plant."""

CONTAINER = ("hb_bringup", "rig_container")
"""composed=True: the rig nodes in one process (``ros2 run hb_bringup rig_container --nodes ...``)."""

CONSOLE = ("hb_console", "foxglove_server")
"""console=True: the Foxglove console (node ``/hb_console``) in its own process beside the graph."""

APPLIED_LISTENERS = ("sfc_controller", "valve_driver")
"""Nodes that hold safe commands until /rig/outputs_applied (latched) says the hardware plant forwards them."""

OWN_PROCESS = ("rig_emulator",)
"""Nodes that keep their own process when composed: the emulated I/O target is the other machine."""


RUNNER_PRIORITY = 40
"""SCHED_FIFO priority for the runner (recorder, monitor) beside nodes under ``chrt -f 50``: below the loop,
above everything else. At normal priority real-time node processes on two cores starve it: its service
calls and the recorder fall seconds behind (the soak lost messages, the fault runs timed out)."""

ARM_PATIENCE = 10.0
"""s the runner waits for the hardware plant's loop-health gate to allow arming before it asks anyway."""

HARDWARE_PRIORITY = 50
"""``thread_priority`` of the rig nodes with the hardware plant by default (as ``plant:=hardware`` launches them)."""

RESTART_ENVIRONMENT = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
"""Added to the environment of a restarted node: UDP only, no shared memory (``RigGraph.restart``)."""


class RunFailed(RuntimeError):
    """The experiment could not be completed; the message says which part failed and why."""


DOMAIN_VARIABLE = "ROS_DOMAIN_ID"
DOMAIN_RANGE = (0, 232)
"""The ids rmw_fastrtps accepts."""

DISCOVERY_WAIT = 3.5
"""s the runner listens for another graph on its domain before it starts a node. A participant already
there is heard at its next announcement, every 3 s (Fast DDS's default; 0.1 to 2.7 s measured on localhost)."""

GRAPH_NODE_NAMES = frozenset({exe for _, exe in RIG_NODES + HARDWARE_PLANT_NODES}
                             | {"hb_runner", "bag_recorder", "bag_replay", "valve_excitation", "hb_console"})
"""Node names of any hbrig run's graph: one of them on the domain is another run's."""

GRAPH_TOPICS = (*topics.RIG_TOPICS, topics.CLOCK, topics.DIAGNOSTICS, topics.OUTPUTS_APPLIED)
"""Topics a run publishes or records: another publisher on one of them would feed its nodes or its bag."""

MAX_OCCUPIED_LEASES = 5
"""Leased domains found occupied (by a process that does not lease) before ``private_domain`` gives up."""

GRAPH_CHECK_PERIOD = 1.0
"""s between two looks, while a run spins, for a second node of one of its nodes' names."""

_lease: DomainLease | None = None
"""This process's leased domain (``private_domain``), held until the process ends."""
_checked: set[int] = set()
"""Domains this process has found free of another graph (each is listened to once per process)."""


def explicit_domain(env: Mapping[str, str]) -> int | None:
    """The domain ``env`` sets (``ROS_DOMAIN_ID``), or None when it sets none (unset or empty).

    Raises:
        ValueError: ``ROS_DOMAIN_ID`` is not an integer in 0..232.
    """
    text = env.get(DOMAIN_VARIABLE, "").strip()
    if not text:
        return None
    low, high = DOMAIN_RANGE
    if not (text.isdigit() and low <= int(text) <= high):
        raise ValueError(f"{DOMAIN_VARIABLE}={text!r}: allowed an integer in {low}..{high}, "
                         f"or unset (the run then leases a free domain of its own)")
    return int(text)


def other_graph(domain_id: int, wait: float = DISCOVERY_WAIT) -> list[str]:
    """What of another graph is on ``domain_id``, seen within ``wait`` s: each node of a hbrig name
    (``"/sim_plant"``) and each node publishing on a rig topic (``"/sim_plant publishes /bearing/state, ..."``);
    [] if none.

    Listens from a participant of its own, through a node of a name no run checks for. Once something is
    seen it listens up to ``NAMING_WAIT`` s more for the publishers' node names (they come after the endpoints).
    """
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        node = Node(f"hb_domain_check_{os.getpid()}", context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        resolved = [node.resolve_topic_name(t) for t in GRAPH_TOPICS]
        deadline = time.monotonic() + wait
        found: list[str] = []
        unnamed = False
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            names = [_full_name(name, ns) for name, ns in node.get_node_names_and_namespaces()
                     if name in GRAPH_NODE_NAMES]
            publishing: dict[str, list[str]] = {}
            for t in resolved:
                for p in node.get_publishers_info_by_topic(t):
                    publishing.setdefault(_full_name(p.node_name, p.node_namespace), []).append(t)
            found = names + [f"{n} publishes {', '.join(ts)}" for n, ts in publishing.items()]
            unnamed = any(UNKNOWN_NODE in n for n in publishing)
            if found and not unnamed:
                break
            if found:
                deadline = min(deadline, time.monotonic() + NAMING_WAIT)
        executor.shutdown()
        node.destroy_node()
        return [f.replace(f"{UNKNOWN_NAMESPACE}/{UNKNOWN_NODE}", "a node not yet named") for f in found]
    finally:
        rclpy.shutdown(context=context)


UNKNOWN_NODE, UNKNOWN_NAMESPACE = "_NODE_NAME_UNKNOWN_", "_NODE_NAMESPACE_UNKNOWN_"
"""What the graph says of a publisher whose node's name has not arrived yet (rmw's ros_discovery_info)."""

NAMING_WAIT = 1.0
"""s ``other_graph`` waits for the names of the nodes it saw publish."""


def _full_name(name: str, namespace: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


def other_graph_message(domain_id: int, found: Sequence[str]) -> str:
    return (f"another ROS graph on domain {domain_id}: {', '.join(found)}; set {DOMAIN_VARIABLE} to another "
            f"domain, or unset it (the run then leases a free one)")


def private_domain(check: bool = True) -> int:
    """This process's own domain: leased once (``hb_core.domain_lease``) and held until the process ends.

    With ``check``, the domain is also listened to once (``other_graph``); one found occupied by a process
    that does not lease is kept leased, so no run takes it, and the next is tried.

    Returns:
        The domain id.

    Raises:
        RunFailed: no free domain (every id leased, or ``MAX_OCCUPIED_LEASES`` found occupied).
    """
    global _lease
    occupied: list[DomainLease] = []
    try:
        while True:
            if _lease is None:
                try:
                    _lease = lease_domain(skip={lease.domain_id for lease in occupied})
                except DomainsExhausted as err:
                    raise RunFailed(str(err)) from err
            domain_id = _lease.domain_id
            if not check or domain_id in _checked:
                return domain_id
            found = other_graph(domain_id)
            if not found:
                _checked.add(domain_id)
                return domain_id
            print(f"graph_run: leased domain {domain_id} is in use by a process that does not lease it "
                  f"({', '.join(found)}); trying another", file=sys.stderr, flush=True)
            occupied.append(_lease)
            _lease = None
            if len(occupied) >= MAX_OCCUPIED_LEASES:
                raise RunFailed(f"no free ROS domain: {len(occupied)} leased domains were in use by processes "
                                f"that do not lease them; set {DOMAIN_VARIABLE}")
    finally:
        for lease in occupied:
            lease.release()


def run_domain(env: Mapping[str, str] | None = None) -> tuple[int, bool]:
    """The domain a run in ``env`` (default: this process's environment) uses, and whether it is leased:
    ``ROS_DOMAIN_ID`` when set, checked free of another graph (once per process); else ``private_domain()``.

    Raises:
        ValueError: ``ROS_DOMAIN_ID`` is not a valid domain id.
        RunFailed: another graph is on the domain set, or no domain could be leased.
    """
    given = explicit_domain(os.environ if env is None else env)
    if given is None:
        return private_domain(), True
    if given not in _checked:
        found = other_graph(given)
        if found:
            raise RunFailed(other_graph_message(given, found))
        _checked.add(given)
    return given, False


class GraphMonitor(Node):
    """Keeps the latest /diagnostics status of every node, by node name."""

    def __init__(self, context: rclpy.context.Context | None = None,
                 start_service: str = "/sim_plant/start") -> None:
        super().__init__("hb_runner", context=context)
        self.status: dict[str, dict[str, str]] = {}
        self.stamps: dict[str, int] = {}
        """node -> header stamp of its latest report (ns, the node's clock: system time in real time)"""
        self.reports: dict[str, int] = {}
        """node -> reports received from it"""
        self.arrays = 0
        """/diagnostics messages received"""
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.on_diagnostics, qos.DIAGNOSTICS)
        self.start_client = self.create_client(Trigger, start_service)
        self.lifecycle_client = self.create_client(ChangeState, "/hardware_plant/change_state")
        self.lifecycle_state_client = self.create_client(GetState, "/hardware_plant/get_state")
        # No subscription to the loop's topics: a reader here made every cycle publish once more, to this
        # process, and woke it (composed lockstep: a sixth of the rig's time). The plant times its run.

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        self.arrays += 1
        for s in msg.status:
            self.reports[s.name] = self.reports.get(s.name, 0) + 1
            self.stamps[s.name] = stamp_ns
            self.status[s.name] = {"message": s.message, "level": str(s.level[0]),
                                   **{kv.key: kv.value for kv in s.values}}

    def value(self, node: str, key: str) -> str | None:
        return self.status.get(node, {}).get(key)

    def readiness(self, nodes: Sequence[str]) -> Readiness:
        return Readiness(self, nodes)


TRANSITION_GOALS = {Transition.TRANSITION_CONFIGURE: State.PRIMARY_STATE_INACTIVE,
                    Transition.TRANSITION_ACTIVATE: State.PRIMARY_STATE_ACTIVE,
                    Transition.TRANSITION_DEACTIVATE: State.PRIMARY_STATE_INACTIVE,
                    Transition.TRANSITION_CLEANUP: State.PRIMARY_STATE_UNCONFIGURED}
"""The primary state each transition the runner asks for ends in."""


PROCESS_CHECK_PERIOD = 0.05
"""s between two looks at whether a node process has ended, while the runner spins. Not after every callback:
with the recorder here that is thousands a second, and the poll took 8 % of this process's time."""


class RepeatedCall:
    """One idempotent request, asked again every ``REASK_AFTER`` s while unanswered; the first answer to any
    of the asks is the answer.

    A reply can be lost when the request goes out while the server's reply writer is still discovering
    us (``service_is_ready`` only says the request side matched): hence the new asks. The earlier asks
    stay pending, because a reply can also just be late: on a loaded machine (a CI runner with two
    SCHED_FIFO rig processes beside this one) replies took longer than ``REASK_AFTER``, and forgetting
    each ask when making the next threw every reply away, for the whole run.
    """

    REASK_AFTER = 1.0
    MAX_PENDING = 64
    """Asks kept pending at most (the oldest is forgotten beyond): a bound, not a budget."""

    def __init__(self, client: Any, request: Any) -> None:
        self.client, self.request = client, request
        self.pending: list[Any] = []
        self.asked_at = 0.0
        self.asks = 0

    def poll(self) -> Any | None:
        """The response once any ask is answered (pending asks are then forgotten); else None, asking again when due."""
        for future in self.pending:
            if future.done():
                self.cancel()
                return future.result()
        now = time.monotonic()
        if (not self.pending or now - self.asked_at > self.REASK_AFTER) and self.client.service_is_ready():
            if len(self.pending) >= self.MAX_PENDING:
                self.client.remove_pending_request(self.pending.pop(0))
            self.pending.append(self.client.call_async(self.request))
            self.asked_at, self.asks = now, self.asks + 1
        return None

    def cancel(self) -> None:
        for future in self.pending:
            self.client.remove_pending_request(future)
        self.pending.clear()


class Readiness:
    """Asks every node's ``~/ready`` (std_srvs/Trigger) until each has answered success once."""

    def __init__(self, monitor: Node, nodes: Sequence[str]) -> None:
        self.calls = {n: RepeatedCall(monitor.create_client(Trigger, f"{n}/{READY_SERVICE}"), Trigger.Request())
                      for n in nodes}
        self.waiting_for: dict[str, str] = dict.fromkeys(nodes, "no answer yet")

    def all_ready(self) -> bool:
        """One round: collect answers, ask again whoever is not ready; True once all have said ready."""
        for name, call in self.calls.items():
            if name not in self.waiting_for:
                continue
            answer = call.poll()
            if answer is None:
                continue
            if answer.success:
                del self.waiting_for[name]
            else:
                self.waiting_for[name] = answer.message
                call.poll()             # not ready yet: ask again at once
        return not self.waiting_for

    def reset(self) -> None:
        """Ask everyone again (after a change that may take readiness away)."""
        self.waiting_for = dict.fromkeys(self.calls, "no answer yet")
        for call in self.calls.values():
            call.cancel()


@dataclass
class RunResult:
    bag: Path | None
    counts: dict[str, int]
    steps: int
    wall_time: float
    """Seconds of the run by the plant's steady clock (``RunSpan``, ``run_wall_time_s``): from its first sample
    out to the answer to its last (lockstep), or to its last cycle (real time)."""
    plant_status: dict[str, str] = field(default_factory=dict)
    node_logs: dict[str, Path] = field(default_factory=dict)


class RigGraph:
    """The rig graph as separate processes, with the recorder and the monitor here.

    A context manager: entering starts the node processes and waits until every link
    is matched; ``start`` calls the plant's ``~/start``; ``spin_until`` runs the
    runner's executor until a condition holds (or fails naming the node that died);
    leaving stops every process with SIGINT and closes the bag.

    Args:
        out_dir: where the bag (``bag/``), the node logs (``logs/``) and the run's
            parameter file go.
        params_files: YAML parameter files given to every node, in order.
        plant_parameters: values for the plant that override the files.
        record: record a bag.
        timing_mode: "lockstep" (plant owns /clock, the others on simulated time) or
            "realtime" (everyone on wall time).
        timeout: wall-time limit of the whole run (s).
        env: environment of the node processes (default: this process's). Its ``ROS_DOMAIN_ID`` is the run's
            domain, checked free of another graph before any node starts (``run_domain``); without one the
            run leases a domain of its own (``private_domain``) and gives it to every node process.
        nodes: (package, executable) of the node processes (default: the rig graph).
        record_topics: topics the recorder records (default: every rig topic, /clock and
            /diagnostics in lockstep); the run starts once each has a matched publisher.
        experiment: the experiment's description and parameters, stored with the bag
            (metadata.yaml ``custom_data["hbrig.experiment"]``, YAML) and as ``experiment.yaml``.
        driver: the node that drives the run: has ``~/start`` and reports ``complete``
            (the plant, or ``bag_replay`` when replaying).
        plant: "sim" (sim_plant) or "hardware" (hardware_plant + rig_emulator, real time only;
            ``plant_parameters`` then go to the emulator, which owns ``~/start`` and ``complete``,
            and the runner configures and activates the hardware plant).
        composed: run the rig nodes in one process with one executor (``rig_container``) instead of
            one process each; the emulated I/O target keeps its own process. Topics, node names,
            parameters and services are the same either way. None: composed with the hardware plant
            (the deployment that holds, as ``plant:=hardware`` launches it), one process each with sim_plant.
        thread_priority: the rig nodes' (and the emulated target's) ``thread_priority`` (SCHED_FIFO of their
            real-time threads). None: ``HARDWARE_PRIORITY`` with the hardware plant unless a ``prefix`` is
            given (it then sets the scheduling), 0 with sim_plant.
        prefix: command put before every node process (launch_ros's ``prefix``, e.g. ``["chrt", "-f", "50"]``:
            every thread of the process, the middleware's too, at SCHED_FIFO 50).
        node_prefix: a command put before ``prefix`` for the nodes named, which keep a process of their own
            when composed, e.g. ``{"sim_plant": ["ip", "netns", "exec", "plant_host"]}``: that node on another
            (network) host.
        runner_priority: SCHED_FIFO priority of the calling thread, and of the middleware threads the runner
            starts, for the run (0: as it is); e.g. ``RUNNER_PRIORITY`` beside a real-time ``prefix``.
        console: also start the Foxglove console (``hb_console``, its own process, never prefixed) on
            ``console_port`` of localhost; its start_run action calls the driver's ``~/start``.

    Raises:
        ValueError: an invalid argument, or an invalid ``ROS_DOMAIN_ID``.
        RunFailed: another graph is on the run's domain, or no domain could be leased.
    """

    def __init__(self, out_dir: Path, params_files: Sequence[Path], *,
                 plant_parameters: dict[str, object] | None = None, record: bool = True,
                 timing_mode: str = "lockstep", timeout: float = 120.0,
                 env: dict[str, str] | None = None, nodes: Sequence[tuple[str, str]] | None = None,
                 record_topics: Sequence[str] | None = None,
                 experiment: dict[str, object] | None = None, driver: str | None = None,
                 plant: str = "sim", composed: bool | None = None, prefix: Sequence[str] = (),
                 thread_priority: int | None = None,
                 node_prefix: Mapping[str, Sequence[str]] | None = None, runner_priority: int = 0,
                 console: bool = False, console_port: int = 8765) -> None:
        if plant not in ("sim", "hardware") or (plant == "hardware" and timing_mode != "realtime"):
            raise ValueError(f"plant {plant!r} with timing_mode {timing_mode!r}: allowed 'sim', or 'hardware' "
                             f"in 'realtime'")
        env = dict(env or os.environ)
        self.domain_id, self.domain_leased = run_domain(env)      # before anything is written or started
        env[DOMAIN_VARIABLE] = str(self.domain_id)
        self.plant = plant
        hardware = plant == "hardware"
        composed = hardware if composed is None else composed
        if thread_priority is None:
            thread_priority = HARDWARE_PRIORITY if hardware and not prefix else 0
        self.plant_node = "sim_plant" if plant == "sim" else "rig_emulator"
        if nodes is None:
            nodes = RIG_NODES if plant == "sim" else RIG_NODES[:2] + HARDWARE_PLANT_NODES
        self.out_dir = out_dir
        self.driver = driver or self.plant_node
        self.nodes = tuple(nodes)
        self.record_topics = record_topics
        self.experiment = experiment
        self.timing_mode = timing_mode
        sim_time = timing_mode == "lockstep"
        self.record = record
        self.timeout = timeout
        out_dir.mkdir(parents=True, exist_ok=True)
        logs = out_dir / "logs"
        logs.mkdir(exist_ok=True)
        # Node-specific YAML sections outrank command-line -p values, so the run's own
        # settings go in a last YAML file of their own.
        overrides = out_dir / "run_parameters.yaml"
        plant_section = {**(plant_parameters or {}), "wait_for_start": True}
        if plant == "sim":
            plant_section["timing_mode"] = timing_mode
        sections = {
            self.plant_node: {"ros__parameters": plant_section},
            **{exe: {"ros__parameters": {"use_sim_time": sim_time}} for _, exe in self.nodes
               if exe != self.plant_node}}
        if thread_priority:
            for _, exe in self.nodes:
                sections[exe]["ros__parameters"]["thread_priority"] = thread_priority
        if self.driver != self.plant_node:
            sections[self.driver] = {"ros__parameters": {"wait_for_start": True}}
        if console:
            sections["hb_console"] = {"ros__parameters": {"use_sim_time": sim_time, "port": console_port,
                                                          "start_service": f"/{self.driver}/start"}}
        overrides.write_text(yaml.safe_dump(sections))
        self.params_files = [*params_files, overrides]
        if experiment is not None:
            (out_dir / "experiment.yaml").write_text(yaml.safe_dump(experiment, sort_keys=False))
        node_prefix = node_prefix or {}
        separate = [(pkg, exe) for pkg, exe in self.nodes
                    if not composed or exe in OWN_PROCESS or exe in node_prefix]
        self.processes = [NodeProcess(pkg, exe, ros_args(self.params_files), log_path=logs / f"{exe}.log", env=env,
                                      prefix=[*node_prefix.get(exe, ()), *prefix]) for pkg, exe in separate]
        together = [exe for pkg, exe in self.nodes if (pkg, exe) not in separate]
        if together:
            self.processes.append(NodeProcess(*CONTAINER, ["--nodes", ",".join(together), *ros_args(self.params_files)],
                                              log_path=logs / f"{CONTAINER[1]}.log", env=env, prefix=list(prefix)))
        if console:
            self.processes.append(NodeProcess(*CONSOLE, ros_args(self.params_files), log_path=logs / "hb_console.log",
                                              env=env))
        self.ready_nodes = [f"/{exe}" for _, exe in self.nodes] + (["/hb_console"] if console else [])
        self.own_nodes = [*self.ready_nodes, "/hb_runner", *(["/bag_recorder"] if record else [])]
        """the graph's node names: each is on the domain once, unless another graph's node has the name too"""
        self.composed = composed
        self.runner_priority = runner_priority
        self._scheduling: tuple[int, Any] | None = None
        self.down: set[str] = set()
        """executables stopped on purpose (``signal``): not checked for being alive, not stopped on exit"""
        self.restarts: dict[str, int] = {}
        """node -> times ``restart`` started it"""
        self.context: rclpy.context.Context | None = None
        self.recorder: BagRecorder | None = None
        self._graph_checked = 0.0

    def __enter__(self) -> RigGraph:
        if self.runner_priority:        # before the context: the middleware's threads inherit it
            self._scheduling = os.sched_getscheduler(0), os.sched_getparam(0)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.runner_priority))
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.executor = make_executor(self.context)
        self.monitor = GraphMonitor(context=self.context, start_service=f"/{self.driver}/start")
        self.executor.add_node(self.monitor)
        if self.record:
            lockstep = self.timing_mode == "lockstep"
            recorded = DEFAULT_TOPICS if lockstep else topics.RIG_TOPICS + (topics.DIAGNOSTICS,)
            self.recorder = BagRecorder(context=self.context, parameter_overrides=[
                Parameter("output", value=str(self.out_dir / "bag")), Parameter("use_sim_time", value=lockstep),
                Parameter("topics", value=list(self.record_topics or recorded))])
            if self.experiment is not None:
                self.recorder.writer.set_custom_data("hbrig.experiment", yaml.safe_dump(self.experiment,
                                                                                      sort_keys=False))
            self.executor.add_node(self.recorder)
        self._deadline = time.monotonic() + self.timeout
        self._graph_checked = 0.0
        try:
            for proc in self.processes:
                proc.start()
            if self.plant == "hardware":    # link open, sensors published, outputs safe
                self.transition_hardware_plant(Transition.TRANSITION_CONFIGURE, "configuring /hardware_plant")
            self.ready = self.monitor.readiness(self.ready_nodes)
            self.spin_until(lambda: self.ready.all_ready() and (self.recorder is None or self.recorder.links_matched()),
                            "waiting for every node to be ready (~/ready)")
        except BaseException:
            self.__exit__(*sys.exc_info())
            raise
        return self

    def spin_until(self, done: Callable[[], bool], what: str) -> None:
        """Spin until ``done()``; raise RunFailed if a node dies, another graph joins the domain or the run's
        time is up."""
        checked = 0.0
        while not done():
            self.executor.spin_once(timeout_sec=0.02)
            now = time.monotonic()
            if now - checked < PROCESS_CHECK_PERIOD:
                continue
            checked = now
            if now - self._graph_checked >= GRAPH_CHECK_PERIOD:
                self._graph_checked = now
                self._check_graph(what)
            for proc in self.processes:
                if proc.name in self.down:
                    continue
                try:
                    proc.check_alive()
                except NodeFailed as err:
                    raise RunFailed(f"{what}: {err}") from err
            if now > self._deadline:
                waiting = getattr(getattr(self, "ready", None), "waiting_for", {})
                raise RunFailed(f"{what}: not done within {self.timeout:g} s; not ready: {waiting}; "
                                f"node status: {self.monitor.status}")

    def _check_graph(self, what: str) -> None:
        """RunFailed if one of this graph's node names is on the domain twice: another graph's node joined.
        A node killed and restarted here is not counted: its dead self stays in the graph until its lease ends."""
        on_domain = Counter(_full_name(n, ns) for n, ns in self.monitor.get_node_names_and_namespaces())
        passed = {f"/{name}" for name in (*self.restarts, *self.down)}
        twice = [n for n in self.own_nodes if on_domain[n] > 1 and n not in passed]
        if twice:
            raise RunFailed(f"{what}: " + other_graph_message(
                self.domain_id, [f"a second {n}" for n in twice]))

    def node_process(self, name: str) -> NodeProcess:
        """The process running executable ``name`` (one process per node: not for ``composed``)."""
        for proc in self.processes:
            if proc.name == name:
                return proc
        raise KeyError(f"no process of its own runs {name!r}: {[p.name for p in self.processes]}")

    def signal(self, name: str, signum: int) -> int:
        """Send ``signum`` to node ``name``'s process (a fault); returns the steady-clock time (ns) it was sent.
        After SIGKILL the process is expected down until ``restart``."""
        proc = self.node_process(name)
        assert proc.process is not None
        if signum == signal.SIGKILL:
            self.down.add(name)
        sent = time.monotonic_ns()
        proc.process.send_signal(signum)
        if signum == signal.SIGKILL:
            proc.process.wait()
        return sent

    def restart(self, name: str) -> int:
        """Start node ``name`` again, as it was started (its log: ``logs/<name>-restarted.log``); returns when (ns).

        The restarted process talks over UDP only (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``): Fast DDS's
        shared-memory port of a killed process can leave the process that takes it over matched but deaf
        (eProsima/Fast-DDS#5053, #5469; seen once here: a valve driver restarted after SIGKILL matched the
        controller's commands and received none for 60 s). Seen once since with UDPv4 too (a restarted valve
        driver received no command for 100 s): ``fault_run`` then restarts it once more."""
        old = self.node_process(name)
        env = {**(old.env if old.env is not None else os.environ), **RESTART_ENVIRONMENT}
        self.restarts[name] = self.restarts.get(name, 0) + 1
        suffix = "" if self.restarts[name] == 1 else str(self.restarts[name])
        new = NodeProcess(old.package, old.name, old.args,
                          log_path=self.out_dir / "logs" / f"{name}-restarted{suffix}.log", env=env, prefix=old.prefix)
        self.processes[self.processes.index(old)] = new
        started = time.monotonic_ns()
        new.start()
        self.down.discard(name)
        return started

    def transition_hardware_plant(self, transition: int, what: str) -> None:
        """Ask /hardware_plant for a lifecycle transition (lifecycle_msgs/Transition id); RunFailed if refused.

        The answer is the ChangeState response or, should that response not arrive (seen now and
        then on a loaded machine: the node had changed state, the reply never came), the node's own
        lifecycle state from GetState, asked once a second.
        """
        client, state_client = self.monitor.lifecycle_client, self.monitor.lifecycle_state_client
        self.spin_until(client.service_is_ready, f"{what}: waiting for the lifecycle service")
        future = client.call_async(ChangeState.Request(transition=Transition(id=transition)))
        goal = TRANSITION_GOALS.get(transition)
        asked: list[Any] = []
        last_ask = [time.monotonic()]

        def reached() -> bool:
            if future.done():
                return True
            if asked and asked[-1].done():
                if goal is not None and asked[-1].result().current_state.id == goal:
                    return True
                asked.clear()
            if not asked and time.monotonic() - last_ask[0] > 1.0 and state_client.service_is_ready():
                last_ask[0] = time.monotonic()
                asked.append(state_client.call_async(GetState.Request()))
            return False
        self.spin_until(reached, what)
        if future.done() and not future.result().success:
            raise RunFailed(f"{what}: transition refused; node status: {self.monitor.status.get('/hardware_plant')}")

    def start(self) -> None:
        """Call the driver's ~/start: step 0 goes out (hardware: activate the hardware plant first)."""
        if self.plant == "hardware":
            self.spin_until(lambda: self.monitor.value("/hardware_plant", "link_up") == "True",
                            "waiting for the hardware plant's link")
            # the loop-health gate judges the loop over its history: wait until it can, and then, as an operator
            # would, up to ARM_PATIENCE s for it to allow arming (a start-up stall leaves the history); a loop
            # still late then is refused, and the run fails with the gate's figures
            self.spin_until(lambda: not str(self.monitor.value("/hardware_plant", "arming_refusal")).startswith(
                (NOT_YET, NO_TOLERANCE, "None")), "waiting for the hardware plant's loop history")
            patience = time.monotonic() + ARM_PATIENCE
            self.spin_until(lambda: self.monitor.value("/hardware_plant", "arming_refusal") == "-"
                            or time.monotonic() > patience, "waiting for the loop-health gate")
            self.transition_hardware_plant(Transition.TRANSITION_ACTIVATE, "activating /hardware_plant")
            # until its first command after arming, the plant answers the target with safe
            # voltages itself: a load started then would meet an open loop
            plant = self.monitor.readiness(["/hardware_plant"])
            self.spin_until(lambda: plant.all_ready() or self._hardware_fault(),
                            "waiting for the hardware plant to forward commands (~/ready)")
            # and a controller or driver that has not yet heard so holds safe commands (a CI run's load met
            # bias voltages throughout): the loop is closed once each says its outputs are applied
            listeners = [f"/{exe}" for _, exe in self.nodes if exe in APPLIED_LISTENERS]
            self.spin_until(lambda: all(self.monitor.value(n, "outputs_applied") == "True" for n in listeners)
                            or self._hardware_fault(),
                            f"waiting for {', '.join(listeners)} to report outputs_applied (/rig/outputs_applied)")
        service = f"/{self.driver}/start"
        self.spin_until(self.monitor.start_client.service_is_ready, f"waiting for the {service} service")
        self.call_idempotent(self.monitor.start_client, Trigger.Request(), f"calling {service}")

    def _hardware_fault(self) -> bool:
        """Raise RunFailed if the hardware plant reports a fault (it tripped: safe voltages, deactivated)."""
        fault = self.monitor.value("/hardware_plant", "fault")
        if fault not in (None, "-"):
            raise RunFailed(f"/hardware_plant tripped after activation: {fault}; node status: "
                            f"{self.monitor.status.get('/hardware_plant')}")
        return False

    def call_idempotent(self, client: Any, request: Any, what: str) -> Any:
        """Call a service whose request may safely be repeated (``RepeatedCall``); returns the response."""
        call = RepeatedCall(client, request)
        answer: list[Any] = []

        def answered() -> bool:
            response = call.poll()
            if response is not None:
                answer.append(response)
            return bool(answer)
        self.spin_until(answered, what)
        return answer[0]

    def wait_complete(self, steps: int) -> RunResult:
        """Wait until the plant has done ``steps`` steps and (lockstep) every message of them is in."""
        expected = [t for t in self.record_topics or topics.RIG_TOPICS + (topics.CLOCK,) if t != topics.DIAGNOSTICS]
        rig = [self.monitor.resolve_topic_name(t) for t in expected]
        recorder, monitor = self.recorder, self.monitor
        lockstep = self.timing_mode == "lockstep"

        driver = f"/{self.driver}"

        def complete() -> bool:
            # the plant reports its run's wall time once the last step is done (lockstep: its answer is in)
            if monitor.value(driver, "complete") != "True" or monitor.value(driver, RunSpan.KEY) is None:
                return False
            return not lockstep or recorder is None or all(recorder.counts.get(t, 0) >= steps + 1 for t in rig)
        self.spin_until(complete, f"running {steps} lockstep steps")
        if recorder is not None and topics.DIAGNOSTICS in recorder.wanted:
            self._record_final_reports(recorder)
        status = dict(monitor.status.get(driver, {}))
        return RunResult(bag=recorder.path if recorder else None, counts=recorder.counts if recorder else {},
                         steps=steps, wall_time=float(status[RunSpan.KEY]), plant_status=status,
                         node_logs={p.name: p.log_path for p in self.processes if p.log_path})

    def _record_final_reports(self, recorder: BagRecorder) -> None:
        """Wait until the bag holds a /diagnostics report of every rig node made after the run: its final counters.
        A run can end within the nodes' 0.5 s report period from their start (a composed lockstep run of 1,000
        steps took 0.5 s from the nodes' creation), and the bag then held no report of some node at all. The
        recorder shares this process's participant with the monitor, so it receives every report the monitor
        does; waiting for its count to catch up keeps the bag from closing on one still queued."""
        monitor, rig = self.monitor, [f"/{exe}" for _, exe in self.nodes if exe not in self.down]
        before, arrays_before = dict(monitor.reports), monitor.arrays
        recorded_before = recorder.counts.get(topics.DIAGNOSTICS, 0)

        def in_bag() -> bool:
            if recorder.writer.stopped:     # the bag was closed (disk full): nothing more goes in
                return True
            recorded = recorder.counts.get(topics.DIAGNOSTICS, 0) - recorded_before
            return (all(monitor.reports.get(n, 0) > before.get(n, 0) for n in rig)
                    and recorded >= monitor.arrays - arrays_before)
        self.spin_until(in_bag, "every rig node's report after the run in the bag")

    def __exit__(self, *exc: object) -> None:
        failures = []
        for proc in reversed(self.processes):
            if proc.process is not None:
                try:
                    code = proc.stop()
                    if code not in (0, -2) and proc.name not in self.down:
                        failures.append(f"node {proc.label} ended with status {code}:\n{proc.output_tail()}")
                except NodeFailed as err:
                    failures.append(str(err))
        if self.recorder is not None:
            self.executor.remove_node(self.recorder)
            self.recorder.destroy_node()
        self.executor.remove_node(self.monitor)
        self.monitor.destroy_node()
        self.executor.shutdown()
        rclpy.shutdown(context=self.context)
        if self._scheduling is not None:
            os.sched_setscheduler(0, *self._scheduling)
        if failures and exc[0] is None:
            raise RunFailed("; ".join(failures))


def run_graph(out_dir: Path, params_files: Sequence[Path], steps: int, *,
              plant_parameters: dict[str, object] | None = None, record: bool = True,
              timeout: float = 120.0, env: dict[str, str] | None = None,
              experiment: dict[str, object] | None = None, composed: bool | None = None,
              timing_mode: str = "lockstep", prefix: Sequence[str] = (), console: bool = False,
              console_port: int = 8765) -> RunResult:
    """Run the rig graph for ``steps`` steps (the plant's ``duration`` must match): lockstep, or in real time
    (``timing_mode="realtime"``; ``RunResult.plant_status`` then holds the plant's timing figures).

    Raises:
        RunFailed: a node died, would not start, or the run did not finish in time.
    """
    with RigGraph(out_dir, params_files, plant_parameters=plant_parameters, record=record,
                  timeout=timeout, env=env, experiment=experiment, composed=composed, timing_mode=timing_mode,
                  prefix=prefix, console=console, console_port=console_port) as graph:
        graph.start()
        return graph.wait_complete(steps)
