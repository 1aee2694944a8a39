"""The ``main`` every hbrig node shares (the demo_nodes_py shape)."""

from __future__ import annotations

import sys
from typing import Callable

import rclpy
from hb_model.errors import ParameterError
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node


def make_executor(context: rclpy.context.Context | None = None) -> Executor:
    import os
    if os.environ.get("HB_EXECUTOR", "events") == "events":
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create the node, spin it until Ctrl-C or shutdown, return the exit status.

    A parameter refused at start-up ends the process with status 2 and a message
    naming the parameter and its allowed range.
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
            while True:
                executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            executor.shutdown()
            node.destroy_node()
    return 0
