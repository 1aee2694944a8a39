"""The paper-claims checks (hb_analysis.paper_claims): each figure they report, recomputed another way."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest
from hb_controller.design import PAPER_POLES
from hb_analysis import paper_claims as pc
from hb_model.bearing import (MASS, PAPER_OPEN_LOOP_POLES, BearingParameters, bearing_model,
                              film_coefficients_from_poles)
from hb_model.units import PA_PER_BAR
from hb_model.valve import PAPER_DENOMINATOR, PAPER_NUMERATOR_BAR_PER_V, ValveModel


def test_open_loop_poles_match_the_paper_within_1e_6_relative():
    result = pc.claim_open_loop_poles()
    poles = np.sort(np.linalg.eigvals(bearing_model().A).real)
    assert np.allclose(poles, np.sort(PAPER_OPEN_LOOP_POLES), rtol=1e-6)
    assert result.verdict is pc.Verdict.UNCHECKABLE   # by construction, Table 1 has no film data
    assert "-3443.5" in result.model and "0.3" in result.model


def test_open_loop_claim_reports_a_mismatch_for_another_film():
    other = bearing_model(BearingParameters(film=film_coefficients_from_poles(MASS, (-3000.0, -100.0), (-2.0, 0.5))))
    result = pc.claim_open_loop_poles(other)
    assert "-3000" in result.model


def test_valve_dc_gain_is_b0_over_a0_of_the_model_coefficients():
    f = pc.valve_figures()
    b0, a0 = PAPER_NUMERATOR_BAR_PER_V[-1], PAPER_DENOMINATOR[-1]
    assert f.dc_gain == pytest.approx(b0 / a0, rel=1e-12)
    assert f.dc_gain == pytest.approx(ValveModel().dc_gain / PA_PER_BAR, rel=1e-12)
    assert f.dc_gain_db == pytest.approx(20 * np.log10(5609.6 / 1132.7), rel=1e-12)
    assert 13.8 < f.dc_gain_db < 14.0                        # not the paper's 4.95 dB
    assert pc.claim_valve_dc_gain().verdict is pc.Verdict.FAILS


def test_valve_denominator_factors_into_two_real_poles():
    f = pc.valve_figures()
    assert np.all(np.isreal(f.poles))
    assert f.poles.sum() == pytest.approx(-PAPER_DENOMINATOR[1], rel=1e-12)      # Vieta
    assert np.prod(f.poles) == pytest.approx(PAPER_DENOMINATOR[2], rel=1e-12)
    assert f.damping_ratio == pytest.approx(943.8 / (2 * np.sqrt(1132.7)), rel=1e-12)
    assert f.damping_ratio > 1.0                             # overdamped: no resonance at all
    assert -f.poles[0] / (2 * np.pi) == pytest.approx(150.0, abs=0.1)   # where the paper's 150 Hz comes from
    assert f.peak_frequency == pytest.approx(1e-3)           # |G| largest at the lowest frequency tried
    for claim in (pc.claim_valve_damping, pc.claim_valve_resonance):
        assert claim().verdict is pc.Verdict.FAILS


def test_valve_figures_follow_the_coefficients_given():
    f = pc.valve_figures(ValveModel(numerator_bar_per_v=(2.0,), denominator=(1.0, 2.0, 100.0)))
    assert f.dc_gain == pytest.approx(0.02)
    assert f.damping_ratio == pytest.approx(0.1)
    assert f.natural_frequency == pytest.approx(10.0)
    assert f.peak_frequency == pytest.approx(10.0 * np.sqrt(1 - 2 * 0.1 ** 2), rel=0.01)   # a real resonance


def test_gain_variants_repair_exactly_the_two_odd_entries():
    v = pc.gain_variants()
    printed = v["as printed"]
    for name in ("rows 3,4 := -rows 1,2", "rows 1,2 := -rows 3,4"):
        k = v[name]
        assert np.array_equal(k[2:], -k[:2])
        assert np.count_nonzero(k != printed) == 2


def test_gain_in_eq5_order_moves_columns():
    k = np.arange(16.0).reshape(4, 4)
    assert np.array_equal(pc.gain_in_eq5_order(k, "Eq. 5 [dx, vx, dy, vy]"), k)
    moved = pc.gain_in_eq5_order(k, "[dx, dy, vx, vy]")
    assert np.array_equal(moved[:, [0, 2, 1, 3]], k)       # displacements in columns 0 and 2 of Eq. 5
    assert np.array_equal(moved[:, 2], k[:, 1])


def test_trace_scale_is_the_same_for_any_film_with_the_papers_poles():
    model = bearing_model()
    k = pc.PAPER_GAIN_MATRIX
    c = pc.trace_scale(k, model)
    swapped = bearing_model(BearingParameters(film=film_coefficients_from_poles(MASS, (-3443.5, -2.1),
                                                                                 (-144.7, 0.3))))
    for m in (model, swapped):
        assert np.sum(np.linalg.eigvals(m.A - c * m.B @ k)).real == pytest.approx(sum(PAPER_POLES), rel=1e-9)
    assert pc.trace_scale(k, swapped) == pytest.approx(c, rel=1e-12)
    assert c == pytest.approx(1.429, rel=1e-3)
    assert pc.trace_scale(pc.gain_variants()["rows 1,2 := -rows 3,4"], model) is None


def test_no_reading_of_eq11_places_the_stated_poles():
    readings = pc.gain_readings()
    assert len(readings) == 3 * 2 * 4 * 3 * 2 * 2
    assert [r.mismatch for r in readings] == sorted(r.mismatch for r in readings)
    assert readings[0].mismatch > 1.0
    assert not any(r.stable for r in readings)
    assert pc.claim_published_gain().verdict is pc.Verdict.FAILS


def test_gain_readings_recognise_a_gain_that_does_place_the_poles():
    """Positive control: the repository's own design, given as K in Pa/m, is found by the same machinery."""
    d = pc.paper_design()
    best = pc.gain_readings(gains={"repo design": d.K})[0]
    assert (best.state_order, best.pressure_unit, best.length_unit, best.sign, best.domain) == (
        "Eq. 5 [dx, vx, dy, vy]", "Pa", "m", 1, "sampled 1 ms")
    assert best.mismatch < 1e-4 and best.stable
    assert pc.claim_assigned_poles_placeable().verdict is pc.Verdict.HOLDS


