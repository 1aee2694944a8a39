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
import csv
import enum
import io
import itertools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from hb_controller.design import PAPER_POLES, DesignSpec, StateFeedbackDesign, design
from hb_controller.design_models import design_model
from hb_model.bearing import (EFFECTIVE_AREA, MASS, PAPER_OPEN_LOOP_POLES, PRESSURE_RATIO, SUPPLY_PRESSURE,
                              BearingModel, bearing_model, load_components)
from hb_model.load_profiles import StepLoad
from hb_model.sampling import zoh
from hb_model.units import PA_PER_BAR, deg_to_rad
from hb_model.valve import ValveModel
from numpy.typing import NDArray

from hb_analysis.step_metrics import settling_time
from hb_analysis.reference import run_in_process

PAPER_GAIN_MATRIX = 1.0e8 * np.array([
    [-3.73, 4.269, 4.375, 1.875],
    [4.375, 1.875, -1.228, 4.269],
    [3.73, 4.269, -4.375, -1.875],
    [-4.375, -1.875, 12.28, -4.269],
])
"""K of Eq. 11 exactly as printed (units not stated). Rows: u_1..u_4; columns: x_1..x_4."""

PAPER_PERIOD = 1.0e-3
"""Sampling interval of the experiments, Section 4.2 (s)."""
GRAVITY = 9.80665
"""Standard gravity (m/s^2), for the shaft's weight."""
CENTRE_BAND = 1.0e-6
"""|delta| (m) within which the shaft counts as back at the centre."""


class Verdict(str, enum.Enum):
    HOLDS = "holds"
    FAILS = "does not hold"
    UNCHECKABLE = "cannot be checked"


@dataclass(frozen=True)
class ClaimResult:
    """One checked claim.

    Attributes:
        key: short identifier (CSV, anchors, tests).
        title: the claim in a few words.
        where: where the paper makes it.
        paper: what the paper says (its own figures).
        model: what the model gives (figures).
        verdict: holds / does not hold / cannot be checked.
        explanation: why, in a sentence or three.
        details: Markdown lines (tables, lists) with the supporting figures.
    """

    key: str
    title: str
    where: str
    paper: str
    model: str
    verdict: Verdict
    explanation: str
    details: tuple[str, ...] = field(default=())


def _poles_text(poles: NDArray[np.complex128] | tuple[float, ...], digits: int = 4) -> str:
    """Poles as '-84, -3 ± 2j, 41 + 3142j' text, by real part, `digits` significant digits.

    A conjugate pair is written once with ±; a complex value without its conjugate (ln z / T
    of a negative real z) is written alone.
    """
    p = list(np.asarray(poles, dtype=complex))
    p.sort(key=lambda z: (z.real, z.imag))
    out = []
    while p:
        z = p.pop(0)
        if abs(z.imag) < 1e-9 * max(1.0, abs(z)):
            out.append(f"{z.real:.{digits}g}")
            continue
        mate = next((w for w in p if abs(w - z.conjugate()) < 1e-9 * max(1.0, abs(z))), None)
        if mate is not None:
            p.remove(mate)
            out.append(f"{z.real:.{digits}g} ± {abs(z.imag):.{digits}g}j")
        else:
            out.append(f"{z.real:.{digits}g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.{digits}g}j")
    return ", ".join(out)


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
        model=f"s = {_poles_text(poles, 5)} rad/s ({'within' if rel < 1e-9 else 'off by more than'} 1e-9 relative)",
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


@dataclass(frozen=True)
class GainReading:
    """One reading of Eq. 11 and the closed-loop poles it gives with the repository's bearing model.

    Attributes:
        variant: which entries (as printed, or the typos repaired one way or the other).
        state_order: the order K's columns are read in (Eq. 5's, or displacements first).
        pressure_unit, length_unit: the units K is read in; ``scale`` converts K to Pa per SI state unit.
        sign: +1 for u = -K x as printed, -1 for u = +K x.
        domain: "continuous" or "sampled 1 ms" (ZOH, u held over each period).
        poles: closed-loop poles, continuous equivalent s (rad/s; ln(z)/T when sampled).
        mismatch: max |s_i - s_paper,i| / 84 over the poles sorted by real part.
    """

    variant: str
    state_order: str
    pressure_unit: str
    length_unit: str
    sign: int
    domain: str
    scale: float
    poles: NDArray[np.complex128]
    mismatch: float

    @property
    def stable(self) -> bool:
        return bool(np.all(self.poles.real < 0.0))


