"""Every numeric claim of the paper, checked against the model in this repository (no ROS import).

Each ``claim_*`` function checks one statement of Chuang, Chen & Tu and returns a
``ClaimResult``: the claim and where it stands, what the paper says, what the model
gives, a verdict (holds / does not hold / cannot be checked) and why. ``all_claims``
runs them (Table 1, bearing, state feedback, valve); ``main`` (console script
``paper_claims_report``, or ``python -m hb_analysis.paper_claims [--output FILE]
[--csv FILE]``) renders them to ``docs/paper_claims.md`` and optionally a CSV.
Everything here is deterministic, so the rendered file is the same on every run.

The gain matrix K of Eq. 11 is tested under every plausible reading of its units
(pressure in Pa, bar, MPa or as a recess force in N; state in m, mm or um; the sign of
u = -K x as printed or flipped; the two apparent typos repaired either way; the loop
continuous or sampled at 1 ms). In continuous time one test needs no film coefficients at
all: the sum of the closed-loop poles is the trace of A - B K, and the trace of A is
minus the sum of the paper's open-loop poles, whatever K_ij, C_ij are.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np
from hb_controller.design import PAPER_POLES, DesignSpec, StateFeedbackDesign, design
from hb_controller.design_models import design_model
from hb_model.bearing import (EFFECTIVE_AREA, MASS, PAPER_OPEN_LOOP_POLES, PRESSURE_RATIO, SUPPLY_PRESSURE,
                              BearingModel, bearing_model, load_components)
from hb_model.load_profiles import StepLoad
from hb_model.units import PA_PER_BAR, deg_to_rad
from hb_model.valve import ValveModel

from hb_analysis.step_metrics import settling_time
from hb_analysis.reference import run_in_process
from hb_analysis.paper_claim_result import PAPER_PERIOD, ClaimResult, Verdict, poles_text
from hb_analysis.paper_claims_gain import (LENGTH_UNITS, PAPER_GAIN_MATRIX, PRESSURE_UNITS, STATE_ORDERS, GainReading,
                                          claim_published_gain, gain_in_eq5_order, gain_readings, gain_variants,
                                          trace_scale)
from hb_analysis.paper_claims_report import render_csv, render_markdown
from hb_analysis.paper_claims_valve import (ValveFigures, claim_identification_experiment, claim_valve_damping,
                                           claim_valve_dc_gain, claim_valve_resonance, claim_valve_second_order,
                                           valve_figures)

__all__ = [
    "CENTRE_BAND", "CLAIMS", "GRAVITY", "LENGTH_UNITS", "PAPER_GAIN_MATRIX", "PAPER_PERIOD", "PRESSURE_UNITS",
    "PURE_SFC", "STATE_ORDERS", "STEP_CASES", "ClaimResult", "GainReading", "ValveFigures", "Verdict", "all_claims",
    "claim_assigned_poles_placeable", "claim_identification_experiment", "claim_load_within_capacity",
    "claim_open_loop_poles", "claim_poles_faster_than_open_loop", "claim_published_gain", "claim_pump_and_sampling",
    "claim_return_to_centre", "claim_table1_units_and_values", "claim_unstable_open_loop", "claim_valve_damping",
    "claim_valve_dc_gain", "claim_valve_resonance", "claim_valve_second_order", "gain_in_eq5_order",
    "gain_readings", "gain_variants", "main", "paper_design", "render_csv", "render_markdown", "step_responses",
    "trace_scale", "valve_figures",
]

GRAVITY = 9.80665
"""Standard gravity (m/s^2), for the shaft's weight."""
CENTRE_BAND = 1.0e-6
"""|delta| (m) within which the shaft counts as back at the centre."""


# --- bearing model ------------------------------------------------------------------------

