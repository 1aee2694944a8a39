"""The film from displacements alone (``hb_sysid.film_displacement``): the exact two-step equation, no velocity
read, rows a late host or a clipped recess spoils left out (cores, no DDS).

Closed-loop records of the in-process rig loop (the nodes' cores, the default controller, one sample of
command delay) on a film with the paper's poles turned by 35 degrees and four valves off the model, excited
by the stage-4 push-pull signal added to the valve commands.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import step_load_files
from hb_model.bearing import BearingParameters
from hb_model.uncertainty import NOMINAL_FILM_ANGLE, film
from hb_model.valve import ValveModel, perturbed_valve
from hb_sysid.excitation import ValveForceExcitation
from hb_sysid.film_displacement import (equation_rows, fast_pole, fit_film_displacements, shaft_discretisation,
                                        two_step)
from hb_sysid.film_fit import fit_film
from hb_sysid.film_report import identify_film_displacements, loop_film_data
from hb_sysid.valve_fit import IdentificationError

TRUE = film(NOMINAL_FILM_ANGLE + np.radians(35.0), (1.1, 0.9), (1.1, 0.9))
GAINS, POLES = (1.1, 0.9, 0.95, 1.05), (0.85, 1.2, 1.1, 0.9, 0.95, 1.1, 1.15, 0.8)
VALVES = [perturbed_valve(ValveModel(), GAINS[i], POLES[2 * i:2 * i + 2]) for i in range(4)]
NOISE = {"noise_displacement_std": 5e-9, "noise_velocity_std": 0.0, "noise_pressure_std": 2000.0}
"""the emulated target's sensor noise in the commissioning tests"""


def _truth() -> np.ndarray:
    return np.concatenate([TRUE.stiffness.ravel(), TRUE.damping.ravel()])


@pytest.fixture(scope="module")
def record():
    """20 s at the stage-4 signal (+-0.6 V, 200 bits/s), the velocity column NaN: the fit may not read it."""
    excitation = ValveForceExcitation(amplitude=0.6, bit_period=0.005)
    rec = run_in_process(step_load_files(), 20000, load_profile="none", **NOISE, noise_seed=3,
                         voltage_excitation=excitation.at, **TRUE.as_lists(), valve_gain_scale=list(GAINS),
                         valve_pole_scale=list(POLES))
    data = loop_film_data(rec, np.array([excitation.at(t) for t in rec.time]))
    state = data.state.copy()
    start = fit_film(data, command_delay=1).film           # the integrated fit, with the true velocity
    state[:, [1, 3]] = np.nan
    return replace(data, state=state), start


def test_two_steps_without_the_velocity_are_two_steps_of_the_state():
    """X_k+1 from X_k, X_k-1 and the inputs equals the state stepped twice, for any start state."""
    theta, poles, T = _truth(), np.array([fast_pole(v) for v in VALVES]), 1e-3
    phi, g = shaft_discretisation(theta, BearingParameters(), T, poles)
    A1, A2, B0, B1 = two_step(theta, BearingParameters(), T, poles)
    rng = np.random.default_rng(0)
    x0, u0, u1 = rng.normal(size=4) * [1e-6, 1e-4, 1e-6, 1e-4], rng.normal(size=12) * 1e5, rng.normal(size=12) * 1e5
    x1 = phi @ x0 + g @ u0
    x2 = phi @ x1 + g @ u1
    predicted = A1 @ x1[[0, 2]] + A2 @ x0[[0, 2]] + B0 @ u1 + B1 @ u0
    assert np.allclose(predicted, x2[[0, 2]], rtol=1e-9, atol=1e-18)


def test_the_film_comes_within_its_standard_errors_without_a_velocity(record):
    data, start = record
    ident = identify_film_displacements(data, start, valves=VALVES)
    z = (ident.fit.theta - _truth()) / ident.fit.std
    assert np.all(np.abs(z) < 3.5), z
    assert min(ident.validation_fit) > 90.0
    soft = ident.fit.soft_axis()
    _vals, vecs = np.linalg.eigh((TRUE.stiffness + TRUE.stiffness.T) / 2.0)
    truth = float(vecs[:, 0] @ TRUE.stiffness @ vecs[:, 0])
    assert abs(soft["stiffness_N_per_m"] - truth) < 3.5 * soft["stiffness_std"], (soft, truth)


def test_samples_a_late_host_superseded_are_in_no_equation(record):
    """Spoil 2 % of the samples (as if superseded and filled with nonsense) and mark them unmeasured: the
    estimate moves by a fraction of its standard error; unmarked, the same nonsense moves it by many."""
    data, start = record
    rng = np.random.default_rng(1)
    lost = np.zeros(data.t.size, bool)
    lost[rng.choice(np.arange(10, data.t.size - 10), size=data.t.size // 50, replace=False)] = True
    spoiled_state, spoiled_pressure = data.state.copy(), data.pressure.copy()
    spoiled_state[lost, 0] += 2e-6
    spoiled_pressure[lost] += 2e5
    clean = fit_film_displacements(data, start, valves=VALVES)
    marked = fit_film_displacements(replace(data, state=spoiled_state, pressure=spoiled_pressure, measured=~lost),
                                    start, valves=VALVES)
    assert equation_rows(replace(data, measured=~lost), BearingParameters()).size < 0.95 * (data.t.size - 2)
    assert np.all(np.abs(marked.theta - clean.theta) < 1.0 * clean.std)
    unmarked = fit_film_displacements(replace(data, state=spoiled_state, pressure=spoiled_pressure), start,
                                      valves=VALVES)
    assert np.max(np.abs(unmarked.theta - clean.theta) / clean.std) > 3.0


def test_a_clipped_recess_takes_its_equations_out():
    n = 100
    pressure = np.full((n, 4), 1.5e6)
    pressure[40, 2] = BearingParameters().supply_pressure
    data = _bare(pressure)
    rows = equation_rows(data, BearingParameters())
    assert set(range(39, 42)).isdisjoint(rows) and 38 in rows and 42 in rows


def test_a_record_the_excitation_does_not_move_is_refused(record):
    data, start = record
    still = replace(data, excitation=np.zeros_like(data.excitation))
    with pytest.raises(IdentificationError, match="does not vary along x"):
        fit_film_displacements(still, start, valves=VALVES)
    with pytest.raises(IdentificationError, match="4 valve models"):
        fit_film_displacements(data, start, valves=VALVES[:3])


def _bare(pressure: np.ndarray):
    from hb_sysid.film_fit import FilmData
    n = pressure.shape[0]
    return FilmData(np.arange(n) * 1e-3, np.zeros((n, 4)), pressure, np.zeros((n, 2)), None)