def gain_variants() -> dict[str, NDArray[np.float64]]:
    """K as printed and with its two apparent typos repaired.

    Rows 3 and 4 are the negatives of rows 1 and 2 except two entries: K[2, 1] = +4.269
    (row 1 has 4.269, so -4.269 expected) and K[1, 2] = -1.228 against K[3, 2] = 12.28.
    """
    k = PAPER_GAIN_MATRIX
    return {"as printed": k.copy(),
            "rows 3,4 := -rows 1,2": np.vstack([k[:2], -k[:2]]),
            "rows 1,2 := -rows 3,4": np.vstack([-k[2:], k[2:]])}


PRESSURE_UNITS = {"Pa": 1.0, "bar": PA_PER_BAR, "MPa": 1.0e6,
                  "N (recess force)": 1.0 / (PRESSURE_RATIO * EFFECTIVE_AREA)}
"""Pa per unit of K's numerator (a force F_i = beta A_e P_si converted back to pressure)."""
LENGTH_UNITS = {"m": 1.0, "mm": 1.0e-3, "um": 1.0e-6}
"""Metres per unit of the state's length (velocities in the same unit per second)."""
STATE_ORDERS = {"Eq. 5 [dx, vx, dy, vy]": [0, 1, 2, 3], "[dx, dy, vx, vy]": [0, 2, 1, 3]}
"""Column permutations that bring K, read in that state order, into Eq. 5's order."""


def gain_in_eq5_order(k: NDArray[np.float64], state_order: str) -> NDArray[np.float64]:
    """K whose columns follow ``state_order``, with its columns rearranged to Eq. 5's state order."""
    out = np.empty_like(k)
    out[:, STATE_ORDERS[state_order]] = k
    return out


def gain_readings(model: BearingModel | None = None, period: float = PAPER_PERIOD,
                  gains: dict[str, NDArray[np.float64]] | None = None) -> list[GainReading]:
    """Closed-loop poles of every reading of ``gains`` (default: Eq. 11's variants) on ``model``, best match first."""
    model = model or bearing_model()
    gains = gain_variants() if gains is None else gains
    Phi, Gamma = zoh(model.A, model.B, period)
    target = np.sort(np.asarray(PAPER_POLES))
    out = []
    for (variant, k_printed), order in itertools.product(gains.items(), STATE_ORDERS):
        k = gain_in_eq5_order(k_printed, order)
        for p_unit, p_scale in PRESSURE_UNITS.items():
            for l_unit, l_scale in LENGTH_UNITS.items():
                for sign in (1, -1):
                    k_si = sign * k * p_scale / l_scale
                    for domain in ("continuous", "sampled 1 ms"):
                        if domain == "continuous":
                            s = np.linalg.eigvals(model.A - model.B @ k_si).astype(complex)
                        else:
                            s = np.log(np.linalg.eigvals(Phi - Gamma @ k_si).astype(complex)) / period
                        s = s[np.argsort(s.real)]
                        mismatch = float(np.max(np.abs(s - target)) / abs(target[-1]))
                        out.append(GainReading(variant, order, p_unit, l_unit, sign, domain, p_scale / l_scale, s,
                                               mismatch))
    return sorted(out, key=lambda r: (r.mismatch, r.variant, r.state_order, r.pressure_unit, r.length_unit,
                                      -r.sign, r.domain))


def trace_scale(k: NDArray[np.float64], model: BearingModel | None = None) -> float | None:
    """The factor c that would make c K (in Pa per SI state unit) give the stated pole sum in continuous time.

    trace(A - B c K) = trace(A) - c trace(B K), and trace(A) = sum of the open-loop
    poles whatever the film coefficients are; the target is the sum of the stated poles.
    None if trace(B K) = 0 (no scale of K moves the pole sum).
    """
    model = model or bearing_model()
    tr = float(np.trace(model.B @ k))
    if abs(tr) < 1e-12 * float(np.abs(model.B @ k).max()):
        return None
    return float((sum(PAPER_OPEN_LOOP_POLES) - sum(PAPER_POLES)) / tr)


