"""The valve driver's models of the four valves: matched to the rig's real valves, a pressure step on one recess
is followed; with the one shared model it is off by that valve's gain error."""

from __future__ import annotations

import numpy as np
import pytest
from hb_analysis.reference import rig_cores
from hb_core.param_spec import VALVE_SPREAD_PARAMETERS
from hb_plant.config import PLANT_PARAMETERS
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS

REAL_VALVES = {"valve_gain_scale": [0.9, 1.25, 0.8, 1.1], "valve_pole_scale": [1.0, 1.0, 0.7, 1.3, 1.2, 0.6, 0.9, 1.4]}
"""The rig's four valves, each off Eq. 12 in its own way."""
STEP = 1.0e5
"""Pa: the step on the pressure command of recess 2 (the valve with the largest gain error, +25 %)"""


def _pressure_after_step(driver: dict) -> np.ndarray:
    """Recess pressures less the bias (Pa, (5000, 4): 5 s) of the simulated rig with REAL_VALVES, driven open
    loop by the valve driver's core with its ``driver`` parameters: every command at the bias pressure, recess
    2's stepped by STEP at sample 10; no command delay, so the voltage of sample k acts over [t_k, t_k+1)."""
    sim, _, bank = rig_cores([], valve_driver=driver, load_profile="none", command_delay=0, **REAL_VALVES)
    P0 = sim.pressure[0]
    out = []
    for k in range(5000):
        command = np.full(4, P0)
        command[1] += STEP if k >= 10 else 0.0
        out.append(sim.pressure)
        sim.step(bank.update(command)[0])
    return np.array(out) - P0


def test_the_spread_parameters_are_one_spec_shared_by_plant_and_driver():
    for spec in VALVE_SPREAD_PARAMETERS:
        assert spec in PLANT_PARAMETERS and spec in VALVE_DRIVER_PARAMETERS


def test_driver_models_of_the_real_valves_follow_a_step_on_one_recess():
    """As test_inverse_valve's shared-model step: within 5 % one period after the step, no overshoot beyond
    1 %, there to 1e-4 after 0.1 s; the other recesses stay at the bias. With the one shared model the
    recess is never within 20 % of its command and settles off by its valve's gain error (+25 %)."""
    matched = _pressure_after_step(REAL_VALVES)
    step = matched[10:, 1]
    assert step[1] > 0.95 * STEP and step.max() < 1.01 * STEP
    assert np.abs(step[100:] - STEP).max() < 1e-4 * STEP
    assert np.abs(matched[:, [0, 2, 3]]).max() < 1e-6 * STEP
    shared = _pressure_after_step({})[10:, 1]
    assert np.abs(shared[1:] - STEP).min() > 0.2 * STEP
    assert shared[-1] == pytest.approx(1.25 * STEP, rel=1e-3)
