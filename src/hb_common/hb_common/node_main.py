"""The ``main`` every hbrig node shares (the demo_nodes_py shape)."""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
from typing import Callable, Sequence

import rclpy
from rclpy.signals import SignalHandlerOptions
from hb_model.errors import ParameterError
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from hb_common import in_process
from hb_core.fastdds_shm import remove_zombies
from hb_core.realtime import (ThreadSettings, WakeupLatencyHold, apply_thread_settings, freeze_garbage_collector,
                              hold_wakeup_latency, requested, runs_real_time)


def make_executor(context: rclpy.context.Context | None = None) -> Executor:
    """The executor every hbrig process spins.

    rclpy's EventsExecutor by default: in a three-process lockstep ring it turns several times
    as many steps per second as the SingleThreadedExecutor (docs/benchmarks.md, "Costs behind the code's choices").
    ``HB_EXECUTOR=single`` selects the SingleThreadedExecutor.
    """
    if os.environ.get("HB_EXECUTOR", "events") == "single":
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


MAX_EXECUTOR_ERRORS = 100
"""Executor errors a running process survives (each loses one event) before it gives up."""

TEARDOWN_LIMIT = 10.0
"""Seconds a process may take to end once it stops spinning. Past them it writes every thread's traceback to
stderr and ends with status 1, rather than stay behind: Fast DDS 3.2 can block for good inside
``rmw_destroy_node`` (the participant's ``set_listener`` waiting for a discovery callback of another process
leaving at the same moment), which would leave a rig process running until it is killed by hand."""


def _executor_thread_settings(nodes: Sequence[Node]) -> None:
    """Apply the nodes' ``thread_priority`` / ``cpu_affinity`` to the calling (executor) thread.

    In one process the executor thread runs every node's callbacks, so it gets the highest
    priority any of them asks for and the cores they name together; each node reports the result.
    A real-time process (a ``thread_priority`` above 0, or started under ``chrt``) also holds the CPU wake-up
    latency request (``hold_wakeup_latency``) at the smallest ``cpu_wakeup_latency`` its nodes ask for, until
    it ends.
    """
    asked = [requested({n: node.get_parameter(n).value for n in ("thread_priority", "cpu_affinity")
                        if node.has_parameter(n)}) for node in nodes]
    priority = max((a[0] for a in asked), default=0)
    cpus = sorted({c for a in asked for c in a[1] if c >= 0}) or [-1]
    results: list[ThreadSettings | WakeupLatencyHold] = []
    if priority != 0 or cpus != [-1]:
        results.append(apply_thread_settings("executor", priority, cpus))
    latencies = [float(node.get_parameter("cpu_wakeup_latency").value) for node in nodes
                 if node.has_parameter("cpu_wakeup_latency")]
    if latencies and (priority > 0 or runs_real_time()):
        # a real-time process (asked for, or started under chrt): its wake-ups may not wait for a core to
        # leave deep idle
        results.append(hold_wakeup_latency(min((t for t in latencies if t >= 0), default=-1.0)))
    for node in nodes:
        diagnostics = getattr(node, "diagnostics", None)
        if diagnostics is not None:
            diagnostics.thread_settings.extend(results)
        for result in results:
            if result.fallback:
                node.get_logger().warning("; ".join(result.problems))


