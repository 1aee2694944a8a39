"""The paper's valve model, Eq. 12, and its identification: the claims about them (no ROS import)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from hb_model.valve import ValveModel
from numpy.typing import NDArray

from hb_analysis.paper_claim_result import ClaimResult, Verdict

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
