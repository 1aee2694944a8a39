"""The design comparison: every integral design rejects the paper's step; the command writes its table;
the docs' copy of the table is what the code gives now."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest
from hb_analysis.comparison import DESIGNS, csv_text, main, markdown, robustness_of, run_comparison
from hb_analysis.generated_text import differences, words_differ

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


MACHINE_DEPENDENT = ("paper_sfc", *FAST_LQR_ON_THE_BEARING, VALVE_LAG_IGNORED)
"""Designs whose figures depend on the machine's floating-point rounding (numpy and OpenBLAS choose their
kernels by CPU): the paper's near-coincident poles make its placed gain ill-conditioned, the fast LQR designs
oscillate, the static one saturates. Measured on two machines: up to 15 % apart (and a settling time on one,
none on the other); every other design agreed to 0.5 %. Their rows are checked for being there, not figures."""
FIGURE_TOLERANCE = 0.01
REGENERATE = "run: ros2 run hb_analysis compare_controllers --out docs"


def _machine_dependent(line: str) -> bool:
    return any(f"| {name} |" in line or f"| `{name}` |" in line or line.startswith(f"{name},")
               for name in MACHINE_DEPENDENT)


def _unstable_robustness_row(line: str) -> bool:
    """A row of the robustness columns (design, worst spectral radius, margins...) of a design unstable on some
    member: its margins are the machine's (see ``_check_line_problems``)."""
    match = re.match(r"\| `\w+` \| (\d+\.\d+) \|", line)
    return match is not None and float(match.group(1)) >= 1.0


def _leading_cells(line: str) -> list[str]:
    """A table row's cells before its first figure (design, case)."""
    cells = [c.strip() for c in line.replace(",", "|").split("|")]
    return cells[:next((i for i, c in enumerate(cells) if any(ch.isdigit() for ch in c)), len(cells))]


def _line_problems(committed: str, generated: str) -> list[str]:
    old, new = committed.splitlines(), generated.splitlines()
    if len(old) != len(new):
        return [f"{len(old)} lines committed, {len(new)} computed"]
    problems = []
    for a, b in zip(old, new, strict=True):
        if _machine_dependent(a):
            if _leading_cells(a) != _leading_cells(b):
                problems.append(f"row {a!r} against {b!r}")
        elif _unstable_robustness_row(a):
            if words_differ(a, b) or differences(a.split("|")[2], b.split("|")[2], FIGURE_TOLERANCE):
                problems.append(f"row {a!r} against {b!r}")
        else:
            problems += differences(a, b, FIGURE_TOLERANCE)
    return problems


@pytest.mark.slow
def test_docs_controller_comparison_is_generated_from_the_code(all_results):
    """Robustness columns included (over the comparison's smaller sample of the uncertainty set)."""
    problems = _line_problems((DOCS / "controller_comparison.md").read_text(),
                              markdown(all_results, robustness_of([], DESIGNS)))
    problems += _line_problems((DOCS / "controller_comparison.csv").read_text(), csv_text(all_results))
    assert not problems, [REGENERATE, *problems]


def test_the_comparison_check_tells_a_changed_figure():
    text = csv_text([])
    row = "robust,step,3.82,0.995,122.0,122.0,<0.001,0.512,<0.001"
    assert _line_problems(f"{text}{row}\n", f"{text}{row.replace('3.82', '3.9')}\n")
    assert not _line_problems("paper_sfc,step,3.8,1\n", "paper_sfc,step,4.5,-\n")
    assert _line_problems("paper_sfc,step,3.8,1\n", "paper_sfc,ramp,3.8,1\n")


@pytest.mark.slow     # the module's step runs (6 s)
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


@pytest.mark.slow     # the module's step runs (6 s)
@pytest.mark.parametrize("name", FAST_LQR_ON_THE_BEARING)
def test_the_earlier_fast_lqr_on_the_bearing_does_not_survive_the_delay(step_results, name):
    assert not _recentred(step_results[name].record)
    assert _recentred(step_results["robust"].record)


@pytest.mark.slow     # the module's step runs (6 s)
def test_the_papers_pure_state_feedback_keeps_an_offset(step_results):
    m = step_results["paper_sfc"].metrics
    assert m["offset_um"] > 10.0 and m["peak_um"] > 10.0


@pytest.mark.slow     # the module's step runs (6 s)
def test_ignoring_the_valve_lag_at_lqr_gain_saturates(step_results):
    assert step_results[VALVE_LAG_IGNORED].metrics["saturated_ms"] > 100.0
    assert step_results["lqr_full_model"].metrics["saturated_ms"] == 0.0


@pytest.mark.slow
def test_docs_robustness_study_is_current_with_the_code():
    """docs/robustness.md (1,000 plants per design, too long to rerun here) ends with the figures of every
    design on a small study; recomputed here, they must be the same."""
    from hb_analysis.robustness import check_line
    text = (DOCS / "robustness.md").read_text()
    first = DESIGNS[0].name
    committed = text[text.index(f"`{first} ") + 1:].split("`", 1)[0]
    problems = _check_line_problems(committed, check_line(DESIGNS))
    assert not problems, ["run: ros2 run hb_analysis robustness --all --out docs", *problems]
    assert "| `robust` | 1 |" in text and "| `pp_integral_ff` | 1 |" in text


def _check_line_problems(committed: str, computed: str) -> list[str]:
    """Each design's worst spectral radius and share meeting the specification within the tolerance; its disk
    margins too where it is stable on every member (radius < 1): a margin found on an unstable member depends
    on the machine's rounding (measured on two machines: 6.52 against 25.00 dB for lqr_full_model)."""
    problems = []
    for old, new in zip(committed.split("; "), computed.split("; "), strict=True):
        name, radius, *margins, share = old.split()
        name_now, radius_now, *margins_now, share_now = new.split()
        stable = float(radius) < 1.0
        compared = [(radius, radius_now), (share, share_now)]
        if stable:
            compared += zip(margins, margins_now, strict=True)
        if name != name_now or any(differences(a, b, FIGURE_TOLERANCE) for a, b in compared):
            problems.append(f"{old!r} committed, {new!r} computed")
    return problems


def test_the_robustness_check_compares_margins_of_stable_designs_only():
    assert not _check_line_problems("a 1.3491 0.67 4.4 0", "a 1.3485 1.19 7.8 0")
    assert _check_line_problems("a 0.9992 6.84 41.1 100", "a 0.9992 7.84 41.1 100")
    assert _check_line_problems("a 1.3491 0.67 4.4 0", "a 1.3491 0.67 4.4 10")


@pytest.mark.slow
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
