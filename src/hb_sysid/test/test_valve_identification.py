"""The valve identification a rig engineer can trust: delay, initial conditions, honest errors, validation.

Data from the plant's own simulator (``valve_run_in_process``), with a transport delay
between the commanded voltage and the valve where a test says so, and white pressure
noise; bags are real MCAP bags written by ``BagWriter`` and read back by the command.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hb_analysis.reference import valve_run_in_process
from hb_model.valve import PAPER_DENOMINATOR, PAPER_NUMERATOR_BAR_PER_V
from hb_sysid.excitation import ChirpExcitation, PrbsExcitation, SineExcitation
from hb_sysid.srivc import srivc
from hb_sysid.valve_fit import fit_output_error
from hb_sysid.valve_report import Settings, ValveData, identify
from hb_sysid.valve_validation import residual_analysis

T = 1e-3
TRUE = np.array([*PAPER_NUMERATOR_BAR_PER_V, *PAPER_DENOMINATOR[1:]])


def _data(u, y):
    return ValveData(np.arange(u.size) * T, u, y)


@pytest.mark.slow
@pytest.mark.parametrize("delay", [1, 3])
def test_a_delayed_valve_is_identified_with_its_delay_and_coefficients(delay):
    u, y = valve_run_in_process(PrbsExcitation(3.0, 1.0, 0.002, 12), 10.0, pressure_noise=2000.0, seed=4,
                                input_delay=delay)
    fit = fit_output_error(u, y, T)
    assert fit.delay.samples == delay and fit.delay.confidence_set == (delay,), fit.delay
    assert fit.delay.statistic[delay - 1] > 100 and fit.delay.statistic[delay + 1] > 100
    assert np.all(np.abs(fit.theta - TRUE) / TRUE < 0.01), fit.theta
    assert np.all(np.abs(fit.theta - TRUE) < 4 * fit.theta_std)
    # zeros, poles, DC gain: each within 4 standard errors of Eq. 12's
    poles, p_std, _ = fit.poles_with_std()
    true_poles = np.sort(np.real(np.roots(PAPER_DENOMINATOR)))
    assert np.all(np.abs(np.sort(np.real(poles)) - true_poles) < 4 * p_std[np.argsort(np.real(poles))])
    zeros, z_std, _ = fit.zeros_with_std()
    assert abs(zeros[0].real + 5609.6 / 3300.9) < 4 * z_std[0]
    assert abs(fit.dc_gain_bar_per_v - 5609.6 / 1132.7) < 4 * fit.dc_gain_std
    # the same delay given gives the same model
    given = fit_output_error(u, y, T, delay=delay)
    assert given.delay.given and np.allclose(given.theta, fit.theta, rtol=1e-5)


def test_srivc_alone_recovers_noise_free_data_exactly_with_a_delay():
    u, y = valve_run_in_process(PrbsExcitation(3.0, 1.0, 0.002, 10), 3.0, input_delay=2)
    num, den = srivc(u, y, T, 2, 1, delay=2)
    assert np.allclose([*num, *den[1:]], TRUE, rtol=1e-5), (num, den)


@pytest.mark.slow
def test_standard_errors_match_the_spread_over_noise_seeds_within_30_percent():
    """30 noise seeds, 2 s each: the empirical spread of every coefficient against its mean reported error."""
    estimates, errors = [], []
    for seed in range(30):
        u, y = valve_run_in_process(PrbsExcitation(3.0, 1.0, 0.002, 10), 2.0, pressure_noise=2000.0, seed=seed,
                                    input_delay=1)
        fit = fit_output_error(u, y, T, delay=1)
        estimates.append(fit.theta)
        errors.append(fit.theta_std)
    ratio = np.std(estimates, axis=0, ddof=1) / np.mean(errors, axis=0)
    assert np.all(np.abs(ratio - 1.0) < 0.3), ratio
    assert np.all(np.abs(np.mean(estimates, axis=0) - TRUE) < 3 * np.mean(errors, axis=0) / np.sqrt(30) + 1e-9)


@pytest.mark.slow
def test_a_delay_left_out_is_caught_not_written():
    """The issue's case: one sample of delay fitted as none. The model is not accepted, and says why."""
    u, y = valve_run_in_process(PrbsExcitation(3.0, 1.0, 0.002, 12), 10.0, pressure_noise=2000.0, seed=2,
                                input_delay=1)
    wrong = identify(_data(u, y), Settings(delay=0))
    assert not wrong.accepted
    # a fast pole pushed far above the band stands in for the missing delay
    assert any("outside the excited band" in r for r in wrong.reasons), wrong.reasons
    right = identify(_data(u, y))
    assert right.accepted and right.fit.delay.samples == 1, right.reasons
    assert right.validation_fit > 99.0 and right.fit.loss_bar2 < wrong.fit.loss_bar2