def claim_open_loop_poles(model: BearingModel | None = None) -> ClaimResult:
    """Section 4.1: Eq. 5 with Table 1 has open-loop poles -3443.5, -144.7, -2.1, 0.3 rad/s."""
    model = model or bearing_model()
    poles = np.sort(np.linalg.eigvals(model.A).real)
    paper = np.sort(np.asarray(PAPER_OPEN_LOOP_POLES))
    rel = float(np.max(np.abs(poles - paper) / np.abs(paper)))
    det_k = float(np.prod(paper)) * MASS ** 2
    return ClaimResult(
        key="open_loop_poles", title="open-loop poles of the bearing", where="Section 4.1, with Eq. 5 and Table 1",
        paper="s = -3443.5, -144.7, -2.1, 0.3 rad/s",
        model=f"s = {poles_text(poles, 5)} rad/s ({'within' if rel < 1e-9 else 'off by more than'} 1e-9 relative)",
        verdict=Verdict.UNCHECKABLE,
        explanation=("Table 1 lists every K_ij and C_ij as N/A, so the poles cannot be computed from the paper's "
                     "data. The repository derives the film coefficients from these very poles (symmetric film, "
                     "hb_model.bearing.film_coefficients_from_poles), so the match is by construction, not a "
                     "test. What the poles do fix: their product is det(K_film)/m^2 < 0, so the film has a "
                     "direction of negative stiffness, which the unstable +0.3 rad/s pole needs."),
        details=(f"- product of the poles {np.prod(paper):.1f} s^-4, so det(K_film) = {det_k:.4g} (N/m)^2 < 0 "
                 "for every coefficient set;",
                 f"- sum of the poles {paper.sum():.1f} rad/s = -trace(C_film)/m, fixed by the paper's poles "
                 "alone (used for Eq. 11 below)."))


def claim_unstable_open_loop() -> ClaimResult:
    """Section 4.1: 'A pole in the right-hand plane ... shows instability.'"""
    model = bearing_model()
    rhp = [p for p in np.linalg.eigvals(model.A).real if p > 0]
    x_w = np.linalg.solve(model.A, -model.E @ load_components(100.0, deg_to_rad(35.0)))
    return ClaimResult(
        key="open_loop_unstable", title="the open-loop bearing is unstable", where="Section 4.1",
        paper="one pole at +0.3 rad/s: unstable",
        model=f"{len(rhp)} pole in Re s > 0 (+{rhp[0]:.3g} rad/s)",
        verdict=Verdict.HOLDS,
        explanation=("The +0.3 rad/s pole makes the passive bearing unstable (time constant 3.3 s): without "
                     "control the shaft drifts off along the negative-stiffness diagonal, so a constant load "
                     "has no static equilibrium to settle to."),
        details=(f"- formal static deflection under 100 N at 35 deg: {np.hypot(x_w[0], x_w[2]) * 1e3:.3g} mm "
                 "(an unstable equilibrium).",))


def claim_table1_units_and_values() -> ClaimResult:
    """Table 1 in SI, as the repository uses it."""
    values = {"m": (MASS, 300.0, "kg"), "A_e": (EFFECTIVE_AREA, 1600e-6, "m^2"),
              "beta": (PRESSURE_RATIO, 0.5, "-"), "P_s": (SUPPLY_PRESSURE, 30 * PA_PER_BAR, "Pa")}
    ok = all(math.isclose(v, ref) for v, ref, _ in values.values())
    step = StepLoad()
    ok = ok and step.magnitude == 100.0 and math.isclose(step.angle, deg_to_rad(35.0)) and step.duration == 0.5
    return ClaimResult(
        key="table1_values", title="Table 1 values as used by the model", where="Table 1",
        paper="m = 300 kg, A_e = 1600 mm^2, P_s = 30 bar, beta = 0.5, W = 100 N, theta = 35 deg; step of 0.5 s",
        model=(f"m = {MASS:g} kg, A_e = {EFFECTIVE_AREA:g} m^2, P_s = {SUPPLY_PRESSURE:g} Pa, "
               f"beta = {PRESSURE_RATIO:g}, W = {step.magnitude:g} N at {math.degrees(step.angle):g} deg "
               f"for {step.duration:g} s"),
        verdict=Verdict.HOLDS if ok else Verdict.FAILS,
        explanation=("Every number Table 1 gives is in the model, converted once to SI (1 mm^2 = 1e-6 m^2, "
                     "1 bar = 1e5 Pa). The eight film coefficients are N/A in the table; F_d is called a "
                     "matrix but is the 4-vector of Eq. 5."),
        details=tuple(f"- {name}: {v:g} {unit}" for name, (v, _, unit) in values.items()))


