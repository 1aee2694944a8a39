"""What a run starts: its own parameter sections and its node processes, grouped as the options say (no rclpy)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping, Sequence

from hb_experiments.graph_nodes import CONSOLE, CONTAINER, OWN_PROCESS
from hb_experiments.processes import NodeProcess, ros_args

__all__ = ["RESTART_ENVIRONMENT", "node_processes", "restarted_process", "run_parameters"]

RESTART_ENVIRONMENT = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
"""Added to the environment of a restarted node: UDP only, no shared memory (``RigGraph.restart``)."""


def run_parameters(nodes: Sequence[tuple[str, str]], *, plant: str, plant_node: str, driver: str,
                   plant_parameters: Mapping[str, Any] | None, timing_mode: str, thread_priority: int,
                   console: bool, console_port: int) -> dict[str, Any]:
    """The run's own settings as parameter-file sections (node name -> ``{"ros__parameters": {...}}``).

    Every node of ``nodes`` ((package, executable); the executable is the node name) on simulated time in
    lockstep, at ``thread_priority`` if not 0; the plant (``plant_node``) with ``plant_parameters``, waiting for
    its ``~/start``, and, the simulated one, in ``timing_mode``; a ``driver`` other than the plant waiting for its
    ``~/start`` too; with ``console``, the console on ``console_port`` calling the driver's ``~/start``.
    Node-specific YAML sections outrank command-line ``-p`` values, so these go in a last file of their own.
    """
    sim_time = timing_mode == "lockstep"
    plant_section = {**(plant_parameters or {}), "wait_for_start": True}
    if plant == "sim":
        plant_section["timing_mode"] = timing_mode
    sections = {
        plant_node: {"ros__parameters": plant_section},
        **{exe: {"ros__parameters": {"use_sim_time": sim_time}} for _, exe in nodes
           if exe != plant_node}}
    if thread_priority:
        for _, exe in nodes:
            sections[exe]["ros__parameters"]["thread_priority"] = thread_priority
    if driver != plant_node:
        sections[driver] = {"ros__parameters": {"wait_for_start": True}}
    if console:
        sections["hb_console"] = {"ros__parameters": {"use_sim_time": sim_time, "port": console_port,
                                                      "start_service": f"/{driver}/start"}}
    return sections


def node_processes(nodes: Sequence[tuple[str, str]], params_files: Sequence[Path], logs: Path, env: dict[str, str],
                   *, composed: bool, prefix: Sequence[str], node_prefix: Mapping[str, Sequence[str]] | None,
                   console: bool) -> list[NodeProcess]:
    """The processes (not started) that run ``nodes`` ((package, executable)) with ``params_files``, logging to
    ``logs/<executable>.log``.

    One process per node, or with ``composed`` one ``rig_container`` for every node that neither keeps its own
    process (``OWN_PROCESS``) nor has a ``node_prefix``; ``prefix`` goes before every node process, a node's
    ``node_prefix`` before that. With ``console``, the Foxglove console in a process of its own, never prefixed.
    """
    node_prefix = node_prefix or {}
    separate = [(pkg, exe) for pkg, exe in nodes
                if not composed or exe in OWN_PROCESS or exe in node_prefix]
    processes = [NodeProcess(pkg, exe, ros_args(params_files), log_path=logs / f"{exe}.log", env=env,
                             prefix=[*node_prefix.get(exe, ()), *prefix]) for pkg, exe in separate]
    together = [exe for pkg, exe in nodes if (pkg, exe) not in separate]
    if together:
        processes.append(NodeProcess(*CONTAINER, ["--nodes", ",".join(together), *ros_args(params_files)],
                                     log_path=logs / f"{CONTAINER[1]}.log", env=env, prefix=list(prefix)))
    if console:
        processes.append(NodeProcess(*CONSOLE, ros_args(params_files), log_path=logs / "hb_console.log",
                                     env=env))
    return processes


def restarted_process(old: NodeProcess, log_path: Path) -> NodeProcess:
    """A new process (not started) for ``old``'s node, as it was started, with ``RESTART_ENVIRONMENT`` added.

    The restarted process talks over UDP only (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``): Fast DDS's
    shared-memory port of a killed process can leave the process that takes it over matched but deaf
    (eProsima/Fast-DDS#5053, #5469).
    """
    env = {**(old.env if old.env is not None else os.environ), **RESTART_ENVIRONMENT}
    return NodeProcess(old.package, old.name, old.args, log_path=log_path, env=env, prefix=old.prefix)