@pytest.mark.slow
def test_the_papers_sine_is_not_accepted_its_fast_pole_far_outside_the_excited_band():
    u, y = valve_run_in_process(SineExcitation(3.0, 1.0, 0.25), 20.0, pressure_noise=2000.0, seed=1, input_delay=1)
    ident = identify(_data(u, y))
    assert ident.validation_fit > 99.0          # it fits...
    assert not ident.accepted                   # ...but the data cannot tell the fast pole nor the delay
    assert any("outside the excited band" in r for r in ident.reasons), ident.reasons
    assert any("delay" in r and "not determined" in r for r in ident.reasons), ident.reasons
    given = identify(_data(u, y), Settings(delay=1))
    assert any("not determined by the data" in r for r in given.reasons + ident.reasons)


@pytest.mark.slow
def test_residuals_of_the_right_model_are_white_those_of_a_too_small_one_are_not():
    u, y = valve_run_in_process(PrbsExcitation(3.0, 1.0, 0.002, 12), 10.0, pressure_noise=2000.0, seed=5,
                                input_delay=1)
    right = identify(_data(u, y))
    assert right.residuals.auto_outside <= 2 and right.residuals.cross_outside <= 3, right.residuals.as_dict()
    small = identify(_data(u, y), Settings(n_poles=1, n_zeros=0))
    assert small.residuals.cross_outside > 5 and small.residuals.auto_outside > 5
    assert not small.accepted
    # the bounds: white noise against an independent input stays inside them nearly everywhere
    rng = np.random.default_rng(0)
    r = residual_analysis(rng.standard_normal(20000), rng.standard_normal(20000))
    assert r.auto_outside <= 2 and r.cross_outside <= 3
    assert r.auto_bound == pytest.approx(2.5758 / np.sqrt(20000), rel=1e-3)


@pytest.mark.slow
def test_order_table_prefers_eq12s_structure():
    u, y = valve_run_in_process(PrbsExcitation(3.0, 1.0, 0.002, 12), 6.0, pressure_noise=2000.0, seed=6,
                                input_delay=1)
    ident = identify(_data(u, y), Settings(order_table=True))
    rows = {(r.n_poles, r.n_zeros): r for r in ident.orders}
    assert set(rows) == {(1, 0), (2, 0), (2, 1), (3, 0), (3, 1), (3, 2)}
    assert rows[(2, 1)].fit_validation > 99.0 and rows[(2, 1)].delay == 1
    assert rows[(1, 0)].fit_validation < 90.0 and rows[(2, 0)].fit_validation < 90.0
    assert rows[(2, 1)].aic < min(rows[k].aic for k in ((1, 0), (2, 0), (3, 0)))
    # more poles and zeros add nothing the data can tell: an over-fitted coefficient is undetermined
    assert rows[(3, 2)].max_relative_std > rows[(2, 1)].max_relative_std


