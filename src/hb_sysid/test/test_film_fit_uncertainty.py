"""The film fit's stated uncertainty: right over seeds, and an undetermined soft axis said so (cores, no DDS).

Closed-loop records of the in-process rig loop (the nodes' cores, the default controller, one
sample of command delay) on a film with the paper's poles turned by 10 degrees, excited by the
PRBS load or by a known push-pull signal added to the valve commands.
"""

from __future__ import annotations

import numpy as np
import pytest
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import step_load_files
from hb_core.param_spec import defaults
from hb_model.bearing import BearingParameters, bearing_model
from hb_model.uncertainty import NOMINAL_FILM_ANGLE, film
from hb_sysid.excitation import ValveForceExcitation
from hb_sysid.film_fit import _long_run_covariance, fit_film, instrument_signal
from hb_sysid.film_fit_result import UNDETERMINED
from hb_valve_driver.command_excitation import excitation_from_parameters
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS
from hb_sysid.film_report import RUN_NOISE, loop_film_data
from hb_sysid.valve_fit import IdentificationError

TRUE = film(NOMINAL_FILM_ANGLE + np.radians(10.0))
QUIET = {"noise_displacement_std": 0.0, "noise_velocity_std": 0.0, "noise_pressure_std": 0.0}
LOAD = {"load_profile": "prbs", "load_magnitude": 200.0, "load_frequency": 200.0, "load_start": 0.0,
        "load_duration": 1e6}


def _truth() -> np.ndarray:
    return np.concatenate([TRUE.stiffness.ravel(), TRUE.damping.ravel()])


def _soft_truth() -> float:
    _vals, vecs = np.linalg.eigh((TRUE.stiffness + TRUE.stiffness.T) / 2.0)
    return float(vecs[:, 0] @ TRUE.stiffness @ vecs[:, 0])


def _load_record(seconds: float, noise: dict[str, float], seed: int = 0):
    rec = run_in_process(step_load_files(), round(seconds * 1000), **LOAD, **noise, noise_seed=seed,
                         **TRUE.as_lists())
    return loop_film_data(rec)


def _valve_record(seconds: float, noise: dict[str, float], seed: int = 0, amplitude: float = 0.25):
    excitation = ValveForceExcitation(amplitude=amplitude)
    rec = run_in_process(step_load_files(), round(seconds * 1000), load_profile="none", **noise, noise_seed=seed,
                         voltage_excitation=excitation.at, **TRUE.as_lists())
    return loop_film_data(rec, np.array([excitation.at(t) for t in rec.time]))


@pytest.mark.slow
@pytest.mark.parametrize("instrument, tolerance, soft_tolerance",
                         [("load", 5e-4, 20.0), ("valve_excitation", 1e-4, 2.0)])
def test_noise_free_closed_loop_record_gives_k_and_c_tightly_with_either_instrument(instrument, tolerance,
                                                                                    soft_tolerance):
    """Without noise only the model error is left: the pressure's bend inside a sample moves the shaft,
    which the quadrature correction leaves out (N/m on the soft axis, where noise leaves hundreds)."""
    data = _load_record(4.0, QUIET) if instrument == "load" else _valve_record(4.0, QUIET)
    fit = fit_film(data)
    assert fit.instrument == instrument and fit.command_delay == 1
    rel = np.abs(fit.theta - _truth()) / np.abs(_truth())
    assert np.all(rel[[0, 3, 4, 7]] < tolerance), rel          # the direct terms; the cross terms below absolutely
    assert np.all(np.abs(fit.theta - _truth()) < tolerance * np.abs(_truth()).max()), fit.theta - _truth()
    soft = fit.soft_axis()
    assert abs(soft["stiffness_N_per_m"] - _soft_truth()) < min(soft_tolerance, soft["stiffness_std"])
    if instrument == "valve_excitation":                # the valve excitation moves the soft axis enough
        assert fit.unstable_pole().verdict == "unstable"
    assert fit.slow_poles().holds(bearing_model(BearingParameters(film=TRUE)).open_loop_poles) == (True, True)


@pytest.mark.slow
def test_over_seeds_the_soft_axis_error_stays_within_its_stated_standard_error():
    z, se = [], []
    for seed in (11, 12, 13, 14):
        fit = fit_film(_valve_record(8.0, RUN_NOISE, seed), command_delay=1)
        soft = fit.soft_axis()
        z.append((soft["stiffness_N_per_m"] - _soft_truth()) / soft["stiffness_std"])
        se.append(soft["stiffness_std"])
    z = np.array(z)
    # unbiased with a right standard error: each |z| < 3 and the mean of four within 1.5 (3 of its 0.5)
    assert np.all(np.abs(z) < 3.0) and abs(z.mean()) < 1.5, z
    assert 200.0 < np.mean(se) < 1500.0                      # the soft axis is determined to hundreds of N/m


