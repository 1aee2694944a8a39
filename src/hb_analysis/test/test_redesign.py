"""Stage 5 of commissioning (hb_analysis.redesign): the set around an identified plant, the candidates, the
choice, and the design it makes on films and valves that are not the defaults."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from hb_controller.config import CONTROLLER_PARAMETERS
from hb_core.param_files import node_parameters
from hb_model.errors import ParameterError
from hb_model.uncertainty import SOFT_MODE, film
from hb_plant.config import PLANT_PARAMETERS

from hb_analysis.batch_simulation import PlantBatch
from hb_analysis.redesign import (CLIP_SIGMA, DEFAULT, Candidate, CandidateFigures, IdentifiedPlant, best_on_truth,
                                  candidates, choose, evaluate, film_draws, predicted_step, redesign, set_around)
from hb_analysis.robustness import REQUIREMENT

GAINS = (0.85, 1.1, 0.95, 1.2)
POLES = (0.8, 1.2, 1.1, 0.9, 1.3, 0.7, 0.9, 1.1)
"""Four valves, each different, within the documented set (gain x0.7..1.3, poles x0.5..1.5)."""
FILMS = {"10deg": (10.0, (0.8, 1.2), (1.2, 0.8)), "80deg": (80.0, (1.2, 0.8), (0.8, 1.2)),
         "140deg": (140.0, (1.2, 1.2), (0.8, 0.8))}
"""(angle of the stiff axis (deg), stiffness factors, damping factors (stiff, soft)): not the default film."""
SOFT_SE = 40.0
"""N/m: a soft-axis stiffness standard error that determines the sign of the paper's -189 N/m."""


def theta_of(angle: float, stiffness: tuple[float, float], damping: tuple[float, float]) -> np.ndarray:
    f = film(angle, stiffness, damping)
    return np.array([f.K_xx, f.K_xy, f.K_yx, f.K_yy, f.C_xx, f.C_xy, f.C_yx, f.C_yy])


def fit_covariance(angle: float, stiffness: tuple[float, float], damping: tuple[float, float],
                   soft_se: float = SOFT_SE) -> np.ndarray:
    """A film fit's covariance as it comes out: errors of the principal stiffnesses and dampings (stiff
    0.1 % / 0.5 %, soft ``soft_se`` N/m / 10 %) and of the axes' angle (0.01 deg: an angle error e moves
    the soft stiffness by about e^2 k_stiff, 4.6 N/m here), mapped onto the eight coefficients (strongly
    correlated: the soft axis is a small difference of large coefficients), plus a small independent part
    (5 N/m, 0.5 N s/m)."""
    p0 = np.array([angle, *stiffness, *damping])
    se = np.array([np.radians(0.01), 1e-3 * stiffness[0], soft_se / abs(SOFT_MODE[0]), 5e-3 * damping[0],
                   0.1 * damping[1]])
    J = np.empty((8, 5))
    for i in range(5):
        h = np.zeros(5)
        h[i] = 1e-6
        up, down = p0 + h, p0 - h
        J[:, i] = (theta_of(up[0], tuple(up[1:3]), tuple(up[3:5]))
                   - theta_of(down[0], tuple(down[1:3]), tuple(down[3:5]))) / 2e-6
    return J @ np.diag(se ** 2) @ J.T + np.diag(np.r_[np.full(4, 5.0), np.full(4, 0.5)] ** 2)


def identified(name: str, soft_se: float = SOFT_SE) -> tuple[IdentifiedPlant, dict]:
    """(what commissioning identified, the true plant as sim plant parameters): the estimate is the truth
    plus one draw of its own error; valves with 2 % / 5 % standard errors; one sample of delay."""
    angle, k, c = FILMS[name]
    a = np.radians(angle)
    truth = theta_of(a, k, c)
    cov = fit_covariance(a, k, c, soft_se)
    error = np.linalg.cholesky(cov) @ np.random.default_rng(int(angle)).standard_normal(8)
    plant = IdentifiedPlant(truth + error, cov, GAINS, np.full(4, 0.02), POLES, np.full(8, 0.05), 1, 3.0e6)
    true_params = {"film_stiffness": list(truth[:4]), "film_damping": list(truth[4:]),
                   "valve_gain_scale": list(GAINS), "valve_pole_scale": list(POLES), "command_delay": 1,
                   "supply_pressure": 3.0e6}
    return plant, true_params