@pytest.mark.slow
def test_a_chirp_of_two_sweeps_estimates_on_one_and_validates_on_the_other():
    u, y = valve_run_in_process(ChirpExcitation(3.0, 1.0, 0.05, 200.0, 8.0), 16.0, pressure_noise=2000.0,
                                seed=3, input_delay=2)
    ident = identify(_data(u, y), Settings(validation_fraction=0.5))
    assert ident.accepted, ident.reasons
    assert ident.fit.delay.samples == 2
    assert np.all(np.abs(ident.fit.theta - TRUE) / TRUE < 0.02)


def _write_bag(path, u, y):
    from hb_bag.bag import BagWriter
    from hb_common import messages
    from rclpy.serialization import serialize_message
    with BagWriter(path, [("/valve/voltage_command", "hb_msgs/msg/ValveVoltage"),
                          ("/bearing/recess_pressure", "hb_msgs/msg/RecessPressure")]) as w:
        for k in range(u.size):
            stamp = k * 1_000_000
            w.write("/bearing/recess_pressure", stamp,
                    serialize_message(messages.pressure_msg(stamp, np.full(4, y[k] * 1e5))))
            w.write("/valve/voltage_command", stamp, serialize_message(messages.voltage_msg(stamp, np.full(4, u[k]))))


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "hb_sysid.identify_valve_cli", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_identify_valve_command_writes_the_yaml_only_for_an_accepted_model(tmp_path):
    u, y = valve_run_in_process(PrbsExcitation(3.0, 1.0, 0.002, 12), 6.0, pressure_noise=2000.0, seed=8,
                                input_delay=1)
    _write_bag(tmp_path / "bag", u, y)
    ok = _cli(tmp_path / "bag", "--out", tmp_path / "ok")
    assert ok.returncode == 0, ok.stderr
    assert "delay: 1 samples" in ok.stdout and "zeros (rad/s)" in ok.stdout and "DC gain" in ok.stdout
    assert (tmp_path / "ok" / "identified_valve.yaml").is_file()
    for png in ("figure11.png", "bode.png", "residuals.png"):
        assert (tmp_path / "ok" / png).stat().st_size > 10_000
    metrics = json.loads((tmp_path / "ok" / "identification.json").read_text())
    assert metrics["accepted"] and metrics["fit"]["delay"]["samples"] == 1
    assert "relative_error_vs_eq12" not in metrics and "eq12_reference" not in metrics
    assert metrics["validation"]["fit_percent"] > 99.0
    assert metrics["residual_analysis"]["autocorrelation_bound"] > 0

    bad = _cli(tmp_path / "bag", "--out", tmp_path / "bad", "--delay", "0")
    assert bad.returncode == 3, bad.stderr
    assert "NOT accepted" in bad.stderr and "outside the excited band" in bad.stderr
    assert not (tmp_path / "bad" / "identified_valve.yaml").exists()
    assert not json.loads((tmp_path / "bad" / "identification.json").read_text())["accepted"]

    forced = _cli(tmp_path / "bag", "--out", tmp_path / "forced", "--delay", "0", "--accept", "--eq12")
    assert forced.returncode == 0 and (tmp_path / "forced" / "identified_valve.yaml").is_file()
    assert "relative_error_vs_eq12" in json.loads((tmp_path / "forced" / "identification.json").read_text())


@pytest.mark.slow
def test_figure11s_zoom_window_shows_about_40_transitions_of_any_signal():
    from hb_sysid.valve_report import zoom_window
    for ex, seconds in ((PrbsExcitation(3.0, 1.0, 0.002, 12), 20.0), (SineExcitation(3.0, 1.0, 0.25), 20.0)):
        u = np.array([ex.at(k * T) for k in range(round(seconds / T))])
        data = _data(u, u)
        begin, end = zoom_window(data)
        crossings = np.count_nonzero(np.diff(np.sign(u[begin:end] - u.mean())))
        assert end - begin == u.size or 30 <= crossings <= 50, (end - begin, crossings)
    prbs = np.array([PrbsExcitation(3.0, 1.0, 0.002, 12).at(k * T) for k in range(20000)])
    assert zoom_window(_data(prbs, prbs))[1] < 500          # 60 s of PRBS zoomed to a fraction of a second


