"""How ``RigGraph`` runs the rig graph: its options, each with its default (no ROS import)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence


@dataclass(frozen=True)
class RigOptions:
    """The options of a ``RigGraph`` run; the defaults are a recorded lockstep run of sim_plant, one process per node.

    Attributes:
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
    """

    plant_parameters: dict[str, object] | None = None
    record: bool = True
    timing_mode: str = "lockstep"
    timeout: float = 120.0
    env: dict[str, str] | None = None
    nodes: Sequence[tuple[str, str]] | None = None
    record_topics: Sequence[str] | None = None
    experiment: dict[str, object] | None = None
    driver: str | None = None
    plant: str = "sim"
    composed: bool | None = None
    prefix: Sequence[str] = ()
    thread_priority: int | None = None
    node_prefix: Mapping[str, Sequence[str]] | None = None
    runner_priority: int = 0
    console: bool = False
    console_port: int = 8765
