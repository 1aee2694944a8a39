"""hb_experiments: experiments that start the rig's node processes and record them.

Public API: ``RigGraph`` / ``run_graph`` (the graph as processes, recorded, until a
lockstep run ends; ``RigOptions`` how), ``NodeProcess`` / ``executable`` / ``ros_args`` (a node started the
way ``ros2 run`` starts it). The commands (step_load_experiment, valve_identification_
experiment, controller_replay, dds_cross_check, bag_report) are modules of their own.
"""

from __future__ import annotations

from hb_experiments.graph_run import RigGraph, RigOptions, RunFailed, RunResult, run_graph
from hb_experiments.processes import NodeFailed, NodeProcess, executable, ros_args

__all__ = ["NodeFailed", "NodeProcess", "RigGraph", "RigOptions", "RunFailed", "RunResult", "executable", "ros_args",
           "run_graph"]