def _calibrated_valve_run(gain: float, poles: tuple[float, float], seconds: float = 8.0):
    """A valve off the model (``perturbed_valve``), calibrated as a rig's: its safe voltage holds the bias
    pressure. PRBS of 0.3 V about the safe voltage; (safe voltage, bias (bar), ValveData)."""
    from hb_plant.simulator import BearingSimulator, SensorNoise
    from hb_model.units import PA_PER_BAR
    from hb_model.valve import ValveModel, perturbed_valve
    bias = 1.5e6
    real = perturbed_valve(ValveModel(), gain, poles)
    sim = BearingSimulator(T, bias, valves=[real] * 4, noise=SensorNoise(pressure=2000.0, seed=3))
    safe = ValveModel().voltage_for_pressure(bias)
    prbs = PrbsExcitation(safe, 0.3, 0.005, 12)
    n = round(seconds / T)
    u, y = np.empty(n), np.empty(n)
    for k in range(n):
        m = sim.measure()
        u[k], y[k] = prbs.at(m.time), m.pressure[0] / PA_PER_BAR
        sim.step(np.full(4, u[k]))
    return safe, bias / PA_PER_BAR, _data(u, y)


@pytest.mark.slow
def test_a_calibrated_valve_s_gain_is_found_about_its_operating_point_not_from_the_absolute_samples():
    """The rig's valves are calibrated so the safe voltage holds the bias pressure: the absolute samples then
    tie the DC gain to p_bias / v_safe (the model's), whatever the valve's; the deviations do not."""
    from hb_model.valve import ValveModel
    safe, bias, data = _calibrated_valve_run(0.8, (1.2, 0.8))
    model_gain = ValveModel().dc_gain / 1e5
    tied = identify(data, Settings(max_delay=3)).fit
    about = identify(data.about(safe, bias), Settings(max_delay=3)).fit
    assert abs(tied.dc_gain_bar_per_v / model_gain - 1.0) < 0.02        # the model's, not the valve's
    assert abs(about.dc_gain_bar_per_v - 0.8 * model_gain) < 4 * about.dc_gain_std + 1e-3 * model_gain


@pytest.mark.slow
def test_filled_in_outputs_count_in_no_loss_so_the_fit_stays_on_the_valve():
    """3 % of the pressures missing in bursts (a late host), filled by interpolation: fitted with them as data
    the fast pole moves; marked as not measured the fit finds the valve within its standard errors."""
    from hb_model.valve import ValveModel
    safe, bias, data = _calibrated_valve_run(0.8, (1.2, 0.8))
    rng = np.random.default_rng(5)
    measured = np.ones(data.t.size, bool)
    for start in rng.choice(np.arange(100, data.t.size - 10), 40, replace=False):
        measured[start:start + 6] = False
    index = np.flatnonzero(measured)
    y = np.interp(np.arange(data.t.size), index, data.y[index])
    model = ValveModel()
    fast_true = 1.2 * np.sort(np.roots(model.denominator).real)[0]
    fits = {}
    for name, mask in (("masked", measured), ("as data", None)):
        fit = fit_output_error(data.u - safe, y - bias, T, max_delay=3, measured=mask)
        poles, std, _ = fit.poles_with_std()
        fits[name] = (np.sort(poles.real)[0], std[np.argsort(poles.real)][0], fit)
    pole, std, fit = fits["masked"]
    assert abs(pole - fast_true) < 3 * std, (pole, fast_true, std)
    assert abs(fit.dc_gain_bar_per_v - 0.8 * model.dc_gain / 1e5) < 3 * fit.dc_gain_std
    assert abs(fits["as data"][0] - fast_true) > 3 * fits["as data"][1]
