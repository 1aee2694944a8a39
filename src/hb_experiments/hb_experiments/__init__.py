"""hb_experiments: experiments that start the rig's node processes and record them.

Public API: ``RigGraph`` / ``run_graph`` (the graph as processes, recorded, until a
lockstep run ends; ``RigOptions`` how), ``NodeProcess`` / ``executable`` / ``ros_args`` (a node started the
way ``ros2 run`` starts it). The commands (step_load_experiment, valve_identification_
experiment, controller_replay, dds_cross_check, bag_report) are modules of their own; so are the
commissioning stages (``commissioning``: the stage runner and its record; ``sensor_check``: stage 1's
criteria; ``commission_stages``: the stages on the rig; ``commissioning_report``: the report).

The API is imported when first asked for (PEP 562), so that ``import hb_experiments.bag_report``
(post-processing, no ROS) does not load rclpy with ``graph_run``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hb_experiments.graph_run import RigGraph, RigOptions, RunFailed, RunResult, run_graph
    from hb_experiments.processes import NodeFailed, NodeProcess, executable, ros_args

_HOMES = {"RigGraph": "graph_run", "RigOptions": "graph_run", "RunFailed": "graph_run",
          "RunResult": "graph_run", "run_graph": "graph_run",
          "NodeFailed": "processes", "NodeProcess": "processes", "executable": "processes", "ros_args": "processes"}
"""Each name of the API and the module of this package that defines it."""

__all__ = ["NodeFailed", "NodeProcess", "RigGraph", "RigOptions", "RunFailed", "RunResult", "executable", "ros_args",
           "run_graph"]


def __getattr__(name: str) -> Any:
    """The API name ``name``, imported from its module on first use.

    Raises:
        AttributeError: ``name`` is not in ``__all__``.
    """
    if name not in _HOMES:
        raise AttributeError(f"module 'hb_experiments' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"hb_experiments.{_HOMES[name]}"), name)
    globals()[name] = value
    return value
