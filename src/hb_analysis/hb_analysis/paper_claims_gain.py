"""Eq. 11 of the paper: its gain matrix K under every plausible reading of its units (no ROS import).

The readings (``gain_readings``), the film-free pole-sum test (``trace_scale``) and the
claim that K places the stated poles (``claim_published_gain``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from hb_controller.design import PAPER_POLES
from hb_model.bearing import EFFECTIVE_AREA, PAPER_OPEN_LOOP_POLES, PRESSURE_RATIO, BearingModel, bearing_model
from hb_model.sampling import zoh
from hb_model.units import PA_PER_BAR
from numpy.typing import NDArray

from hb_analysis.paper_claim_result import PAPER_PERIOD, ClaimResult, Verdict, poles_text

PAPER_GAIN_MATRIX = 1.0e8 * np.array([
    [-3.73, 4.269, 4.375, 1.875],
    [4.375, 1.875, -1.228, 4.269],
    [3.73, 4.269, -4.375, -1.875],
    [-4.375, -1.875, 12.28, -4.269],
])
"""K of Eq. 11 exactly as printed (units not stated). Rows: u_1..u_4; columns: x_1..x_4."""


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
              f"{'u = -Kx' if r.sign > 0 else 'u = +Kx'} | {r.domain} | {poles_text(r.poles)} | {r.mismatch:.3g} |"
              for r in readings[:12]]
    return ClaimResult(
        key="published_gain", title="Eq. 11's K places the stated poles", where="Section 4.1, Eq. 11",
        paper="K = 1e8 x [...] gives closed-loop poles -84, -84.001, -84.002, -84.003 rad/s",
        model=(f"no reading of {len(readings)} does; best ({best.variant}, K in {best.pressure_unit} per "
               f"{best.length_unit}, {best.domain}): {poles_text(best.poles)} rad/s; "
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