@pytest.mark.slow
def test_an_under_excited_record_is_reported_as_not_determined_with_the_record_that_would_be():
    fit = fit_film(_load_record(10.0, RUN_NOISE, seed=3), command_delay=1)
    u = fit.unstable_pole()
    assert u.verdict == UNDETERMINED and abs(u.z) < 2.0
    assert u.stiffness_std > 1000.0                          # a soft stiffness of -189 N/m is far below it
    n = u.needed
    assert n is not None and n.standard_error == pytest.approx(189.0 / 2)
    assert n.duration_factor == pytest.approx((u.stiffness_std / n.standard_error) ** 2)
    assert n.amplitude_factor == pytest.approx(u.stiffness_std / n.standard_error)
    assert n.duration_s == pytest.approx(n.duration_factor * fit.duration_s)
    slow = fit.slow_poles()
    assert slow.lower_real_interval[0] < -2.1 and slow.upper_real_interval[1] > 0.3    # wide, and honest


@pytest.mark.slow
def test_the_standard_error_scales_as_the_advice_says_with_duration_and_amplitude():
    """What ``ExcitationNeeded`` promises: the soft-axis error goes as 1/sqrt(duration) and 1/amplitude."""
    def soft_std(seconds: float, amplitude: float) -> float:
        fit = fit_film(_valve_record(seconds, RUN_NOISE, seed=5, amplitude=amplitude), command_delay=1)
        return fit.unstable_pole().stiffness_std
    base = soft_std(4.0, 0.125)
    assert soft_std(16.0, 0.125) / base == pytest.approx(0.5, rel=0.15)
    assert soft_std(4.0, 0.25) / base == pytest.approx(0.5, rel=0.15)


def test_the_valve_instrument_needs_the_excitation_and_a_push_pull_on_both_axes():
    data = _load_record(1.0, RUN_NOISE)
    with pytest.raises(IdentificationError, match="carries no valve excitation"):
        fit_film(data, instrument="valve_excitation")
    with pytest.raises(IdentificationError, match="instrument must be one of"):
        fit_film(data, instrument="voltage")
    common = np.ones((data.t.size, 4)) * np.arange(data.t.size)[:, None] % 2       # the same on all four valves
    same = type(data)(data.t, data.state, data.pressure, data.load, data.voltage, common)
    assert np.all(instrument_signal(same, "valve_excitation") == 0.0)
    with pytest.raises(IdentificationError, match="does not push and pull along x"):
        fit_film(same)


def test_the_in_process_valve_excitation_is_the_signal_the_valve_driver_adds():
    """What the bench and these tests excite with is, sample for sample, what the rig's valve driver adds
    when given ``driver_parameters``: one signal, two callers."""
    excitation = ValveForceExcitation(amplitude=0.3, bit_period=0.02, start=0.5)
    driver = excitation_from_parameters(defaults(VALVE_DRIVER_PARAMETERS, **excitation.driver_parameters(30.0)))
    t = np.arange(0.0, 20.0, 1e-3)
    assert np.array_equal(excitation.series(t), driver.series(t))
    assert np.array_equal(np.array([excitation.at(x) for x in t[::37]]), driver.series(t[::37]))


@pytest.mark.parametrize("collinearity", [0.0, 1e-10])
def test_a_record_that_leaves_regressors_collinear_gets_a_covariance_that_says_so(collinearity):
    """Regression: on one commissioning record inv() of the near-singular normal matrix gave variances of
    -1e12. The sandwich is now a covariance by construction, and the direction the record leaves open has
    a variance that says it is not determined."""
    rng = np.random.default_rng(0)
    phi = rng.standard_normal((4000, 5))
    phi[:, 1] = phi[:, 0] + collinearity * rng.standard_normal(4000)
    phi /= np.linalg.norm(phi, axis=0)
    cov = _long_run_covariance(phi, [rng.standard_normal(4000), rng.standard_normal(4000)])
    assert np.array_equal(cov, cov.T)
    assert np.linalg.eigvalsh(cov).min() >= -1e-9 * np.abs(cov).max()
    assert np.diag(cov)[[0, 1]].min() > 1e5 and np.diag(cov)[[2, 3, 4]].max() < 2.0     # open vs determined
