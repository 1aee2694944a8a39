#!/usr/bin/env python3
"""Rewrite the parameter tables in README.md from the nodes' ParamSpec tables.

    source scripts/env.sh && python scripts/update_readme_tables.py [--check]

Each table sits between `<!-- params:NODE -->` and `<!-- /params -->`. With --check,
exit 1 if README.md differs (tests/test_docs.py runs the same comparison).
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

from hb_common.param_spec import markdown_table
from hb_controller.config import CONTROLLER_PARAMETERS
from hb_experiments.bag_recorder_node import RECORDER_PARAMETERS
from hb_experiments.excitation_node import EXCITATION_PARAMETERS
from hb_experiments.replay_node import REPLAY_PARAMETERS
from hb_plant.config import PLANT_PARAMETERS
from hb_plant.hardware_config import HARDWARE_PLANT_PARAMETERS, RIG_EMULATOR_PARAMETERS
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS

TABLES = {"sim_plant": PLANT_PARAMETERS, "sfc_controller": CONTROLLER_PARAMETERS,
          "valve_driver": VALVE_DRIVER_PARAMETERS, "bag_recorder": RECORDER_PARAMETERS,
          "valve_excitation": EXCITATION_PARAMETERS, "bag_replay": REPLAY_PARAMETERS}
TABLES.update({"hardware_plant": HARDWARE_PLANT_PARAMETERS, "rig_emulator": RIG_EMULATOR_PARAMETERS})
README = Path(__file__).resolve().parent.parent / "README.md"
BLOCK = re.compile(r"(<!-- params:(\w+) -->\n).*?(<!-- /params -->)", re.S)


def render(text: str) -> str:
    return BLOCK.sub(lambda m: m.group(1) + markdown_table(TABLES[m.group(2)]) + "\n" + m.group(3), text)


def main() -> int:
    text = README.read_text()
    new = render(text)
    if "--check" in sys.argv:
        return int(new != text)
    README.write_text(new)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