# -- the set -------------------------------------------------------------------------------
def test_the_set_starts_with_the_identified_plant_and_stays_inside_its_bounds():
    plant, _ = identified("80deg")
    members = set_around(replace(plant, delay=2), 200, 3)
    assert len(members) == 201
    assert members[0]["film_stiffness"] == list(plant.theta[:4]) and members[0]["command_delay"] == 2
    rest = members[1:]
    assert {m["command_delay"] for m in rest} == {1, 2}                 # 2 +- 1 within the documented 0..2
    supply = np.array([m["supply_pressure"] for m in rest])
    assert supply.min() >= 0.9 * 3.0e6 and supply.max() <= 1.1 * 3.0e6 and supply.std() > 0.1e6
    gains = np.array([m["valve_gain_scale"] for m in rest])
    assert np.all(np.abs(gains - GAINS) <= CLIP_SIGMA * 0.02 + 1e-12) and np.all(gains.std(axis=0) > 0.01)
    assert set_around(plant, 5, 3) == set_around(plant, 5, 3) != set_around(plant, 5, 4)       # seeded
    params = node_parameters([], "sim_plant", PLANT_PARAMETERS)
    batch = PlantBatch.from_parameters(members[:5], params)                       # the sim plant takes them
    assert list(batch.delay) == [m["command_delay"] for m in members[:5]]
    assert list(batch.supply) == [m["supply_pressure"] for m in members[:5]]


def test_the_film_draws_keep_the_covariance_and_are_clipped_at_3_sigma():
    """The soft axis' stiffness has its standard error over the draws (a box on each coefficient alone would
    give it the large coefficients' errors), and no draw is beyond 3 sigma in any whitened direction."""
    plant, _ = identified("10deg")
    draws = film_draws(plant, 4000, np.random.default_rng(0))
    std = np.sqrt(np.diag(plant.covariance))
    vals, vecs = np.linalg.eigh(plant.covariance / np.outer(std, std))
    whitened = (((draws - plant.theta) / std) @ vecs) / np.sqrt(vals)
    assert np.abs(whitened).max() <= CLIP_SIGMA + 1e-6 and np.abs(whitened).max() > 2.5
    K = (draws[:, :4].reshape(-1, 2, 2) + draws[:, :4].reshape(-1, 2, 2).transpose(0, 2, 1)) / 2
    soft = np.linalg.eigvalsh(K)[:, 0]
    assert soft.std() == pytest.approx(SOFT_SE, rel=0.1)
    assert np.sqrt(np.diag(plant.covariance))[0] > 10 * SOFT_SE               # K_xx alone is far less certain


def test_an_identified_plant_refuses_what_it_cannot_be():
    plant, _ = identified("10deg")
    with pytest.raises(ParameterError, match="covariance"):
        replace(plant, covariance=np.eye(7))
    with pytest.raises(ParameterError, match="valve_pole_scale"):
        replace(plant, valve_pole_scale=np.ones(4))
    with pytest.raises(ParameterError, match="delay"):
        replace(plant, delay=9)
    fit = SimpleNamespace(theta=plant.theta, covariance=tuple(map(tuple, plant.covariance)))      # a FilmFit's
    assert np.array_equal(IdentifiedPlant.from_film_fit(fit, delay=1).covariance, plant.covariance)
    assert np.allclose(np.diag(IdentifiedPlant.with_std(plant.theta, np.full(8, 3.0)).covariance), 9.0)


# -- the choice ---------------------------------------------------------------------------------
def _figures(name: str, peak: float, failures: tuple[str, ...] = ()) -> CandidateFigures:
    return CandidateFigures(name, {}, 0.999, (1.0, 8.0, 45.0), 1.0, peak, peak, 2, failures)


def test_the_default_is_kept_unless_beaten_by_the_margin():
    chosen, reason = choose([_figures(DEFAULT, 3.0), _figures("a", 2.9), _figures("b", 2.95)])
    assert chosen.name == DEFAULT and "not 5 % lower" in reason and "a" in reason
    chosen, reason = choose([_figures(DEFAULT, 3.0), _figures("a", 2.5), _figures("b", 2.0, ("disk margins x",))])
    assert chosen.name == "a" and "17 % lower" in reason
    chosen, reason = choose([_figures(DEFAULT, 3.0, ("unstable",)), _figures("a", 3.1)])
    assert chosen.name == "a" and "the default does not meet" in reason
    chosen, reason = choose([_figures(DEFAULT, 3.0, ("unstable x",)), _figures("a", 3.1, ("margins y",))])
    assert chosen.name == DEFAULT and not chosen.passes and "no candidate" in reason and "margins y" in reason


def test_a_refused_candidate_names_the_margin_it_missed():
    """An aggressive design on the identified film (displacement weight x10, pressure weight x0.3) misses the
    disk margins on the identified plant: refused, with its figures and the requirement; the default
    beside it passes and is chosen."""
    plant, _ = identified("80deg")
    fast = candidates(plant, displacement=(10.0,), pressure=(0.3,))
    result = redesign([], plant, {}, designs=fast, samples=10)
    bad = result.figures(fast[1].name)
    assert not bad.passes and bad.disk_margin[1] < REQUIREMENT.gain_margin_db
    missed = [f for f in bad.failures if f.startswith("disk margins")]
    assert missed == [f"disk margins {bad.disk_margin[1]:.2f} dB / {bad.disk_margin[2]:.1f} deg below 6 dB / 35 deg"]
    assert result.chosen == DEFAULT and result.passed and result.figures(DEFAULT).passes


