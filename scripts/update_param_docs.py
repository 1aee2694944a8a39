#!/usr/bin/env python3
"""Write docs/parameters.md from the nodes' ParamSpec tables.

    source scripts/env.sh && python scripts/update_param_docs.py [--check]

The shared rig parameters and the sensor calibration are listed once; each node's
table lists its own. With --check, exit 1 if the file differs (tests/test_docs.py runs
the same comparison).
"""
from __future__ import annotations

import sys
from pathlib import Path

from hb_bag.recorder_node import RECORDER_PARAMETERS
from hb_bag.replay_node import REPLAY_PARAMETERS
from hb_core.param_spec import REALTIME_PARAMETERS, SHARED_PARAMETERS, markdown_table
from hb_console.config import CONSOLE_PARAMETERS
from hb_controller.config import CONTROLLER_PARAMETERS
from hb_plant.config import PLANT_PARAMETERS
from hb_plant.hardware_config import CALIBRATION_PARAMETERS, HARDWARE_PLANT_PARAMETERS, RIG_EMULATOR_PARAMETERS
from hb_sysid.excitation_node import EXCITATION_PARAMETERS
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS

TABLES = {"sim_plant": PLANT_PARAMETERS, "sfc_controller": CONTROLLER_PARAMETERS,
          "valve_driver": VALVE_DRIVER_PARAMETERS, "hardware_plant": HARDWARE_PLANT_PARAMETERS,
          "rig_emulator": RIG_EMULATOR_PARAMETERS, "bag_recorder": RECORDER_PARAMETERS,
          "bag_replay": REPLAY_PARAMETERS, "valve_excitation": EXCITATION_PARAMETERS,
          "hb_console": CONSOLE_PARAMETERS}
"""Every node's full parameter set (what it declares), by node name."""
GROUPS = {"shared": (SHARED_PARAMETERS, "every rig node (set once under `/**` in `rig.yaml`)"),
          "calibration": (CALIBRATION_PARAMETERS, "`hardware_plant` and `rig_emulator` (`hardware.yaml`)"),
          "realtime": (REALTIME_PARAMETERS, "every rig node: scheduling of its real-time threads and the garbage "
                                            "collector after start-up (`hb_core.realtime`, docs/realtime.md)")}
DOC = Path(__file__).resolve().parent.parent / "docs" / "parameters.md"

INTRO = """\
# Parameters

Generated from the code by `python scripts/update_param_docs.py` (a test keeps this file
in step). Every parameter is declared with a description, unit and range (`ros2 param
describe`), loaded from YAML (`src/hb_bringup/config/rig.yaml`; the values under `/**`
are shared by all nodes), and checked at start-up: a bad value stops the node with exit
status 2 and a message naming the parameter and its allowed range. A parameter that can
change at run time is checked again at set time; `ros2 param set` gets the same message
as the reason. Non-SI inputs carry their unit in the name (`load_angle_deg`) and are
converted once.

Precedence: a node's own section in a YAML file outranks a command-line `-p name:=value`
(which applies to `/**`); to override a value that `rig.yaml` sets for a node, give a
second YAML file after it (as `step_load.yaml` does).
"""


def render() -> str:
    parts = [INTRO]
    for name, (specs, who) in GROUPS.items():
        parts.append(f"## {name}\n\nRead by {who}.\n\n{markdown_table(specs)}\n")
    for node, specs in TABLES.items():
        groups = [g for g, (group, _) in GROUPS.items() if all(s in specs for s in group)]
        grouped = {s.name for g in groups for s in GROUPS[g][0]}
        also = f" It also reads the {' and '.join(f'[{g}](#{g})' for g in groups)} parameters." if groups else ""
        own = [s for s in specs if s.name not in grouped]
        parts.append(f"## {node}\n\n`{node}`'s own parameters.{also}\n\n{markdown_table(own)}\n")
    return "\n".join(parts)


def main() -> int:
    text = render()
    if "--check" in sys.argv:
        return int(not DOC.exists() or DOC.read_text() != text)
    DOC.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