def claim_load_within_capacity() -> ClaimResult:
    """Table 1: W = 100 N at 35 deg against what the recesses can push, and the shaft's weight."""
    capacity = PRESSURE_RATIO * EFFECTIVE_AREA * SUPPLY_PRESSURE
    w = load_components(100.0, deg_to_rad(35.0))
    weight = MASS * GRAVITY
    diagonal = math.sqrt(2.0) * capacity
    return ClaimResult(
        key="load_capacity", title="load and weight against the bearing's force range", where="Table 1, Eq. 1-2",
        paper="W = 100 N at theta = 35 deg; m = 300 kg; P_s = 30 bar",
        model=(f"largest force along a recess axis beta A_e P_s = {capacity:.0f} N ({diagonal:.0f} N on a diagonal); "
               f"load {w[0]:.1f} N (x), {w[1]:.1f} N (y), {100 * w.max() / capacity:.1f} % of it; "
               f"weight m g = {weight:.0f} N"),
        verdict=Verdict.UNCHECKABLE,
        explanation=("The 100 N load uses a few per cent of the force the recesses can produce, so the "
                     "experiment is far from pressure saturation (consistent). But the shaft's own weight, "
                     f"{weight:.0f} N, is more than one bearing can push along a recess axis ({capacity:.0f} N, "
                     "one recess at P_s and the opposite one at 0) and "
                     f"{100 * weight / diagonal:.0f} % of the most it can push in any direction ({diagonal:.0f} N, "
                     "on a diagonal). The paper does not say whether the shaft is vertical or shared by several "
                     "bearings, and Eq. 1 has no gravity term, so this cannot be settled from the paper."),
        details=(f"- force per recess F_i = beta A_e P_si: {capacity / SUPPLY_PRESSURE:.4g} N/Pa "
                 f"({capacity / SUPPLY_PRESSURE * PA_PER_BAR:.0f} N/bar),",
                 f"- weight / axis capacity = {weight / capacity:.2f}; the repository's symmetric allocation "
                 f"around P_0 = P_s/2 reaches the full +-{capacity:.0f} N per axis."))


# --- state feedback ----------------------------------------------------------------------------

def claim_poles_faster_than_open_loop() -> ClaimResult:
    """Section 3: 'the location of the eigenvalue is selected to be faster than that of A'."""
    slower = [p for p in PAPER_OPEN_LOOP_POLES if p < PAPER_POLES[0]]
    return ClaimResult(
        key="poles_faster", title="closed-loop poles chosen faster than the open-loop ones", where="Section 3, 4.1",
        paper="poles 'faster than that of A'; chosen -84, -84.001, -84.002, -84.003 rad/s",
        model=f"open-loop poles {', '.join(f'{p:g}' for p in slower)} rad/s are faster than -84 rad/s",
        verdict=Verdict.FAILS,
        explanation=("Only the slow pair (-2.1, +0.3) is made faster. The two fast film poles (-3443.5, "
                     "-144.7 rad/s) are moved to -84 rad/s, i.e. made slower: the design has to cancel most of "
                     "the film's stiffness and damping in that direction, which is where the large gains come "
                     "from."))


def paper_design(period: float = PAPER_PERIOD) -> StateFeedbackDesign:
    """The repository's pole placement at the paper's poles on the bearing alone, no integral action."""
    model = design_model("bearing", bearing_model(), ValveModel(), period)
    return design(model, DesignSpec(method="pole_placement", integral_action=False))