def claim_published_gain() -> ClaimResult:
    """Eq. 11: the printed K places the poles at -84 ... -84.003 rad/s (with Table 1 data)."""
    readings = gain_readings()
    best = readings[0]
    n_stable = sum(r.stable for r in readings)
    offered = sorted({r.scale for r in readings})
    trace_rows = ["| K variant | columns read as | factor c the pole sum needs | nearest unit factor | c / that |",
                  "|---|---|---|---|---|"]
    worst_fit = math.inf
    for (variant, k), order in itertools.product(gain_variants().items(), STATE_ORDERS):
        c = trace_scale(gain_in_eq5_order(k, order))
        if c is None:
            trace_rows.append(f"| {variant} | {order} | none: trace(B K) = 0 | - | - |")
            continue
        f = math.copysign(min(offered, key=lambda s: abs(math.log(abs(c) / s))), c)
        worst_fit = min(worst_fit, abs(math.log(c / f)))
        trace_rows.append(f"| {variant} | {order} | {c:.4g} | {f:.4g} | {c / f:.3g} |")
    table = ["| K variant | columns read as | K in | state in | sign | loop | closed-loop poles (rad/s) | mismatch |",
             "|---|---|---|---|---|---|---|---|"]
    table += [f"| {r.variant} | {r.state_order} | {r.pressure_unit} | {r.length_unit} | "
              f"{'u = -Kx' if r.sign > 0 else 'u = +Kx'} | {r.domain} | {_poles_text(r.poles)} | {r.mismatch:.3g} |"
              for r in readings[:12]]
    return ClaimResult(
        key="published_gain", title="Eq. 11's K places the stated poles", where="Section 4.1, Eq. 11",
        paper="K = 1e8 x [...] gives closed-loop poles -84, -84.001, -84.002, -84.003 rad/s",
        model=(f"no reading of {len(readings)} does; best ({best.variant}, K in {best.pressure_unit} per "
               f"{best.length_unit}, {best.domain}): {_poles_text(best.poles)} rad/s; "
               f"{n_stable} of {len(readings)} readings are stable at all"),
        verdict=Verdict.FAILS,
        explanation=("Tried: K as printed and with its two typos repaired either way; columns in Eq. 5's state "
                     "order or displacements first; K in Pa, bar, MPa or N (recess force) per m, mm or um; "
                     "u = -Kx and u = +Kx; the loop continuous or sampled at 1 ms. With the repository's film "
                     "coefficients no reading gives the stated poles, or even a stable loop. In continuous time "
                     "this holds for any film coefficients whatever: the sum of the closed-loop poles alone "
                     f"would need K scaled by a factor no unit reading gives (the nearest is {math.exp(worst_fit):.2f} "
                     "times off). So Eq. 11 cannot have come from Eq. 5 with Table 1's data and the stated "
                     "poles, whatever its units."),
        details=("Film-free test (continuous time): trace(A - c B K) = trace(A) - c trace(B K), and trace(A) = "
                 f"sum of the open-loop poles = {sum(PAPER_OPEN_LOOP_POLES):.1f} rad/s for every film; the stated "
                 f"poles sum to {sum(PAPER_POLES):.3f} rad/s. K in Pa per SI state unit times c:",
                 "", *trace_rows, "",
                 "Rows 3 and 4 of the printed K are the negatives of rows 1 and 2 (as a symmetric allocation "
                 "around the operating pressure gives) except two entries: K_32 = +4.269e8 where -4.269e8 is "
                 "expected, and K_23 = -1.228e8 against K_43 = 12.28e8; the repaired variants fix one side "
                 "or the other. Only P_s3 - P_s1 and P_s4 - P_s2 move the shaft (B has rank 2), so only the "
                 "row differences of K matter. With the repository's film, the 12 readings closest to the stated poles "
                 "(mismatch: largest pole error / 84 rad/s; sampled loops shown as s = ln(z)/T):",
                 "", *table))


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


# --- valve model, Eq. 12 ------------------------------------------------------------------------

