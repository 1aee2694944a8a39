"""Running the rig graph as separate node processes, recorded, until a lockstep run ends.

The runner process holds the bag recorder and a small monitor node. It starts the
controller, valve driver and plant as processes (``ros2 run`` paths), waits until
every node's ``~/ready`` answers that its links are matched, calls the plant's
``~/start`` service, and waits until the plant reports the run complete and the
recorder holds every message of it. Any node that dies is named with its last output.

One graph per run: without ``ROS_DOMAIN_ID`` in its environment a run leases a domain no
other hbrig run on the machine holds (``hb_core.domain_lease``); on a domain it is given
it first listens for another graph (a rig node's name, a publisher on a rig topic) and
refuses to start beside one. While it runs, a second node of one of its nodes' names
ends it too. Either way no other graph's message gets into its bag.

``RigGraph`` holds the run together; its parts are modules of their own: what it starts
(``graph_launch``), the domain and the other graph (``graph_domain``), the hardware plant's
lifecycle and arming (``graph_hardware``), the run's end and result (``graph_completion``).
"""


from __future__ import annotations

import dataclasses
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import rclpy
import yaml
from hb_common import topics
from hb_common.node_main import make_executor
from lifecycle_msgs.msg import Transition
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from hb_bag.recorder_node import DEFAULT_TOPICS, BagRecorder
from hb_experiments import graph_completion, graph_hardware
from hb_experiments.graph_domain import (DISCOVERY_WAIT, DOMAIN_RANGE, DOMAIN_VARIABLE, GRAPH_NODE_NAMES, GRAPH_TOPICS,
                                         MAX_OCCUPIED_LEASES, explicit_domain, other_graph, other_graph_message,
                                         private_domain, repeated_names, run_domain)
from hb_experiments.graph_hardware import ARM_PATIENCE, TRANSITION_GOALS
from hb_experiments.graph_launch import RESTART_ENVIRONMENT, node_processes, restarted_process, run_parameters
from hb_experiments.graph_monitor import GraphMonitor
from hb_experiments.graph_options import RigOptions
from hb_experiments.graph_nodes import (APPLIED_LISTENERS, CONSOLE, CONTAINER, HARDWARE_PLANT_NODES, OWN_PROCESS,
                                        RIG_NODES)
from hb_experiments.processes import NodeFailed, NodeProcess
from hb_experiments.repeated_call import Readiness, RepeatedCall
from hb_experiments.run_result import RunFailed, RunResult

__all__ = ["APPLIED_LISTENERS", "ARM_PATIENCE", "CONSOLE", "CONTAINER", "DISCOVERY_WAIT", "DOMAIN_RANGE",
           "DOMAIN_VARIABLE", "GRAPH_CHECK_PERIOD", "GRAPH_NODE_NAMES", "GRAPH_TOPICS", "HARDWARE_PLANT_NODES",
           "HARDWARE_PRIORITY", "MAX_OCCUPIED_LEASES", "OWN_PROCESS", "PROCESS_CHECK_PERIOD", "RESTART_ENVIRONMENT",
           "RIG_NODES", "RUNNER_PRIORITY", "TRANSITION_GOALS", "GraphMonitor", "Readiness", "RepeatedCall",
           "RigGraph", "RigOptions", "RunFailed", "RunResult", "explicit_domain", "other_graph", "other_graph_message",
           "private_domain", "run_domain", "run_graph"]

RUNNER_PRIORITY = 40
"""SCHED_FIFO priority for the runner (recorder, monitor) beside nodes under ``chrt -f 50``: below the loop,
above everything else. At normal priority real-time node processes on two cores starve it: its service
calls and the recorder fall seconds behind, so the recorder loses messages and the runner's waits time out."""

HARDWARE_PRIORITY = 50
"""``thread_priority`` of the rig nodes with the hardware plant by default (as ``plant:=hardware`` launches them)."""

GRAPH_CHECK_PERIOD = 1.0
"""s between two looks, while a run spins, for a second node of one of its nodes' names."""


