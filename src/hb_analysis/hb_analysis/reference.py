"""The rig loop in one process: the same core objects the nodes build, no DDS (no ROS import).

A lockstep run over DDS must reproduce this loop (to 1e-9 relative; in practice bit
for bit, since CDR carries float64 unchanged). ``node_parameters`` (hb_common) reads a
node's values from the same YAML files the nodes are given, so both sides are
configured from one source.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from hb_core.param_files import node_parameters
from hb_controller.config import CONTROLLER_PARAMETERS, controller_from_parameters
from hb_controller.control_law import StateFeedbackController
from hb_model.units import PA_PER_BAR
from hb_model.valve import ValveModel
from hb_plant.config import PLANT_PARAMETERS, simulator_from_parameters
from hb_plant.simulator import BearingSimulator, SensorNoise
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS, valve_bank_from_parameters
from hb_valve_driver.inverse_valve import InverseValveBank
from numpy.typing import NDArray

__all__ = ["LoopRecord", "node_parameters", "rig_cores", "run_in_process", "valve_run_in_process"]


@dataclass
class LoopRecord:
    """Per-step arrays of an in-process run (N + 1 rows: steps 0..N)."""

    time: NDArray[np.float64]
    state: NDArray[np.float64]
    """as measured (with the configured sensor noise), (N + 1, 4)"""
    true_state: NDArray[np.float64]
    """the simulated shaft's own state, (N + 1, 4)"""
    recess_pressure: NDArray[np.float64]
    load: NDArray[np.float64]
    pressure_command: NDArray[np.float64]
    voltage: NDArray[np.float64]


def rig_cores(files: Sequence[Path], *, controller: Mapping[str, Any] | None = None,
              valve_driver: Mapping[str, Any] | None = None,
              **plant_overrides: Any) -> tuple[BearingSimulator, StateFeedbackController, InverseValveBank]:
    """The simulated plant, control law and valve bank the three nodes build from ``files`` (each node's
    values overridden by ``plant_overrides``, ``controller``, ``valve_driver``)."""
    sim = simulator_from_parameters(node_parameters(files, "sim_plant", PLANT_PARAMETERS, **plant_overrides))
    law = controller_from_parameters(node_parameters(files, "sfc_controller", CONTROLLER_PARAMETERS,
                                                     **(controller or {})))
    bank = valve_bank_from_parameters(node_parameters(files, "valve_driver", VALVE_DRIVER_PARAMETERS,
                                                      **(valve_driver or {})))
    return sim, law, bank


def run_in_process(files: Sequence[Path], steps: int, *, controller: Mapping[str, Any] | None = None,
                   valve_driver: Mapping[str, Any] | None = None,
                   outputs_applied: Callable[[float], bool] | None = None, bumpless: bool = True,
                   voltage_excitation: Callable[[float], NDArray[np.float64]] | None = None,
                   **plant_overrides: Any) -> LoopRecord:
    """Run plant, controller and valve driver cores for ``steps`` steps, as the lockstep graph does.

    ``controller`` and ``valve_driver`` override those nodes' values, ``plant_overrides`` the plant's.
    ``outputs_applied(t)`` false: the rig gets the safe voltages at t, as behind a disarmed hardware
    plant; controller and driver are told so (``bumpless``) or, with ``bumpless=False``, left to
    believe their output is applied (the case to compare with: they integrate and filter commands
    nobody applies, and wind up).
    ``voltage_excitation(t)``: a known signal (4 V) added to the driver's voltages at t (an
    identification input, e.g. ``hb_sysid.excitation.ValveForceExcitation.at``); the record's
    voltages include it.
    """
    sim, law, bank = rig_cores(files, controller=controller, valve_driver=valve_driver, **plant_overrides)
    rows: dict[str, list] = {k: [] for k in LoopRecord.__dataclass_fields__}
    for k in range(steps + 1):
        m = sim.measure()
        applied = outputs_applied is None or outputs_applied(m.time)
        told = applied or not bumpless
        command = law.update(m.state, m.load, applied=told)
        voltage, _ = bank.update(command.pressure, applied=told)
        if not applied:
            voltage = np.full(4, sim.bias_voltage)
        elif voltage_excitation is not None:
            voltage = voltage + voltage_excitation(m.time)
        for key, value in (("time", m.time), ("state", m.state), ("true_state", sim.state),
                           ("recess_pressure", m.pressure),
                           ("load", m.load), ("pressure_command", command.pressure), ("voltage", voltage)):
            rows[key].append(value)
        if k < steps:
            sim.step(voltage)
    return LoopRecord(**{k: np.asarray(v, dtype=float) for k, v in rows.items()})


def valve_run_in_process(excitation: Any, seconds: float, *, pressure_noise: float = 0.0, seed: int = 0,
                         period: float = 1.0e-3, bias_pressure: float = 1.5e6,
                         channel: int = 2, input_delay: int = 0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The open-loop valve experiment in process: u (V) on all four valves, y (bar) of one recess.

    The plant's own simulator (no load), ``excitation.at(t)`` held over each period as the
    ``valve_excitation`` node does, recess ``channel`` (0-based) measured with white
    pressure noise ``pressure_noise`` (Pa). ``input_delay`` samples pass between a voltage
    u_k and the valve (an amplifier, a sensor filter, an I/O box): the valve gets u_k-d,
    and before the record the voltage that holds the bias pressure. Returns N + 1
    samples (u as commanded) for N = seconds / period.
    """
    sim = BearingSimulator(period, bias_pressure, noise=SensorNoise(pressure=pressure_noise, seed=seed))
    n = round(seconds / period)
    u, y = np.empty(n + 1), np.empty(n + 1)
    pending = [ValveModel().voltage_for_pressure(bias_pressure)] * input_delay
    for k in range(n + 1):
        m = sim.measure()
        y[k], u[k] = m.pressure[channel] / PA_PER_BAR, excitation.at(m.time)
        pending.append(u[k])
        if k < n:
            sim.step(np.full(4, pending.pop(0)))
    return u, y
