"""The entry points of the node executables (``console_scripts``): Ctrl-C is handled before the heavy imports.

Importing a node module (rclpy, numpy, scipy, the node's cores) takes a good part of a
start. A console script pointing at ``hb_plant.sim_plant_node:main`` would import all
of it under Python's default SIGINT handler, so a Ctrl-C in that time (``ros2 launch``
stopped while its nodes start) would print a KeyboardInterrupt traceback. Every node
executable points here instead: this module imports only the standard library, makes
SIGINT and SIGTERM end the process at once with status 0 (nothing has been created yet
that needs closing), then imports the node module and runs its ``main``, which installs
its own handling (``node_main.run_nodes``: stop, destroy the nodes, status 0).

What comes before this module runs is Python's own start-up and the generated script's
entry-point lookup (``importlib.metadata``): a SIGINT there still ends the process the
default way.

The table names modules by string only, and only in this module: the packages' own
``__init__`` (``hb_bag``'s, ``hb_console``'s) import too much to hold an entry point.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from types import FrameType
from typing import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
ROS_ARGUMENT_ERRORS = ("RCLInvalidROSArgsError", "UnknownROSArgsError")
BAD_PARAMETER_FILE = "Couldn't parse params file"
"""rcl's words for a parameter file it refuses (``rclpy.init`` raises a plain RCLError with them)."""


def _exit_now(signum: int, _frame: FrameType | None) -> None:
    """Start-up, before any node exists: end at once, status 0 (a requested stop is not an error)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(0)


def run(target: str, args: list[str] | None = None) -> int:
    """Handle SIGINT/SIGTERM, then import ``target`` ("module:function") and return what the function returns.

    Returns the exit status of the node's ``main`` (0 when stopped by SIGINT/SIGTERM, 2 for a
    refused parameter). After it has returned, SIGINT and SIGTERM are ignored: the process is
    ending, and a second Ctrl-C must not interrupt its exit with a traceback.
    """
    for sig in STOP_SIGNALS:
        signal.signal(sig, _exit_now)
    module, _, function = target.partition(":")
    main: Callable[..., int] = getattr(importlib.import_module(module), function)
    try:
        return main(args)
    except RuntimeError as err:
        # rclpy's RCLInvalidROSArgsError / UnknownROSArgsError (its pybind module names them only), or rcl's
        # init refusing a parameter file: the user's input, refused like a bad parameter, without a traceback
        if type(err).__name__ not in ROS_ARGUMENT_ERRORS and BAD_PARAMETER_FILE not in str(err):
            raise
        print(f"[FATAL] invalid ROS arguments: {str(err).splitlines()[0]}", file=sys.stderr, flush=True)
        return 2
    finally:
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)


def _entry(target: str) -> Callable[[], int]:
    def main() -> int:
        return run(target)
    main.__doc__ = f"``{target}`` behind the start-up signal handling (``hb_common.entry.run``)."
    return main


sim_plant = _entry("hb_plant.sim_plant_node:main")
hardware_plant = _entry("hb_plant.hardware_plant_node:main")
rig_emulator = _entry("hb_plant.rig_emulator_node:main")
sfc_controller = _entry("hb_controller.sfc_controller_node:main")
valve_driver = _entry("hb_valve_driver.valve_driver_node:main")
bag_recorder = _entry("hb_bag.recorder_node:main")
bag_replay = _entry("hb_bag.replay_node:main")
foxglove_server = _entry("hb_console.console_node:main")
rig_container = _entry("hb_bringup.rig_container:main")
valve_excitation = _entry("hb_sysid.excitation_node:main")
