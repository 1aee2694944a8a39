"""The design comparison: every integral design rejects the paper's step; the command writes its table;
the docs' copy of the table is what the code gives now."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from hb_analysis.comparison import DESIGNS, csv_text, main, markdown, robustness_of, run_comparison

DOCS = Path(__file__).resolve().parents[3] / "docs"
VALVE_LAG_IGNORED = "lqr_bearing_static"     # shown to fail on purpose: the valve lag left out of the design
FAST_LQR_ON_THE_BEARING = ("lqr_integral", "lqr_integral_ff")
"""The earlier, fast LQR weights on the bearing model: with the rig's sample of delay (now in the model too)
they rely on a dynamic valve inverse that lags a further sample, and oscillate (issue 13)."""


@pytest.fixture(scope="module")
def all_results():
    """The whole comparison (every design, every case), run once for this module (about 20 s)."""
    return run_comparison([])


@pytest.fixture(scope="module")
def step_results(all_results):
    return {r.design.name: r for r in all_results if r.case.name == "step"}


def test_docs_controller_comparison_is_generated_from_the_code(all_results):
    """Robustness columns included (over the comparison's smaller sample of the uncertainty set)."""
    assert (DOCS / "controller_comparison.md").read_text() == markdown(all_results, robustness_of([], DESIGNS)), (
        "run: ros2 run hb_analysis compare_controllers --out docs")
    assert (DOCS / "controller_comparison.csv").read_text() == csv_text(all_results)


@pytest.mark.parametrize("design", [d for d in DESIGNS if d.controller.get("integral_action", True)
                                    and d.name != VALVE_LAG_IGNORED and d.name not in FAST_LQR_ON_THE_BEARING],
                         ids=lambda d: d.name)
def test_integral_designs_recentre_within_1um_within_100ms_of_each_edge(step_results, design):
    r = step_results[design.name].record
    t, x = r.time, r.true_state
    e = np.hypot(x[:, 0], x[:, 2])
    for edge in (0.1, 0.6):
        after = e[(t >= edge + 0.1 - 1e-9) & (t < edge + 0.4)]
        assert after.size and after.max() < 1e-6, edge
    assert r.recess_pressure.min() > 0.0 and r.recess_pressure.max() < 3.0e6


def _recentred(record):
    t, e = record.time, np.hypot(record.true_state[:, 0], record.true_state[:, 2])
    return all(e[(t >= edge + 0.1 - 1e-9) & (t < edge + 0.4)].max() < 1e-6 for edge in (0.1, 0.6))


@pytest.mark.parametrize("name", FAST_LQR_ON_THE_BEARING)
def test_the_earlier_fast_lqr_on_the_bearing_does_not_survive_the_delay(step_results, name):
    assert not _recentred(step_results[name].record)
    assert _recentred(step_results["robust"].record)


def test_the_papers_pure_state_feedback_keeps_an_offset(step_results):
    m = step_results["paper_sfc"].metrics
    assert m["offset_um"] > 10.0 and m["peak_um"] > 10.0


def test_ignoring_the_valve_lag_at_lqr_gain_saturates(step_results):
    assert step_results[VALVE_LAG_IGNORED].metrics["saturated_ms"] > 100.0
    assert step_results["lqr_full_model"].metrics["saturated_ms"] == 0.0


def test_docs_robustness_study_is_current_with_the_code():
    """docs/robustness.md (1,000 plants per design, too long to rerun here) ends with the figures of every
    design on a small study; recomputed here, they must be the same."""
    from hb_analysis.robustness import check_line
    text = (DOCS / "robustness.md").read_text()
    assert f"`{check_line(DESIGNS)}`" in text, "run: ros2 run hb_analysis robustness --all --out docs"
    assert "| `robust` | 1 |" in text and "| `pp_integral_ff` | 1 |" in text


def test_command_on_a_reduced_case_set_writes_the_expected_rows(tmp_path, capsys):
    assert main(["--out", str(tmp_path), "--case", "step", "--case", "ramp", "--no-plots", "--no-robustness"]) == 0
    with open(tmp_path / "controller_comparison.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["design"], r["case"]) for r in rows] == [(d.name, c) for c in ("step", "ramp") for d in DESIGNS]
    md = (tmp_path / "controller_comparison.md").read_text()
    assert md.count("\n| paper_sfc | ") == 2 and "| peak e (um) |" in md
    assert str(tmp_path / "controller_comparison.md") in capsys.readouterr().out
    with pytest.raises(SystemExit, match="unknown case"):
        main(["--out", str(tmp_path), "--case", "earthquake"])