PROCESS_CHECK_PERIOD = 0.05
"""s between two looks at whether a node process has ended, while the runner spins. Not after every callback:
with the recorder here that is thousands a second, and a look at every process each time is a sizeable share of
this process's time (docs/benchmarks.md, "Costs behind the code's choices")."""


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
        options: how the graph runs (``RigOptions``; default: ``RigOptions()``).
        kwargs: ``RigOptions`` fields, put in ``options`` (``RigGraph(out, files, timing_mode="realtime")``
            is ``RigGraph(out, files, RigOptions(timing_mode="realtime"))``).

    Raises:
        ValueError: an invalid option, or an invalid ``ROS_DOMAIN_ID``.
        TypeError: a keyword argument that is not a ``RigOptions`` field.
        RunFailed: another graph is on the run's domain, or no domain could be leased.
    """

    def __init__(self, out_dir: Path, params_files: Sequence[Path], options: RigOptions | None = None,
                 **kwargs: Any) -> None:
        o = dataclasses.replace(options or RigOptions(), **kwargs)
        self.options = o
        """how the graph runs: ``options`` with ``kwargs`` put in"""
        plant_parameters, record, timing_mode, timeout, env = (o.plant_parameters, o.record, o.timing_mode,
                                                                o.timeout, o.env)
        nodes, record_topics, experiment, driver, plant = o.nodes, o.record_topics, o.experiment, o.driver, o.plant
        composed, prefix, thread_priority, node_prefix = o.composed, o.prefix, o.thread_priority, o.node_prefix
        runner_priority, console, console_port = o.runner_priority, o.console, o.console_port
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
        self.record = record
        self.timeout = timeout
        out_dir.mkdir(parents=True, exist_ok=True)
        logs = out_dir / "logs"
        logs.mkdir(exist_ok=True)
        overrides = out_dir / "run_parameters.yaml"
        overrides.write_text(yaml.safe_dump(run_parameters(
            self.nodes, plant=plant, plant_node=self.plant_node, driver=self.driver, plant_parameters=plant_parameters,
            timing_mode=timing_mode, thread_priority=thread_priority, console=console, console_port=console_port)))
        self.params_files = [*params_files, overrides]
        if experiment is not None:
            (out_dir / "experiment.yaml").write_text(yaml.safe_dump(experiment, sort_keys=False))
        self.processes = node_processes(self.nodes, self.params_files, logs, env, composed=composed, prefix=prefix,
                                        node_prefix=node_prefix, console=console)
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
        self._parameter_clients: dict[str, Any] = {}
        """node -> the runner's SetParameters client of it (``set_parameters``)"""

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
        passed = {f"/{name}" for name in (*self.restarts, *self.down)}
        twice = repeated_names(self.monitor.get_node_names_and_namespaces(), self.own_nodes, passed)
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

        The restarted process talks over UDP only (``graph_launch.restarted_process``). Over UDP a restarted
        node can still stay deaf, more rarely (docs/faults.md, "The cases and their bounds"): ``fault_run`` then
        restarts it once more."""
        old = self.node_process(name)
        self.restarts[name] = self.restarts.get(name, 0) + 1
        suffix = "" if self.restarts[name] == 1 else str(self.restarts[name])
        new = restarted_process(old, self.out_dir / "logs" / f"{name}-restarted{suffix}.log")
        self.processes[self.processes.index(old)] = new
        started = time.monotonic_ns()
        new.start()
        self.down.discard(name)
        return started

    def transition_hardware_plant(self, transition: int, what: str) -> None:
        """Ask /hardware_plant for a lifecycle transition (lifecycle_msgs/Transition id); RunFailed if refused
        (``graph_hardware.transition_hardware_plant``)."""
        graph_hardware.transition_hardware_plant(self.spin_until, self.monitor, transition, what)

    def start(self) -> None:
        """Call the driver's ~/start: step 0 goes out (hardware: activate the hardware plant first)."""
        if self.plant == "hardware":
            graph_hardware.arm_hardware_plant(self.spin_until, self.monitor, self.nodes)
        service = f"/{self.driver}/start"
        self.spin_until(self.monitor.start_client.service_is_ready, f"waiting for the {service} service")
        self.call_idempotent(self.monitor.start_client, Trigger.Request(), f"calling {service}")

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

    def set_parameters(self, node: str, values: dict[str, Any], what: str) -> None:
        """Set ``values`` (name -> value; the type follows the Python value) on ``node`` (e.g. "/valve_driver")
        atomically (``set_parameters_atomically``: all or none, and the node applies them as one change, e.g.
        one redesign for a new design's several parameters); RunFailed with the node's reason if refused.
        Setting a value is idempotent, so the request is repeated until answered (``RepeatedCall``)."""
        if node not in self._parameter_clients:
            self._parameter_clients[node] = self.monitor.create_client(SetParametersAtomically,
                                                                       f"{node}/set_parameters_atomically")
        request = SetParametersAtomically.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                              for k, v in values.items()])
        answer = self.call_idempotent(self._parameter_clients[node], request, what)
        if not answer.result.successful:
            raise RunFailed(f"{what}: {node} refused {sorted(values)}: {answer.result.reason}")

    def wait_complete(self, steps: int) -> RunResult:
        """Wait until the plant has done ``steps`` steps and (lockstep) every message of them is in; the result
        (``graph_completion.wait_complete``)."""
        expected = [t for t in self.record_topics or topics.RIG_TOPICS + (topics.CLOCK,) if t != topics.DIAGNOSTICS]
        return graph_completion.wait_complete(
            self.spin_until, self.monitor, self.recorder, steps, driver=f"/{self.driver}",
            lockstep=self.timing_mode == "lockstep", expected=expected,
            rig_nodes=[f"/{exe}" for _, exe in self.nodes if exe not in self.down],
            node_logs={p.name: p.log_path for p in self.processes if p.log_path})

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


def run_graph(out_dir: Path, params_files: Sequence[Path], steps: int, options: RigOptions | None = None,
              **kwargs: Any) -> RunResult:
    """Run the rig graph for ``steps`` steps (the plant's ``duration`` must match): lockstep, or in real time
    (``timing_mode="realtime"``; ``RunResult.plant_status`` then holds the plant's timing figures).

    ``options`` and ``kwargs`` (``RigOptions`` fields) are ``RigGraph``'s.

    Raises:
        TypeError: a keyword argument that is not a ``RigOptions`` field.
        RunFailed: a node died, would not start, or the run did not finish in time.
    """
    with RigGraph(out_dir, params_files, options, **kwargs) as graph:
        graph.start()
        return graph.wait_complete(steps)