def run_nodes(make_nodes: Sequence[Callable[[], Node]], args: list[str] | None = None) -> int:
    """Create the nodes in one process, spin them in one executor until Ctrl-C or shutdown.

    The shape of rclcpp_components' component container: one executor, one thread for
    every node's callbacks. With more than one node the control path between them is handed
    over in the publishing call (``in_process``, like rclcpp's intra-process communication;
    ``HB_IN_PROCESS=off`` leaves it to DDS), and every topic is still published over DDS to the
    readers of other processes, which see the same messages as with one process per node.

    A parameter refused at start-up ends the process with status 2 and a message
    naming the parameter and its allowed range. The loop is ``spin_once`` until a stop is
    asked for (below) or the context ends, and a callback that fails only because Ctrl-C has
    just invalidated the context (a publish racing the shutdown) is a normal shutdown, not an
    error. After start-up the executor
    thread takes the nodes' real-time settings and the garbage collector is frozen
    (``gc_freeze``).

    SIGINT and SIGTERM (Ctrl-C, ``ros2 launch`` forwarding it, ``kill``) only ask the loop
    to stop: the executor stops, the nodes are destroyed (the hardware plant sends its
    safe datagram, the recorder closes its bag) and only then is the context shut down,
    so no callback ever runs against an invalid context and the process exits 0. A teardown that
    has not ended after ``TEARDOWN_LIMIT`` seconds ends the process with status 1 and every thread's
    traceback on stderr.
    """
    stop = threading.Event()

    def request_stop(signum: int, _frame: object) -> None:
        stop.set()
    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _spin_nodes(make_nodes, args, stop)
    finally:
        faulthandler.cancel_dump_traceback_later()     # ended in time (see TEARDOWN_LIMIT)
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _refusing_nodes(err: BaseException, made: Sequence[Node]) -> list[Node]:
    """The half-built nodes whose constructor raised ``err`` (the ``self`` of its traceback's frames).

    The context's shutdown would call their own ``destroy_node``, which expects a whole node
    (its socket, its bag writer) and fails with an AttributeError traceback; rclpy's
    ``Node.destroy_node`` alone is what such a node needs, and takes it off the context.
    """
    found: list[Node] = []
    tb = err.__traceback__
    while tb is not None:
        obj = tb.tb_frame.f_locals.get("self")
        if isinstance(obj, Node) and all(obj is not n for n in [*made, *found]):
            found.append(obj)
        tb = tb.tb_next
    return found


def _spin_nodes(make_nodes: Sequence[Callable[[], Node]], args: list[str] | None, stop: threading.Event) -> int:
    if len(make_nodes) > 1 and os.environ.get("HB_IN_PROCESS", "on") != "off":
        in_process.enable()     # composed: the control path between these nodes is handed over in process
    # before this process's participant: zombie shared-memory files slow every DDS transfer on the machine
    cleaning = remove_zombies()
    with rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO):
        nodes: list[Node] = []
        try:
            for make in make_nodes:
                nodes.append(make())
        except (ParameterError, ParameterException) as err:
            print(f"[FATAL] {err}", file=sys.stderr, flush=True)
            for half in _refusing_nodes(err, nodes):
                Node.destroy_node(half)
            for node in nodes:
                node.destroy_node()
            return 2
        if cleaning.zombie_segments or cleaning.zombie_ports:
            nodes[0].get_logger().warning(f"{cleaning.summary()}: they slow every DDS transfer on this machine "
                                          f"(docs/realtime.md, \"Zombie shared-memory files\")")
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        _executor_thread_settings(nodes)
        if any(node.has_parameter("gc_freeze") and node.get_parameter("gc_freeze").value for node in nodes):
            freeze_garbage_collector()
        conversion_errors = 0
        try:
            while rclpy.ok() and not stop.is_set():
                try:
                    executor.spin_once(timeout_sec=0.1)
                except RuntimeError as err:     # rclpy's RCLError included
                    # after shutdown (a publish racing Ctrl-C) no error. While running: the EventsExecutor
                    # can fail to convert a callback argument under heavy load ("Unable to convert call
                    # argument '0' to Python object"); that event is lost, the process goes on (a dead rig
                    # process is worse), unless it keeps happening (MAX_EXECUTOR_ERRORS).
                    if not rclpy.ok():
                        break
                    conversion_errors += 1
                    print(f"[WARN] executor: {err}; event dropped ({conversion_errors})", file=sys.stderr,
                          flush=True)
                    if conversion_errors > MAX_EXECUTOR_ERRORS:
                        raise
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            faulthandler.dump_traceback_later(TEARDOWN_LIMIT, exit=True)
            executor.shutdown()
            in_process.LINKS.clear()    # a node's own thread (the hardware plant's I/O) may still publish
            for node in reversed(nodes):
                node.destroy_node()
    return 0


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """One node in its own process (``ros2 run``): ``run_nodes`` with one node."""
    return run_nodes([make_node], args)