def claim_assigned_poles_placeable() -> ClaimResult:
    """Section 4.1: poles at -84 ... -84.003 rad/s can be assigned (the repository's discrete design)."""
    d = paper_design()
    s = np.log(d.closed_loop_poles.astype(complex)) / PAPER_PERIOD
    err = float(np.max(np.abs(np.sort_complex(s) - np.sort(PAPER_POLES))))
    bound = next(b for b in (2e-3, 1e-2, 1e-1, 1.0, 10.0, math.inf) if err < b)   # robust to rounding noise
    k_disp, k_vel = np.abs(d.K[:, [0, 2]]).max(), np.abs(d.K[:, [1, 3]]).max()
    return ClaimResult(
        key="poles_placeable", title="the stated closed-loop poles can be placed", where="Section 4.1",
        paper="closed-loop poles at s = -84, -84.001, -84.002, -84.003 rad/s",
        model=(f"discrete design at 1 kHz: the four s = ln(z)/T lie within {bound:g} rad/s of the stated poles "
               f"(all about {np.mean(s.real):.2f} rad/s)"),
        verdict=Verdict.HOLDS if err < 0.01 else Verdict.FAILS,
        explanation=("The pair (A, B) is controllable through the two pressure differences, and the "
                     "repository's design (hb_controller.design, pole placement on the ZOH model) puts the "
                     "poles there. Its gain is not the paper's K: see Eq. 11."),
        details=(f"- largest displacement gain {k_disp:.3g} Pa/m, largest velocity gain {k_vel:.3g} Pa s/m "
                 "(Eq. 11's entries are all about 1e8 to 1.2e9),",
                 "- the four poles are nearly coincident, so the placement is ill-conditioned (Tits-Yang warns); "
                 "they land within the bound above."))


def _step_run(files: list[Path], controller: dict[str, Any], steps: int, load: StepLoad) -> dict[str, float | None]:
    """Run the in-process loop with these controller settings; figures of the step response."""
    rec = run_in_process(files, steps, controller=controller, command_delay=0)     # the paper's simulation
    t, x = rec.time, rec.state
    ecc = np.hypot(x[:, 0], x[:, 2])
    t_off = load.start + load.duration
    i_off = int(np.searchsorted(t, t_off)) - 1
    offset = x[i_off, [0, 2]]
    to_offset = np.hypot(x[:, 0] - offset[0], x[:, 2] - offset[1])
    settle = (settling_time(t, to_offset, load.start, t_off, 0.02 * ecc[i_off]) if ecc[i_off] > CENTRE_BAND
              else None)
    return {"peak_um": float(ecc.max() * 1e6), "offset_um": float(ecc[i_off] * 1e6),
            "settle_to_offset_s": settle,
            "back_to_centre_s": settling_time(t, ecc, load.start, t_off, CENTRE_BAND),
            "back_after_removal_s": settling_time(t, ecc, t_off, np.inf, CENTRE_BAND)}


def _seconds(v: float | None) -> str:
    return "never (within the load)" if v is None else f"{v * 1e3:.0f} ms"


PURE_SFC = "paper's pure SFC, u = -K x"
_PAPER_METHOD = {"design_method": "pole_placement", "design_model": "bearing", "state_source": "measured",
                 "poles": list(PAPER_POLES), "design_film": "paper", "design_delay": 0}
STEP_CASES = {PURE_SFC: {**_PAPER_METHOD, "integral_action": False, "load_feedforward": False},
              "+ integral action (repo)": {**_PAPER_METHOD, "integral_action": True, "load_feedforward": False},
              "+ integral action + load feedforward": {**_PAPER_METHOD, "integral_action": True,
                                                                      "load_feedforward": True}}
"""Controller settings (sfc_controller parameters) the step-load claim is run with: the paper's
method (pole placement at its poles on the bearing model, full measured state), with and
without the repository's offset remedies, on the paper's simulation: no command delay in the
plant or the design; everything else as rig.yaml and step_load.yaml set it."""


def step_responses() -> dict[str, dict[str, float | None]]:
    """The paper's step (Figure 7) in the in-process loop for each of ``STEP_CASES``: 1 s at 1 kHz.

    Figures: peak_um, offset_um (|delta| at load off), settle_to_offset_s (2 % band, None if
    no offset), back_to_centre_s (within 1 um under load, None if never), back_after_removal_s.
    """
    from hb_core.param_files import step_load_files
    files, load, steps = step_load_files(), StepLoad(), round(1.0 / PAPER_PERIOD)
    return {name: _step_run(files, c, steps, load) for name, c in STEP_CASES.items()}