# -- the design on films and valves that are not the defaults -------------------------------------
@pytest.fixture(scope="module", params=sorted(FILMS))
def commissioned(request):
    plant, truth = identified(request.param)
    result = redesign([], plant, {})
    offline = best_on_truth([], truth, candidates(IdentifiedPlant(np.array(truth["film_stiffness"]
                                                                          + truth["film_damping"]),
                                                                 plant.covariance)))
    return request.param, plant, truth, result, offline


@pytest.mark.slow
def test_redesign_meets_the_margins_and_is_near_the_best_design_for_the_true_plant(commissioned):
    name, plant, truth, result, offline = commissioned
    chosen = result.figures(result.chosen)
    assert result.passed and chosen.passes
    assert chosen.worst_spectral_radius < 1.0 and chosen.spec_share >= REQUIREMENT.spec_share
    assert chosen.disk_margin[1] >= REQUIREMENT.gain_margin_db and chosen.disk_margin[2] >= REQUIREMENT.phase_margin_deg
    assert result.tolerated_delay >= plant.delay
    on_truth = predicted_step([], truth, result.controller)["peak_eccentricity_m"]
    default_on_truth = offline.figures(DEFAULT).peak_nominal_um
    best = offline.figures(offline.chosen).peak_nominal_um
    assert on_truth * 1e6 <= default_on_truth * (1 + 1e-9), name
    assert on_truth * 1e6 <= 1.2 * best, name
    assert result.elapsed_s < 60.0


@pytest.mark.slow
def test_a_better_design_is_found_where_the_default_is_far_from_the_best(commissioned):
    """On the 80 deg film the default's peak is more than 20 % above the offline best: keeping the default
    there would fail the comparison, so the selection must have found one of the identified-film designs."""
    name, plant, _, result, offline = commissioned
    if name != "80deg":
        assert result.chosen in {c.name for c in candidates(plant)}
        return
    assert offline.figures(DEFAULT).peak_nominal_um > 1.2 * offline.figures(offline.chosen).peak_nominal_um
    assert result.chosen != DEFAULT and result.controller["design_film"] == "parameters"
    assert "lower, more than the 5 % needed" in result.reason


@pytest.mark.slow
def test_the_commissioned_yaml_is_a_controller_section_the_node_takes(commissioned, tmp_path):
    _, plant, _, result, _ = commissioned
    path = tmp_path / "commissioned.yaml"
    path.write_text(result.controller_yaml())
    section = yaml.safe_load(path.read_text())["sfc_controller"]["ros__parameters"]
    params = node_parameters([path], "sfc_controller", CONTROLLER_PARAMETERS)
    assert params["tolerated_delay"] == result.tolerated_delay >= plant.delay
    assert set(section) == set(result.controller) | {"tolerated_delay"}
    predicted = result.predicted
    assert predicted["peak_eccentricity_m"] == pytest.approx(result.figures(result.chosen).peak_nominal_um * 1e-6)
    assert predicted["settling_time_load_on_s"] is not None and predicted["settling_time_load_on_s"] <= 0.1
    assert predicted["settling_time_load_off_s"] is not None and predicted["settling_time_load_off_s"] <= 0.1


@pytest.mark.slow
def test_a_film_whose_soft_axis_sign_is_unknown_keeps_the_default():
    """The soft axis known only to +-1,100 N/m (what the closed-loop fit gave before its bias was found):
    the set around it holds films with and without the unstable pole. The default is kept, and the reason
    says why; the designs on the identified film are refused for it."""
    plant, _ = identified("80deg", soft_se=1100.0)
    result = redesign([], plant, {}, designs=candidates(plant, displacement=(1.0,), pressure=(0.3,)), samples=40)
    assert result.sign_agreement < 0.95
    assert result.chosen == DEFAULT and result.passed
    assert "does not determine whether it has an unstable pole" in result.reason
    refused = result.figures("identified_q1_r0.3")
    assert any("unstable pole" in f for f in refused.failures)
    sure, _ = identified("80deg")
    agreed = redesign([], sure, {}, designs=candidates(sure, displacement=(1.0,), pressure=(0.3,)), samples=40)
    assert agreed.sign_agreement == 1.0 and agreed.chosen == "identified_q1_r0.3"     # the same film, well known


def test_the_valve_driver_overrides_reach_every_candidates_driver():
    """What the driver is told of the valves changes the loop (here: a refused value names the driver's
    parameter), so the identified valves' models flow into every candidate."""
    _, truth = identified("10deg")
    default = [Candidate(DEFAULT, {}, False)]
    refused = evaluate([], [truth], default, {"rolloff_corner": 0.5}, measured_delay=1)[0]
    assert not refused.passes and "rolloff_corner" in refused.failures[-1]
    slow, usual = (evaluate([], [truth], default, driver, measured_delay=1)[0] for driver in ({"rolloff_corner": 300.0},
                                                                                            {}))
    assert slow.disk_margin[1] < usual.disk_margin[1] - 0.5