@dataclass(frozen=True)
class ValveFigures:
    """What Eq. 12 implies (coefficients as in hb_model.valve, bar/V)."""

    dc_gain: float
    """b0 / a0 (bar/V)."""
    dc_gain_db: float
    natural_frequency: float
    """sqrt(a0) (rad/s)."""
    damping_ratio: float
    """a1 / (2 sqrt(a0)) (-)."""
    poles: NDArray[np.float64]
    zeros: NDArray[np.complex128]
    peak_gain: float
    """max |G(j w)| over w in [1e-3, 1e5] rad/s (bar/V)."""
    peak_frequency: float
    """where it is reached (rad/s)."""


def valve_figures(valve: ValveModel | None = None) -> ValveFigures:
    """Low-frequency gain, damping, natural frequency, poles and zero of the (second-order) valve model."""
    valve = valve or ValveModel()
    num, den = np.asarray(valve.numerator_bar_per_v), np.asarray(valve.denominator) / valve.denominator[0]
    b0, a1, a0 = num[-1], den[1], den[2]
    w = np.logspace(-3, 5, 4001)
    g = np.abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w))
    return ValveFigures(dc_gain=float(b0 / a0), dc_gain_db=float(20 * np.log10(abs(b0 / a0))),
                        natural_frequency=float(np.sqrt(a0)), damping_ratio=float(a1 / (2 * np.sqrt(a0))),
                        poles=np.sort(np.roots(den).real), zeros=np.roots(num).astype(complex),
                        peak_gain=float(g.max()), peak_frequency=float(w[g.argmax()]))


def claim_valve_dc_gain() -> ClaimResult:
    """Section 4.2: the low-frequency gain of Eq. 12 is 4.95 dB."""
    f = valve_figures()
    return ClaimResult(
        key="valve_dc_gain", title="valve low-frequency gain", where="Section 4.2, after Eq. 12",
        paper="4.95 dB", model=f"G(0) = b0/a0 = {f.dc_gain:.4g} bar/V = {f.dc_gain_db:.4g} dB",
        verdict=Verdict.FAILS,
        explanation=(f"The number is right but the unit is not: 4.95 is the linear gain in bar/V; in decibels it "
                     f"is {f.dc_gain_db:.2f} dB (4.95 dB would be {10 ** (4.95 / 20):.3g} bar/V)."))


def claim_valve_damping() -> ClaimResult:
    """Section 4.2: the damping ratio of Eq. 12 is 1.0 N s/m."""
    f = valve_figures()
    return ClaimResult(
        key="valve_damping", title="valve damping ratio", where="Section 4.2, after Eq. 12",
        paper="1.0 N s/m",
        model=(f"zeta = a1/(2 sqrt(a0)) = {f.damping_ratio:.4g} (dimensionless); real poles "
               f"{f.poles[0]:.4g} and {f.poles[1]:.4g} rad/s"),
        verdict=Verdict.FAILS,
        explanation=("A damping ratio has no unit, and Eq. 12's is 14, not 1: the denominator "
                     f"s^2 + 943.8 s + 1132.7 factors into (s + {-f.poles[0]:.4g})(s + {-f.poles[1]:.4g}), "
                     "two real poles (strongly overdamped)."))


def claim_valve_resonance() -> ClaimResult:
    """Section 4.2: the resonant frequency of Eq. 12 is 150 Hz."""
    f = valve_figures()
    fast_hz = -f.poles[0] / (2 * np.pi)
    return ClaimResult(
        key="valve_resonance", title="valve resonant frequency", where="Section 4.2, after Eq. 12",
        paper="150 Hz",
        model=(f"no resonance: |G| is largest at w -> 0 ({f.peak_gain:.4g} bar/V); natural frequency "
               f"sqrt(a0) = {f.natural_frequency:.4g} rad/s = {f.natural_frequency / (2 * np.pi):.3g} Hz; "
               f"fast pole {-f.poles[0]:.4g} rad/s = {fast_hz:.4g} Hz"),
        verdict=Verdict.FAILS,
        explanation=("An overdamped second-order system has no resonance peak. The 150 Hz is the corner "
                     f"frequency of the fast real pole ({fast_hz:.1f} Hz), where the gain starts to roll off; "
                     f"the natural frequency of the denominator is {f.natural_frequency / (2 * np.pi):.2f} Hz."),
        details=(f"- zero at {f.zeros[0].real:.4g} rad/s sits near the slow pole at {f.poles[1]:.4g} rad/s: "
                 "between them "
                 f"and the fast pole the gain is about b1 / {-f.poles[0]:.4g} = "
                 f"{ValveModel().numerator_bar_per_v[0] / -f.poles[0]:.3g} bar/V, so 'low-frequency gain' "
                 f"{f.dc_gain:.3g} holds only below about 0.2 Hz.",))