@pytest.mark.slow
def test_pure_sfc_leaves_an_offset_and_integral_action_removes_it():
    runs = pc.step_responses()
    pure, integral = runs[pc.PURE_SFC], runs["+ integral action (repo)"]
    assert pure["offset_um"] > 10.0                   # um off centre at the end of the load
    assert pure["back_to_centre_s"] is None
    assert 0.05 < pure["settle_to_offset_s"] < 0.15   # what a quadruple pole at -84 rad/s gives
    assert integral["offset_um"] < 1.0
    assert integral["back_to_centre_s"] <= 0.1        # within 1 um in 0.1 s
    assert pc.claim_return_to_centre().verdict is pc.Verdict.FAILS


def test_poles_are_not_all_faster_than_the_open_loop_ones():
    assert pc.claim_poles_faster_than_open_loop().verdict is pc.Verdict.FAILS
    assert min(PAPER_OPEN_LOOP_POLES) < min(PAPER_POLES)


@pytest.fixture(scope="module")
def results():
    return pc.all_claims()


@pytest.mark.slow
def test_every_claim_has_a_unique_key_and_a_verdict(results):
    assert len({r.key for r in results}) == len(results) == len(pc.CLAIMS)
    assert all(isinstance(r.verdict, pc.Verdict) and r.paper and r.model and r.explanation for r in results)


def test_report_has_a_summary_row_and_a_section_per_claim(results):
    text = pc.render_markdown(results)
    summary = [line for line in text.splitlines() if line.startswith("| ") and "](#" in line]
    assert len(summary) == len(results)
    for i, r in enumerate(results, 1):
        assert f"## {i}. {r.title}" in text
        assert summary[i - 1].endswith(f"**{r.verdict.value}** |")


@pytest.mark.slow
def test_main_writes_markdown_and_csv(tmp_path, results):
    md, table = tmp_path / "d" / "claims.md", tmp_path / "claims.csv"
    assert pc.main(["--output", str(md), "--csv", str(table)]) == 0
    assert md.read_text() == pc.render_markdown(results)
    rows = list(csv.reader(io.StringIO(table.read_text())))
    assert rows[0] == ["key", "claim", "where", "paper", "model", "verdict"]
    assert [row[0] for row in rows[1:]] == [r.key for r in results]
