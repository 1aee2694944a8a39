"""The ``main`` every hbrig node shares (the demo_nodes_py shape)."""

from __future__ import annotations

import os
import sys
from typing import Callable

import rclpy
from hb_model.errors import ParameterError
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node


def make_executor(context: rclpy.context.Context | None = None) -> Executor:
    """The executor every hbrig process spins.

    rclpy's EventsExecutor by default: in a three-process lockstep ring it turns about
    three times as many steps per second as the SingleThreadedExecutor on this kind of
    machine. ``HB_EXECUTOR=single`` selects the SingleThreadedExecutor.
    """
    if os.environ.get("HB_EXECUTOR", "events") == "single":
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create the node, spin it until Ctrl-C or shutdown, return the exit status.

    A parameter refused at start-up ends the process with status 2 and a message
    naming the parameter and its allowed range. The loop is ``spin_once`` while the
    context is valid (an EventsExecutor in ``spin()`` was seen to ignore SIGINT), and a
    callback that fails only because Ctrl-C has just invalidated the context (a publish
    racing the shutdown) is a normal shutdown, not an error.
    """
    with rclpy.init(args=args):
        try:
            node = make_node()
        except (ParameterError, ParameterException) as err:
            print(f"[FATAL] {err}", file=sys.stderr, flush=True)
            return 2
        executor = make_executor()
        executor.add_node(node)
        try:
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except RuntimeError:            # rclpy's RCLError included
            # RuntimeError: the EventsExecutor was seen (once in about ten hardware_plant runs, at the
            # end of a run) to fail converting a callback argument; after shutdown that is no error
            if rclpy.ok():
                raise
        finally:
            executor.shutdown()
            node.destroy_node()
    return 0
