"""The rig loop in one process: the same core objects the nodes build, no DDS (no ROS import).

A lockstep run over DDS must reproduce this loop (to 1e-9 relative; in practice bit
for bit, since CDR carries float64 unchanged). ``node_parameters`` reads a node's
values from the same YAML files the nodes are given, so both sides are configured
from one source.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml
from hb_common.param_spec import ParamSpec, defaults
from hb_controller.config import CONTROLLER_PARAMETERS, controller_from_parameters
from hb_plant.config import PLANT_PARAMETERS, simulator_from_parameters
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS, valve_bank_from_parameters
from numpy.typing import NDArray


def node_parameters(files: Sequence[Path], node: str, specs: Sequence[ParamSpec],
                    **overrides: Any) -> dict[str, Any]:
    """The values ``node`` gets from ``files`` (``/**`` then its own section, later files winning)."""
    known = {s.name for s in specs}
    values: dict[str, Any] = {}
    for f in files:
        doc = yaml.safe_load(Path(f).read_text()) or {}
        for section in ("/**", node, f"/{node}"):
            params = (doc.get(section) or {}).get("ros__parameters", {})
            values.update({k: v for k, v in params.items() if k in known})
    values.update(overrides)
    return defaults(specs, **values)


@dataclass
class LoopRecord:
    """Per-step arrays of an in-process run (N + 1 rows: steps 0..N)."""

    time: NDArray[np.float64]
    state: NDArray[np.float64]
    recess_pressure: NDArray[np.float64]
    load: NDArray[np.float64]
    pressure_command: NDArray[np.float64]
    voltage: NDArray[np.float64]


def run_in_process(files: Sequence[Path], steps: int, **plant_overrides: Any) -> LoopRecord:
    """Run plant, controller and valve driver cores for ``steps`` steps, as the lockstep graph does."""
    sim = simulator_from_parameters(node_parameters(files, "sim_plant", PLANT_PARAMETERS, **plant_overrides))
    law = controller_from_parameters(node_parameters(files, "sfc_controller", CONTROLLER_PARAMETERS))
    bank = valve_bank_from_parameters(node_parameters(files, "valve_driver", VALVE_DRIVER_PARAMETERS))
    rows: dict[str, list] = {k: [] for k in LoopRecord.__dataclass_fields__}
    for k in range(steps + 1):
        m = sim.measure()
        command = law.update(m.state, m.load)
        voltage, _ = bank.update(command.pressure)
        for key, value in (("time", m.time), ("state", m.state), ("recess_pressure", m.pressure),
                           ("load", m.load), ("pressure_command", command.pressure), ("voltage", voltage)):
            rows[key].append(value)
        if k < steps:
            sim.step(voltage)
    return LoopRecord(**{k: np.asarray(v, dtype=float) for k, v in rows.items()})
