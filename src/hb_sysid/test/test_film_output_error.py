"""The output-error fit of the film and the valves (hb_sysid.film_output_error) on closed-loop records of the
nodes' cores in process: one sample of command delay, four valves off the model, sensor noise on both."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import step_load_files
from hb_core.param_files import node_parameters
from hb_model.bearing import BearingParameters
from hb_model.uncertainty import NOMINAL_FILM_ANGLE, film
from hb_model.valve import ValveModel, perturbed_valve
from hb_plant.config import PLANT_PARAMETERS
from hb_sysid.excitation import ValveForceExcitation
from hb_sysid.film_fit import acting_voltage, fit_film
from hb_sysid.film_output_error import _rms, _Segments, fit_film_output_error
from hb_sysid.film_report import loop_film_data
from hb_sysid.valve_fit import IdentificationError

pytestmark = pytest.mark.slow      # each fit takes 15 to 25 s: not in the fast set

TRUE = film(NOMINAL_FILM_ANGLE + np.radians(35.0), (1.1, 0.9), (1.1, 0.9))
GAINS, POLES = (1.1, 0.9, 0.95, 1.05), (0.85, 1.2, 1.1, 0.9, 0.95, 1.1, 1.15, 0.8)
NOISE = (5e-9, 2000.0)
BIAS = float(node_parameters(step_load_files(), "sim_plant", PLANT_PARAMETERS)["bias_pressure"])
"""Pa, the rig configuration's bias pressure"""
SEGMENT = 250
"""samples: 80 segments in the 20 s record, enough for the clustered covariance"""


def _truth() -> np.ndarray:
    return np.concatenate([TRUE.stiffness.ravel(), TRUE.damping.ravel()])


@pytest.fixture(scope="module")
def record():
    """20 s at the stage-4 signal (+-0.6 V, 200 bits/s); ``voltage`` is what the valves held over each interval
    (the run's command delay is one sample)."""
    data = _closed_loop_record(TRUE, 20000)
    start = fit_film(data, command_delay=1).film           # the integrated fit, with the true velocity: near
    return replace(data, voltage=acting_voltage(data.voltage, 1)), start


def _closed_loop_record(true, steps: int):
    """``steps`` samples of the loop on film ``true`` at the stage-4 signal, the valves GAINS and POLES."""
    excitation = ValveForceExcitation(amplitude=0.6, bit_period=0.005)
    rec = run_in_process(step_load_files(), steps, load_profile="none", noise_displacement_std=NOISE[0],
                         noise_velocity_std=0.0, noise_pressure_std=NOISE[1], noise_seed=5,
                         voltage_excitation=excitation.at, **true.as_lists(), valve_gain_scale=list(GAINS),
                         valve_pole_scale=list(POLES))
    return loop_film_data(rec, np.array([excitation.at(t) for t in rec.time]))


def _fit(record, voltage=None, certain=None):
    """From the integrated fit's film and the valves as stage 2 leaves them: each factor 1 to 2 % off."""
    data, start = record
    off = 1.0 + np.array([0.02, -0.015, 0.01, -0.02])
    valves = [perturbed_valve(ValveModel(), GAINS[k] * off[k], tuple(np.array(POLES[2 * k:2 * k + 2]) / off[k]))
              for k in range(4)]
    if voltage is not None:
        data = replace(data, voltage=voltage)
    if certain is None:         # every held voltage known but the first: before the record, not the one padded in
        certain = np.arange(data.t.size) > 0
    return fit_film_output_error(data, start, valves, noise=NOISE, bias_pressure=BIAS, segment=SEGMENT,
                                 certain=certain)


def _soft(stiffness: np.ndarray) -> tuple[float, np.ndarray]:
    _vals, vecs = np.linalg.eigh((stiffness + stiffness.T) / 2.0)
    return float(vecs[:, 0] @ stiffness @ vecs[:, 0]), vecs[:, 0]