def claim_return_to_centre() -> ClaimResult:
    """Section 4.1, Figure 7: under the 100 N step 'SFC ... pushed the shaft back to the central position in 0.1 s'."""
    runs = step_responses()
    pure = runs[PURE_SFC]
    table = ["| controller | peak abs(delta) (um) | abs(delta) at load off (um) | 2 % settling to that (ms) "
             "| back within 1 um under load | back within 1 um after removal |", "|---|---|---|---|---|---|"]
    table += [f"| {name} | {r['peak_um']:.3g} | {r['offset_um']:.3f} | "
              f"{'-' if r['settle_to_offset_s'] is None else round(r['settle_to_offset_s'] * 1e3)} | "
              f"{_seconds(r['back_to_centre_s'])} | {_seconds(r['back_after_removal_s'])} |"
              for name, r in runs.items()]
    return ClaimResult(
        key="return_to_centre", title="the shaft returns to centre in 0.1 s", where="Section 4.1, Figure 7",
        paper="100 N step for 0.5 s; SFC pushes the shaft back to the central position in 0.1 s",
        model=(f"pure SFC (the paper's poles, 1 kHz, valves): stays {pure['offset_um']:.3g} um off centre for the "
               f"whole step; settles at that offset in {_seconds(pure['settle_to_offset_s'])}; back within 1 um "
               f"{_seconds(pure['back_after_removal_s'])} after the load is removed"),
        verdict=Verdict.FAILS,
        explanation=("u = -K x has no integral action, so a constant load leaves a steady offset (the "
                     "closed-loop stiffness is finite); the shaft does not go back to the centre while the "
                     "load acts. About 0.1 s is the time it takes to settle at the offset, which is what a "
                     "quadruple pole at -84 rad/s gives, and the time it takes to come back once the load "
                     "is removed. With integral action (the repository's default adds it) the claim holds."),
        details=("In-process loop (hb_analysis.reference.run_in_process) with rig.yaml and "
                 "step_load.yaml, 1 s at 1 kHz, load 100 N at 35 deg from 0.1 s for 0.5 s:", "", *table))


def claim_pump_and_sampling() -> ClaimResult:
    """Section 4.2: pump 14 L/min, 50 bar; sampling 0.001 s; the repository's control period."""
    from hb_controller.config import CONTROLLER_PARAMETERS
    period = next(s.default for s in CONTROLLER_PARAMETERS if s.name == "control_period")
    ok = SUPPLY_PRESSURE <= 50 * PA_PER_BAR and math.isclose(period, PAPER_PERIOD)
    return ClaimResult(
        key="pump_sampling", title="pump limits and sampling interval", where="Section 4.2",
        paper="pump max 14 L/min, 50 bar; sampling interval 0.001 s",
        model=f"P_s = {SUPPLY_PRESSURE / PA_PER_BAR:g} bar <= 50 bar; control period {period:g} s",
        verdict=Verdict.HOLDS if ok else Verdict.FAILS,
        explanation=("The supply pressure of Table 1 is within the pump's 50 bar, and the repository runs at the "
                     "paper's 1 kHz. The flow figure cannot be checked: the model has no flow equation."))


CLAIMS: tuple[Callable[[], ClaimResult], ...] = (
    claim_table1_units_and_values, claim_load_within_capacity, claim_open_loop_poles, claim_unstable_open_loop,
    claim_poles_faster_than_open_loop, claim_assigned_poles_placeable, claim_published_gain,
    claim_return_to_centre, claim_pump_and_sampling, claim_identification_experiment, claim_valve_second_order,
    claim_valve_dc_gain, claim_valve_damping, claim_valve_resonance)
"""Every check, in the order of the report."""


def all_claims() -> list[ClaimResult]:
    return [check() for check in CLAIMS]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Check the paper's numeric claims; write docs/paper_claims.md.")
    root = Path(os.environ.get("HB_ROOT", "."))
    parser.add_argument("--output", type=Path, default=root / "docs" / "paper_claims.md",
                        help="Markdown report (default: $HB_ROOT/docs/paper_claims.md, HB_ROOT set by scripts/env.sh)")
    parser.add_argument("--csv", type=Path, default=None, help="also write the summary as CSV here")
    args = parser.parse_args(argv)
    results = all_claims()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(render_markdown(results))
    if args.csv is not None:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        args.csv.write_text(render_csv(results))
    counts = {v: sum(r.verdict is v for r in results) for v in Verdict}
    print(f"paper_claims_report: {args.output}: " + ", ".join(f"{n} {v.value}" for v, n in counts.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
