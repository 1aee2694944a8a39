"""The film K, C from a closed-loop record: the in-process rig loop (the nodes' cores), PRBS load, sensor noise."""

from __future__ import annotations

import numpy as np
import pytest
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import step_load_files
from hb_model.bearing import BearingParameters, FilmCoefficients, bearing_model
from hb_sysid.film_fit import FilmData, fit_film, settled_rows
from hb_sysid.film_report import identify_film, loop_film_data
from hb_sysid.valve_fit import IdentificationError

# not symmetric (K_xy != K_yx), damping symmetric positive definite, one unstable open-loop pole (+1.5 rad/s);
# the paper's design still holds it (its principal axes are the paper's 45 degrees)
TRUE = FilmCoefficients.of([77.499e6, 77.601e6, 77.401e6, 77.499e6], [525.4e3, 524.6e3, 524.6e3, 525.4e3])
NOISE = {"noise_displacement_std": 5e-9, "noise_velocity_std": 1e-6, "noise_pressure_std": 500.0}


def _record(seconds: float, seed: int = 2, **overrides) -> FilmData:
    plant = {"load_profile": "prbs", "load_magnitude": 200.0, "load_frequency": 200.0, "load_start": 0.0,
             "load_duration": 1e6, "noise_seed": seed, **NOISE, **TRUE.as_lists(), **overrides}
    return loop_film_data(run_in_process(step_load_files(), round(seconds * 1000), **plant))


def test_the_true_film_has_an_unstable_pole_and_differs_from_the_default():
    poles = bearing_model(BearingParameters(film=TRUE)).open_loop_poles
    assert np.sum(poles.real > 0) == 1
    assert TRUE.K_xy != TRUE.K_yx and BearingParameters().film != TRUE
    assert np.all(np.linalg.eigvalsh((TRUE.damping + TRUE.damping.T) / 2) > 0)


@pytest.mark.slow
def test_closed_loop_record_with_noise_gives_every_coefficient_within_2_percent():
    data = _record(10.0)
    ident = identify_film(data)
    truth = np.concatenate([TRUE.stiffness.ravel(), TRUE.damping.ravel()])
    err = ident.fit.theta - truth
    assert np.all(np.abs(err / truth) < 0.02), err / truth
    assert np.all(np.abs(err) < 4 * ident.fit.std), err / ident.fit.std
    assert np.all(ident.fit.std / truth < 0.01)
    assert min(ident.validation_fit) > 80.0
    # the stiff poles are where the truth has them; the soft axis is reported with its (large) uncertainty
    poles, p_re, _ = ident.fit.open_loop_poles()
    true_poles = bearing_model(BearingParameters(film=TRUE)).open_loop_poles
    for k in (0, 1):
        assert abs(poles[k].real - true_poles[k].real) < 4 * p_re[k] + 1e-9
    soft = ident.fit.soft_axis()
    assert abs(soft["stiffness_N_per_m"] - (-2000.0)) < 4 * soft["stiffness_std"]
    assert abs(soft["damping_N_s_per_m"] - 800.0) < 4 * soft["damping_std"]


def test_noise_free_the_soft_axis_and_every_pole_come_out_exactly():
    data = _record(4.0, noise_displacement_std=0.0, noise_velocity_std=0.0, noise_pressure_std=0.0)
    fit = fit_film(data)
    truth = np.concatenate([TRUE.stiffness.ravel(), TRUE.damping.ravel()])
    assert fit.command_delay == 1                       # the rig's: each voltage acts from the next sample
    assert np.all(np.abs(fit.theta - truth) / truth < 1e-3)
    poles, _, _ = fit.open_loop_poles()
    true_poles = bearing_model(BearingParameters(film=TRUE)).open_loop_poles
    assert np.allclose(poles, true_poles, rtol=5e-3, atol=0.02), (poles, true_poles)


@pytest.mark.parametrize("delay", [0, 2])
def test_the_command_delay_is_estimated_and_a_wrong_one_biases_the_fit(delay):
    """The plant's command delay (1 on the rig) decides how the recorded voltages bend the pressures."""
    data = _record(4.0, command_delay=delay)
    fit = fit_film(data)
    assert fit.command_delay == delay
    errors = dict(fit.command_delay_search)
    assert sorted(errors) == [0, 1, 2, 3] and all(errors[d] > 1.5 * errors[delay] for d in errors if d != delay)
    truth = np.concatenate([TRUE.stiffness.ravel(), TRUE.damping.ravel()])
    assert np.all(np.abs(fit.theta - truth) < 4 * fit.std), (fit.theta - truth) / fit.std
    wrong = fit_film(data, command_delay=1)
    assert not wrong.command_delay_search and wrong.command_delay == 1
    assert np.max(np.abs(wrong.theta - truth) / wrong.std) > 4.0


@pytest.mark.slow
def test_dropping_the_intervals_after_load_changes_biases_the_fit_under_load_feedforward():
    """Why the quintic rule: the default controller's load feedforward cancels the load one sample after
    it acts, so the intervals right after a load change carry the information about K against C;
    dropping them (what a cubic rule, which cannot follow the fast transient, needs) leaves a fit far off."""
    data = _record(4.0, noise_displacement_std=0.0, noise_velocity_std=0.0, noise_pressure_std=0.0)
    truth = np.concatenate([TRUE.stiffness.ravel(), TRUE.damping.ravel()])
    kept = fit_film(data)
    dropped = fit_film(data, settle=3)
    assert np.max(np.abs(dropped.theta - truth) / truth) > 5 * np.max(np.abs(kept.theta - truth) / truth)


@pytest.mark.slow
def test_least_squares_without_instruments_would_be_biased_by_the_closed_loop_noise():
    """The reason for instrumental variables: ordinary least squares on the same equation is far off."""
    data = _record(6.0, noise_displacement_std=2e-8)
    truth = np.concatenate([TRUE.stiffness.ravel(), TRUE.damping.ravel()])
    iv = fit_film(data)
    from hb_sysid.film_fit import regression
    reg = regression(data, command_delay=iv.command_delay, film=iv.film)     # the same rows, the same rule
    phi = np.column_stack([reg.regressors, np.ones(reg.target.shape[0])])
    ols = -np.linalg.lstsq(phi, reg.target[:, 0], rcond=None)[0][[0, 1, 2, 3]]
    ols_err = np.abs(ols - truth[[0, 1, 4, 5]]) / truth[[0, 1, 4, 5]]
    iv_err = np.abs(iv.theta[[0, 1, 4, 5]] - truth[[0, 1, 4, 5]]) / truth[[0, 1, 4, 5]]
    assert np.max(ols_err) > 0.05 and np.max(iv_err) < 0.03, (ols_err, iv_err)


def test_a_record_without_load_variation_is_refused():
    data = _record(1.0, load_profile="none")
    with pytest.raises(IdentificationError, match="does not vary along x"):
        fit_film(data)
    changed = np.zeros((10, 2))
    changed[4:] = 1.0
    assert settled_rows(changed, 3).tolist() == [True] * 4 + [False] * 3 + [True] * 3
