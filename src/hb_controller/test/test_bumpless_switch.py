"""A redesign switched to while the loop runs moves the commands by no more than one sample's normal change."""

from __future__ import annotations

import pytest
import numpy as np
from hb_core.param_spec import defaults
from hb_controller.control_law import GainSwitch
from hb_controller.config import CONTROLLER_PARAMETERS, controller_from_parameters, design_from_parameters
from hb_model.bearing import PAPER_FILM
from hb_model.load_profiles import StepLoad
from hb_model.valve import ValveModel
from hb_plant.simulator import BearingSimulator, SensorNoise
from hb_valve_driver.inverse_valve import InverseValveBank

T, P0 = 1e-3, 1.5e6
SIGMA = 5.0e-8
"""m: displacement sensor noise, the rig's order"""
SWITCH_AT = 600
"""sample of the switch: under the held load, the integrators charged and settled"""
# No load feedforward: the integrators carry the whole 300 N load, so a switch that kept them as they
# are would move the command by K_z' z - K_z z, far beyond the noise.
START = {"design_method": "lqr", "load_feedforward": False, "design_film": "isotropic_soft"}
NEW = {**START, "lqr_integral_weight": 4.0 * defaults(CONTROLLER_PARAMETERS)["lqr_integral_weight"],
       "design_film": "parameters",
       "film_stiffness": [PAPER_FILM.K_xx, PAPER_FILM.K_xy, PAPER_FILM.K_yx, PAPER_FILM.K_yy],
       "film_damping": [PAPER_FILM.C_xx, PAPER_FILM.C_xy, PAPER_FILM.C_yx, PAPER_FILM.C_yy]}
"""a redesign on the paper's film (another film, another integral weight): every gain changes"""


def run(switch: bool, steps: int = SWITCH_AT + 200) -> tuple[np.ndarray, np.ndarray, GainSwitch | None]:
    """The loop on the simulated rig under a held 300 N load; at ``SWITCH_AT`` the design NEW switched to
    with ``retune`` (``switch``) or not. Returns the pressure commands (steps, 4), the voltages (steps, 4)
    and what retune reported."""
    sim = BearingSimulator(T, P0, load=StepLoad(magnitude=300.0, start=0.0, duration=10.0),
                           noise=SensorNoise(displacement=SIGMA, seed=7), command_delay=1)
    law = controller_from_parameters(defaults(CONTROLLER_PARAMETERS, **START))
    bank = InverseValveBank(ValveModel(), T, 2000.0, (0.0, 10.0))
    new = design_from_parameters(defaults(CONTROLLER_PARAMETERS, **NEW))
    pressures, voltages, report = [], [], None
    for k in range(steps):
        if k == SWITCH_AT and switch:
            report = law.retune(new.gains, new.estimator_gain)
        m = sim.measure()
        command = law.update(m.state, m.load)
        pressures.append(command.pressure)
        voltage = bank.update(command.pressure)[0]
        voltages.append(voltage)
        sim.step(voltage)
    return np.array(pressures), np.array(voltages), report


def normal_change(signal: np.ndarray) -> float:
    """The largest sample-to-sample change over the 200 samples before the switch (per channel, then max)."""
    return float(np.abs(np.diff(signal[SWITCH_AT - 200:SWITCH_AT], axis=0)).max())


def test_the_switch_step_in_pressure_and_voltage_is_within_one_samples_normal_change():
    pressure, voltage, report = run(True)
    at_switch_p = float(np.abs(pressure[SWITCH_AT] - pressure[SWITCH_AT - 1]).max())
    at_switch_v = float(np.abs(voltage[SWITCH_AT] - voltage[SWITCH_AT - 1]).max())
    assert at_switch_p <= normal_change(pressure), (at_switch_p, normal_change(pressure))
    assert at_switch_v <= normal_change(voltage), (at_switch_v, normal_change(voltage))
    assert report is not None and report.bump < 1e-6 * P0, report     # the integrals took up all of it
    # swapping the gains alone would have stepped the differential pressure by many samples' change
    assert report.gap > 5 * normal_change(pressure), (report, normal_change(pressure))


@pytest.mark.slow
def test_after_the_switch_the_loop_runs_the_new_design_and_holds_the_shaft():
    pressure, _, _ = run(True, steps=SWITCH_AT + 1500)
    kept, _, _ = run(False, steps=SWITCH_AT + 1500)
    assert not np.allclose(pressure[-500:], kept[-500:])                # the new gains act
    assert np.all(np.isfinite(pressure)) and np.abs(pressure - P0).max() < P0
