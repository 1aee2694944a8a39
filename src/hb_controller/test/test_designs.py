"""Designs beyond the paper: LQR, the bearing + valve model, the Kalman filter, refusals."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hb_core.param_spec import defaults
from hb_controller.config import CONTROLLER_PARAMETERS, controller_from_parameters, design_from_parameters
from hb_controller.design import EARLIER_LQR, DesignSpec, LqrWeights, design
from hb_controller.design_models import design_model, uncontrollable_modes, unobservable_modes
from hb_controller.design_tool import main as design_tool
from hb_model.bearing import bearing_model
from hb_model.errors import ParameterError
from hb_model.load_profiles import RotatingLoad
from hb_model.valve import ValveModel
from hb_plant.simulator import BearingSimulator, SensorNoise
from hb_valve_driver.inverse_valve import InverseValveBank

T, PS, P0 = 1e-3, 3.0e6, 1.5e6


def params(**overrides):
    return defaults(CONTROLLER_PARAMETERS, **overrides)


@pytest.mark.parametrize("method, model, source, film, delay", [
    (m, d, s, f, k) for m, d, s, f, k in itertools.product(("pole_placement", "lqr"), ("bearing", "bearing_valves"),
                                                           ("measured", "estimated"), ("paper", "isotropic_soft"),
                                                           (0, 1, 2))
    if not (m == "pole_placement" and d == "bearing_valves")])
def test_every_design_stabilises_the_sampled_loop(method, model, source, film, delay):
    """Every method on every model and film, with the command delay in the model (two states per sample)."""
    d = design_from_parameters(params(design_method=method, design_model=model, state_source=source,
                                      design_film=film, design_delay=delay))
    n = (4 if model == "bearing" else 8) + 2 * delay
    assert d.gains.K_x.shape == (2, n) and d.gains.model.delay == delay
    assert np.max(np.abs(d.gains.closed_loop_poles)) < 1.0
    assert len(d.gains.closed_loop_poles) == n + 2
    if source == "estimated":
        assert np.max(np.abs(d.estimator_poles)) < 1.0 and len(d.estimator_poles) == n


@pytest.mark.slow
def test_pole_placement_on_the_valve_model_places_spread_poles_and_refuses_the_papers_cluster():
    spread = params(design_method="pole_placement", design_model="bearing_valves", design_delay=0,
                    poles=[-50.0, -60.0, -70.0, -80.0],
                    valve_poles=[-300.0, -310.0, -200.0, -210.0], integral_poles=[-30.0, -31.0])
    got = design_from_parameters(spread).gains.closed_loop_poles_continuous
    want = np.sort([-50.0, -60.0, -70.0, -80.0, -300.0, -310.0, -200.0, -210.0, -30.0, -31.0])
    assert np.allclose(np.sort(got.real), want, rtol=1e-3) and np.abs(got.imag).max() < 1e-6
    with pytest.raises(ParameterError, match="accurately on the 'bearing_valves' model"):
        design_from_parameters(params(design_method="pole_placement", design_model="bearing_valves"))


def test_both_models_are_controllable_and_observable_and_a_cancelled_valve_is_not():
    for name in ("bearing", "bearing_valves"):
        m = design_model(name, bearing_model(), ValveModel(), T)
        assert uncontrollable_modes(m.Phi, m.Gamma_u) == [] and unobservable_modes(m.Phi, m.C) == []
    # a valve whose zero cancels its pole: that valve mode cannot be moved by dp
    cancelled = ValveModel(numerator_bar_per_v=(3300.9, 3300.9 * 2.0), denominator=(1.0, 3.0, 2.0))
    m = design_model("bearing_valves", bearing_model(), cancelled, T)
    stuck = uncontrollable_modes(m.Phi, m.Gamma_u) + unobservable_modes(m.Phi, m.C)
    assert stuck and all(abs(z - np.exp(-2.0 * T)) < 1e-9 for z in stuck)


@pytest.mark.parametrize("overrides, parameter, words", [
    ({"design_method": "pole_placement", "poles": [-84.0, -84.0, -84.0, -50.0]}, "poles", "repeated more than 2"),
    ({"design_method": "lqr", "lqr_pressure_weight": 0.0}, "lqr_pressure_weight", "positive definite"),
    ({"state_source": "estimated", "estimator_displacement_noise": 0.0}, "estimator_displacement_noise",
     "positive definite"),
    ({"design_method": "pole_placement", "design_model": "bearing_valves"}, "valve_poles", "accurately"),
    ({"design_delay": 9}, "design_delay", "[0, 5]"),
])
def test_invalid_design_requests_are_refused_naming_the_parameter(overrides, parameter, words):
    with pytest.raises(ParameterError, match=parameter) as err:
        design_from_parameters(params(**overrides))
    assert words in str(err.value)


def test_unstable_target_poles_are_refused_as_outside_the_unit_circle():
    with pytest.raises(ParameterError, match="outside the unit circle"):
        DesignSpec(poles=(-84.0, -84.001, -84.002, 3.0))
    with pytest.raises(ParameterError, match="lqr_velocity_weight"):
        DesignSpec(lqr=LqrWeights(velocity=-1.0))


def test_lqr_gain_changes_with_its_weights():
    m = design_model("bearing", bearing_model(), ValveModel(), T)
    soft = design(m, DesignSpec(method="lqr", lqr=LqrWeights(pressure=1e-8)))
    hard = design(m, DesignSpec(method="lqr", lqr=LqrWeights(pressure=1e-11)))
    assert np.linalg.norm(hard.K_x) > 3 * np.linalg.norm(soft.K_x)
    assert np.max(np.abs(hard.closed_loop_poles)) < np.max(np.abs(soft.closed_loop_poles))


def test_kalman_estimate_converges_on_noisy_displacements():
    """From a wrong start (filter at the centre, shaft 1.4 um off), under a rotating load and
    50 nm sensor noise, the estimate converges to well inside the noise, and its velocity is
    far better than a finite difference of the measured displacements.

    On the bearing + valve model with the static valve inverse, where the filter's model is
    the plant's. (On the bearing model the filter's model lacks the lag of the dynamic
    inverse's roll-off; at the LQR's gain that mismatch is of the order of the noise.)"""
    sigma = 5.0e-8
    sim = BearingSimulator(T, P0, load=RotatingLoad(magnitude=100.0, frequency=20.0),
                           noise=SensorNoise(displacement=sigma, seed=3), initial_displacement=(1e-6, -1e-6))
    law = controller_from_parameters(params(design_method="lqr", design_model="bearing_valves",
                                            state_source="estimated", estimator_displacement_noise=sigma,
                                            estimator_force_noise=1.0, design_film="paper", design_delay=0,
                                            **EARLIER_LQR))
    bank = InverseValveBank(ValveModel(), T, 2000.0, (0.0, 10.0), inverse_model="static")
    errors, true, measured = [], [], []
    for _ in range(1000):
        m = sim.measure()
        x = m.state.copy()
        x[[1, 3]] = np.nan                    # displacement-only sensors
        command = law.update(x, m.load)
        errors.append(law.x_hat[:4] - sim.state)
        true.append(sim.state)
        measured.append(m.state[[0, 2]])
        sim.step(bank.update(command.pressure)[0])
    e, true = np.array(errors), np.array(true)
    assert np.all(np.isfinite(e))
    rms = [float(np.sqrt(np.mean(e[i:i + 100][:, [0, 2]] ** 2))) for i in range(0, 1000, 100)]
    assert rms[0] > 3 * rms[-1] and max(rms[1:]) < 0.6 * sigma
    v_err = np.sqrt(np.mean(e[300:, [1, 3]] ** 2))
    v_difference = np.diff(np.array(measured), axis=0) / T          # backward difference at k = 1..
    v_difference_err = np.sqrt(np.mean((v_difference[299:] - true[300:, [1, 3]]) ** 2))
    assert v_err < 0.2 * v_difference_err


def test_retune_to_the_same_gains_keeps_the_estimate_and_integrals():
    law = controller_from_parameters(params(state_source="estimated"))
    for _ in range(5):
        law.update(np.array([1e-7, np.nan, -1e-7, np.nan]), (100.0, 0.6))
    z, prior = law.z.copy(), law.estimator.x_prior.copy()
    d = design_from_parameters(params(state_source="estimated", design_method="lqr"))
    law.retune(d.gains, d.estimator_gain)
    assert np.array_equal(law.z, z) and np.array_equal(law.estimator.x_prior, prior)
    assert law.gains.method == "lqr"


def test_design_tool_prints_the_design_and_writes_the_node_yaml(tmp_path, capsys):
    import yaml
    out = tmp_path / "controller.yaml"
    assert design_tool(["--set", "design_method=lqr", "--set", "state_source=estimated", "--output", str(out)]) == 0
    text = capsys.readouterr().out
    for words in ("open-loop poles, continuous", "0.3", "controllable from dp (with integrators): yes",
                  "observable from the displacements:       yes", "closed-loop poles with the delay, discrete",
                  "command delay 1 sample(s) in the model",
                  "Kalman filter poles"):
        assert words in text
    values = yaml.safe_load(out.read_text())["sfc_controller"]["ros__parameters"]
    assert values["design_method"] == "lqr" and values["state_source"] == "estimated"
    assert design_from_parameters(params(**values)).gains.method == "lqr"
    assert design_tool(["--set", "design_method=pole_placement", "--set", "poles=[-84, -84, -84, -50]"]) == 2
    assert "repeated more than 2" in capsys.readouterr().err