def claim_valve_second_order() -> ClaimResult:
    """Section 4.2: 'Equation (12) shows a second order model'."""
    v = ValveModel()
    order = len(v.denominator) - 1
    return ClaimResult(
        key="valve_order", title="the valve model is second order", where="Section 4.2, Eq. 12",
        paper="second order", model=f"denominator order {order}, numerator order {len(v.numerator_bar_per_v) - 1}, "
        f"relative degree {v.relative_degree}",
        verdict=Verdict.HOLDS if order == 2 else Verdict.FAILS,
        explanation="Two poles, one zero; strictly proper, so a pressure cannot follow a voltage step instantly.")


def claim_identification_experiment() -> ClaimResult:
    """Section 4.2, Figure 11: 0.25 Hz, 1 V sine, sampled at 1 ms; simulated and measured curves 'almost matched'."""
    v = ValveModel()
    w = 2 * np.pi * 0.25
    g = np.polyval(v.numerator_bar_per_v, 1j * w) / np.polyval(v.denominator, 1j * w)
    fast = -valve_figures(v).poles[0]
    fast_hz, fast_phase = fast / (2 * np.pi), math.degrees(math.atan(w / fast))
    return ClaimResult(
        key="identification", title="identification with a 0.25 Hz, 1 V sine at 1 kHz", where="Section 4.2, Figure 11",
        paper="0.25 Hz, 1 V sine in, pressure out, sampled every 0.001 s; fit 'almost matched'",
        model=(f"Eq. 12 predicts {abs(g):.3g} bar amplitude, phase {np.degrees(np.angle(g)):.3g} deg at 0.25 Hz; "
               f"Nyquist 500 Hz > fast pole {fast_hz:.0f} Hz"),
        verdict=Verdict.UNCHECKABLE,
        explanation=("The measured data of Figure 11 are not published, so the fit cannot be checked. The "
                     "sampling rate is adequate for the model's bandwidth. A steady sine at one frequency "
                     "fixes only a gain and a phase, two numbers, while Eq. 12 has four coefficients. The "
                     f"150 Hz pole in particular adds only {fast_phase:.3f} deg of phase at 0.25 Hz, so its "
                     "place is hardly determined by this experiment (the paper plans swept sines)."))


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


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_markdown(results: list[ClaimResult]) -> str:
    """The report: summary table, then one section per claim."""
    lines = ["# What the paper's numbers say", "",
             "Generated from the code by `python -m hb_analysis.paper_claims` (console script "
             "`paper_claims_report`); do not edit by hand. Each numeric claim of Chuang, Chen & Tu, *Active "
             "control of multi-input hydraulic journal bearing system*, checked against the repository's model "
             "(`hb_model.bearing`, `hb_model.valve`, `hb_controller.design`, the in-process loop "
             "`hb_analysis.reference`).", "",
             "| # | claim | paper | model | verdict |", "|---|---|---|---|---|"]
    lines += [f"| {i} | [{_cell(r.title)}](#{i}-{r.key.replace('_', '-')}) | {_cell(r.paper)} | {_cell(r.model)} | "
              f"**{r.verdict.value}** |" for i, r in enumerate(results, 1)]
    for i, r in enumerate(results, 1):
        lines += ["", f"<a id=\"{i}-{r.key.replace('_', '-')}\"></a>", f"## {i}. {r.title}", "",
                  f"- where: {r.where}", f"- paper: {r.paper}", f"- model: {r.model}",
                  f"- verdict: **{r.verdict.value}**", "", r.explanation]
        if r.details:
            lines += ["", *r.details]
    return "\n".join(lines) + "\n"


def render_csv(results: list[ClaimResult]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["key", "claim", "where", "paper", "model", "verdict"])
    for r in results:
        writer.writerow([r.key, r.title, r.where, r.paper, r.model, r.verdict.value])
    return buf.getvalue()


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
