"""What a rig graph consists of: its nodes' (package, executable) and how they are grouped into processes."""

from __future__ import annotations

RIG_NODES = (("hb_controller", "sfc_controller"), ("hb_valve_driver", "valve_driver"), ("hb_plant", "sim_plant"))
"""(package, executable) of the rig graph; the executable is also the node name."""

HARDWARE_PLANT_NODES = (("hb_plant", "rig_emulator"), ("hb_plant", "hardware_plant"))
"""plant="hardware": the hardware plant (a lifecycle node) and the emulated I/O target in place of sim_plant."""

CONTAINER = ("hb_bringup", "rig_container")
"""composed=True: the rig nodes in one process (``ros2 run hb_bringup rig_container --nodes ...``)."""

CONSOLE = ("hb_console", "foxglove_server")
"""console=True: the Foxglove console (node ``/hb_console``) in its own process beside the graph."""

APPLIED_LISTENERS = ("sfc_controller", "valve_driver")
"""Nodes that hold safe commands until /rig/outputs_applied (latched) says the hardware plant forwards them."""

OWN_PROCESS = ("rig_emulator",)
"""Nodes that keep their own process when composed: the emulated I/O target is the other machine."""
