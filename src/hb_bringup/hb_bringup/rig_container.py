"""``ros2 run hb_bringup rig_container``: several rig nodes in one process, one executor.

    ros2 run hb_bringup rig_container --ros-args --params-file rig.yaml
    ros2 run hb_bringup rig_container --nodes hardware_plant,sfc_controller,valve_driver --ros-args ...

The Python counterpart of rclcpp_components' component container: the nodes named by
``--nodes`` (default: the simulated rig ``sim_plant,sfc_controller,valve_driver``) are
built in this process and spun by one executor. Each node keeps its name, its
parameters (its own YAML section; ``-p`` applies to all), its services and its topics:
another process (the recorder, a monitor, ``ros2 topic echo``) sees the same graph as
with one process per node. What composition saves is the hops between processes on
the control path: a control-path message from one node here to another is handed over
in the publishing call (``hb_common.in_process``, enabled by ``node_main.run_nodes``; DDS
inside the process with ``HB_IN_PROCESS=off``), and goes over DDS only to readers outside
the links.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Callable

from hb_common.node_main import run_nodes
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

COMPONENTS: dict[str, str] = {
    "sim_plant": "hb_plant.sim_plant_node:SimPlant",
    "hardware_plant": "hb_plant.hardware_plant_node:HardwarePlant",
    "rig_emulator": "hb_plant.rig_emulator_node:RigEmulatorNode",
    "sfc_controller": "hb_controller.sfc_controller_node:SfcController",
    "valve_driver": "hb_valve_driver.valve_driver_node:ValveDriver",
}
"""Node name (= its ``ros2 run`` executable) -> ``module:class`` of the node."""

DEFAULT_NODES = ("sim_plant", "sfc_controller", "valve_driver")


def component(name: str) -> Callable[[], Node]:
    """The node class of ``name`` (a key of ``COMPONENTS``).

    Raises:
        ValueError: ``name`` is no rig node.
    """
    if name not in COMPONENTS:
        raise ValueError(f"--nodes: {name!r} is no rig node; allowed: {', '.join(COMPONENTS)}")
    module, cls = COMPONENTS[name].split(":")
    return getattr(importlib.import_module(module), cls)


def main(args: list[str] | None = None) -> int:
    argv = sys.argv if args is None else args
    parser = argparse.ArgumentParser(prog="rig_container", description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", default=",".join(DEFAULT_NODES),
                        help=f"comma-separated rig nodes to run in this process (of {', '.join(COMPONENTS)})")
    options = parser.parse_args(remove_ros_args(argv)[1:])
    names = [n.strip() for n in options.nodes.split(",") if n.strip()]
    if len(set(names)) != len(names) or not names:
        parser.error(f"--nodes: {options.nodes!r}: each rig node at most once, at least one")
    try:
        factories = [component(n) for n in names]
    except ValueError as err:
        parser.error(str(err))
    return run_nodes(factories, argv)


if __name__ == "__main__":
    raise SystemExit(main())