def test_the_film_and_the_valves_come_within_their_standard_errors(record):
    """The eight coefficients, the soft axis, the unstable pole and the twelve valve factors; the residual is the
    sensors' noise."""
    fit = _fit(record)
    z = (fit.film.theta - _truth()) / fit.film.std
    assert np.all(np.abs(z) < 3.5), z
    truth, _axis = _soft(TRUE.stiffness)
    soft = fit.film.soft_axis()
    assert abs(soft["stiffness_N_per_m"] - truth) < 3.0 * soft["stiffness_std"], (soft, truth)
    assert soft["stiffness_std"] < 0.2 * abs(truth)      # the unstable pole's sign is no longer a guess
    assert fit.film.unstable_pole().verdict == "unstable"
    assert np.all(np.abs(fit.valve_gain_scale - GAINS) < 3.5 * fit.valve_gain_std), fit.valve_gain_scale
    assert np.all(np.abs(fit.valve_pole_scale - POLES) < 3.5 * fit.valve_pole_std), fit.valve_pole_scale
    assert np.all(np.abs(fit.residual_rms - 1.0) < 0.05), fit.residual_rms
    assert fit.segments_left_out == 0


def test_a_segment_whose_voltages_the_valves_did_not_hold_is_left_out(record):
    """The voltages of 300 samples replaced by others (what the host would report after a stale command): the
    pressures there do not follow, those segments are left out and the fit stays within its standard errors."""
    voltage = record[0].voltage.copy()
    voltage[6000:6300] = voltage[6000:6300][::-1]
    fit = _fit(record, voltage)
    assert fit.segments_left_out >= 1
    z = (fit.film.theta - _truth()) / fit.film.std
    assert np.all(np.abs(z) < 3.5), z
    assert np.all(np.abs(fit.residual_rms - 1.0) < 0.05), fit.residual_rms


def test_a_segment_the_film_does_not_explain_stays_in_and_shows_in_the_residual(record):
    """The joint fit leaves nothing out: a segment whose displacements something outside the model moved (a
    0.2 um kick on x over 200 samples; the pressures, and so the valves, untouched) stays in the fit and in its
    residual, where the trust criteria see it, instead of being dropped as a film that misses it would have it."""
    data, start = record
    state = data.state.copy()
    state[6000:6200, 0] += 2e-7
    fit = _fit((replace(data, state=state), start))
    assert fit.segments_left_out == 0
    assert fit.residual_rms[0] > 1.05, fit.residual_rms


def test_at_the_true_plant_the_residual_is_the_noise_however_long_the_unstable_mode_grew():
    """The model's output error at the true film and valves is the sensors' noise on segments 40 s into a record
    whose unstable mode grows by e^24 over it (a film with 0.3 of the damping): each segment's forced response
    is from its own start. From the record's start, the start state cancelling the grown mode left rounding of
    up to 4 noise units in the residual (``_Segments`` is the fit's residual, tested directly: a fit would take
    a minute here)."""
    true = film(NOMINAL_FILM_ANGLE + np.radians(35.0), (1.1, 0.9), (0.3, 0.3))
    data = _closed_loop_record(true, 45000)
    data = replace(data, voltage=acting_voltage(data.voltage, 1))
    certain = np.arange(data.t.size) >= data.t.size - 5000
    valves = [perturbed_valve(ValveModel(), GAINS[k], tuple(POLES[2 * k:2 * k + 2])) for k in range(4)]
    model = _Segments(data, certain, BearingParameters(), ValveModel().voltage_for_pressure(BIAS), BIAS, NOISE,
                      1000)
    theta = np.concatenate([true.stiffness.ravel(), true.damping.ravel()])
    assert np.abs(np.linalg.eigvals(model.system(theta, valves)[0])).max() ** data.t.size > 1e10
    rms = np.array([_rms(e) for e in model.errors(theta, valves, np.zeros(4), model.pieces)])
    assert len(model.pieces) == 5
    assert np.all(np.abs(rms - 1.0) < 0.1), rms


def test_samples_whose_held_voltage_is_not_known_are_in_no_segment(record):
    """A held voltage marked not known (NaN, or not ``certain``) cuts the segments there; too few left: refused."""
    n = record[0].t.size
    voltage = record[0].voltage.copy()
    voltage[::200] = np.nan                     # every 200th: 100 runs of 199 samples
    certain = np.ones(n, bool)
    certain[100::200] = False                   # and halfway between: 200 runs of 99
    fit = _fit(record, voltage, certain)
    assert fit.segments + fit.segments_left_out == 200
    assert fit.samples <= n - 200
    with pytest.raises(IdentificationError, match="too few"):
        _fit(record, certain=np.arange(n) < 2000)
