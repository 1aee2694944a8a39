"""The commissioning report's figures, one PNG each, from what the stages measured (no ROS import).

Each function writes one figure and returns nothing; the stage lists the file among its outcome's files and
the report (``commissioning_report``) shows it in the stage's section:

- stage 2: ``plot_valve`` (Bode with the band of the factors' standard errors) and ``plot_valve_residuals``
  (the validation window: measured beside the fitted valve's output, and the residual);
- stage 4: ``plot_film`` (the eight coefficients with +-2 standard errors beside the rig's nominal film);
- stage 5: ``plot_margins`` (every candidate's disk margins and median step peak beside the criteria);
- stage 7: ``plot_step`` (eccentricity, valve voltages and recess pressures of each design's step, with the
  band and the peak stage 5 predicted).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from hb_analysis.redesign import CandidateFigures
from hb_analysis.robustness import REQUIREMENT, Requirement
from hb_bag.bag import LOAD, PRESSURE, STATE, VOLTAGE, Series, unique_by_stamp
from hb_model.bearing import SETTLING_BAND
from hb_model.units import PA_PER_BAR
from hb_model.valve import ValveModel, perturbed_valve
from hb_sysid.valve_factors import FactorFit
from hb_sysid.valve_fit_result import model_response
from hb_sysid.valve_frequency import h1_estimate
from hb_sysid.valve_report import ValveData
from hb_sysid.valve_structure import Response

__all__ = ["plot_film", "plot_margins", "plot_step", "plot_valve", "plot_valve_residuals"]

UM = 1e6
"""um per m (the figures' displacement unit)"""
RESIDUAL_ZOOM = 0.4
"""s of the validation window drawn sample by sample (the residual is drawn over all of it)"""


def _pyplot() -> Any:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig: Any, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    _pyplot().close(fig)


def plot_valve(path: Path, k: int, fit: FactorFit, reference: ValveModel, data: ValveData) -> None:
    """Bode plot of valve ``k``: the H1 estimate from the window (coherence above 0.8), the fitted valve with
    its band (+-2 SE on each factor, drawn), and the rig's model."""
    plt = _pyplot()
    h1 = h1_estimate(data.u, data.y, data.period)
    good = h1.coherence > 0.8
    f = np.logspace(-1, np.log10(0.5 / data.period), 200)
    fig, (mag, phase) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    rng = np.random.default_rng(0)
    for draw in rng.standard_normal((30, len(fit.factors))):
        x = np.maximum(np.array(fit.factors) + 2.0 * np.clip(draw, -1, 1) * np.array(fit.std), 1e-3)
        h = model_response(perturbed_valve(reference, float(x[0]), tuple(map(float, x[1:]))), f, data.period)
        mag.semilogx(f, 20 * np.log10(np.abs(h)), color="0.85", lw=0.8)
        phase.semilogx(f, np.degrees(np.unwrap(np.angle(h))), color="0.85", lw=0.8)
    for model, style, label in ((fit.model, "-", "fitted"), (reference, "--", "rig's model (Eq. 12)")):
        h = model_response(model, f, data.period)
        mag.semilogx(f, 20 * np.log10(np.abs(h)), style, label=label)
        phase.semilogx(f, np.degrees(np.unwrap(np.angle(h))), style)
    mag.semilogx(h1.frequency_hz[good], 20 * np.log10(np.abs(h1.response[good])), ".", ms=2, label="H1 estimate")
    phase.semilogx(h1.frequency_hz[good], np.degrees(np.unwrap(np.angle(h1.response[good]))), ".", ms=2)
    mag.set_ylabel("|G| (dB bar/V)")
    phase.set_ylabel("phase (deg)")
    phase.set_xlabel("frequency (Hz)")
    mag.set_title(f"valve {k}: gain x{fit.gain:.3f}, poles x{fit.poles[0]:.3f} / x{fit.poles[1]:.3f}, "
                  f"delay {fit.delay}")
    mag.legend(fontsize=8)
    _save(fig, path)


def plot_valve_residuals(path: Path, k: int, validation: Response, period: float) -> None:
    """Valve ``k``'s validation window: the first RESIDUAL_ZOOM s measured beside the fitted valve's output,
    and the residual over the whole window with +-2 of its standard deviations (samples a late host filled
    in count in neither and are not drawn)."""
    plt = _pyplot()
    measured = np.ones(validation.y.size, bool) if validation.measured is None else validation.measured
    t = np.arange(validation.y.size) * period
    residual = validation.y - validation.y_model
    std = float(np.std(residual[measured]))
    zoom = measured & (t < RESIDUAL_ZOOM)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5))
    top.plot(t[zoom], validation.y[zoom], ".", ms=3, label="measured")
    top.plot(t[t < RESIDUAL_ZOOM], validation.y_model[t < RESIDUAL_ZOOM], "-", lw=1, label="fitted valve")
    top.set_ylabel("pressure about the bias (bar)")
    top.set_title(f"valve {k}: validation window, fit {validation.fit_percent:.1f} %")
    top.legend(fontsize=8)
    bottom.plot(t[measured], residual[measured], ".", ms=1, color="0.3")
    for level in (-2 * std, 2 * std):
        bottom.axhline(level, color="C3", lw=0.8)
    bottom.set_ylabel("residual (bar)")
    bottom.set_xlabel("time in the validation window (s)")
    bottom.set_title(f"residual: std {std * 1e3:.2f} mbar (lines: +-2 std)", fontsize=9)
    _save(fig, path)


def plot_film(path: Path, theta: Sequence[float], std: Sequence[float], nominal: Sequence[float],
              trusted: bool) -> None:
    """The film's eight coefficients (K_xx..K_yy N/m, C_xx..C_yy N s/m) with +-2 standard errors, beside the
    rig's nominal film; the title says whether the fit is trusted for a design.

    Raises:
        ValueError: ``theta``, ``std`` or ``nominal`` is not eight values.
    """
    theta, std, nominal = (np.asarray(v, float) for v in (theta, std, nominal))
    if not theta.shape == std.shape == nominal.shape == (8,):
        raise ValueError(f"theta, std and nominal must be 8 values each (K then C), got shapes {theta.shape}, "
                         f"{std.shape}, {nominal.shape}")
    plt = _pyplot()
    names = ("xx", "xy", "yx", "yy")
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    for ax, part, unit in ((axes[0], slice(0, 4), "K (N/m)"), (axes[1], slice(4, 8), "C (N s/m)")):
        x = np.arange(4)
        ax.errorbar(x, theta[part], yerr=2 * std[part], fmt="o", capsize=4, label="identified +-2 SE")
        ax.plot(x, nominal[part], "x", ms=8, label="rig's nominal film")
        ax.set_xticks(x, [f"{unit[0]}_{n}" for n in names])
        ax.set_ylabel(unit)
        ax.axhline(0.0, color="0.8", lw=0.8)
    axes[0].legend(fontsize=8)
    fig.suptitle("film in closed loop" + ("" if trusted else " (reported, not trusted for a design)"))
    _save(fig, path)


def plot_margins(path: Path, candidates: Sequence[CandidateFigures], chosen: str,
                 req: Requirement = REQUIREMENT) -> None:
    """Each candidate's disk gain and phase margins (on the identified plant at the measured delay) and median
    step peak over the set, beside the criteria; passing candidates solid, the chosen one named."""
    plt = _pyplot()
    names = [c.name for c in candidates]
    passes = [c.passes for c in candidates]
    x = np.arange(len(names))
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    rows = ((axes[0], [c.disk_margin[1] for c in candidates], "disk gain margin (dB)", req.gain_margin_db),
            (axes[1], [c.disk_margin[2] for c in candidates], "disk phase margin (deg)", req.phase_margin_deg),
            (axes[2], [c.peak_median_um for c in candidates], "median step peak (um)", None))
    for ax, values, label, limit in rows:
        finite = np.where(np.isfinite(values), values, 0.0)
        ax.bar(x, finite, color=["C0" if p else "0.75" for p in passes])
        if limit is not None:
            ax.axhline(limit, color="C3", lw=1, label=f"criterion {limit:g}")
            ax.legend(fontsize=8)
        ax.set_ylabel(label, fontsize=9)
    axes[2].set_xticks(x, [n + (" (chosen)" if n == chosen else "") for n in names], rotation=30, ha="right",
                       fontsize=8)
    axes[0].set_title("candidates over the set around the identified plant (grey: misses a criterion)")
    _save(fig, path)


def plot_step(path: Path, runs: Mapping[str, Mapping[str, Series]], magnitude: float,
              predicted_peak: float | None) -> None:
    """The paper's step of each design in ``runs`` (name -> its bag's series), on the time since its load
    came on: eccentricity with SETTLING_BAND and the peak stage 5 predicted, valve voltages, recess
    pressures."""
    plt = _pyplot()
    fig, (ecc, volts, press) = plt.subplots(3, 1, sharex=True, figsize=(8, 8))
    span = 0.0
    for i, (name, series) in enumerate(runs.items()):
        load = unique_by_stamp(series[LOAD])
        loaded = np.flatnonzero(load.values[:, 0] > magnitude / 2.0)
        on = float(load.stamp[loaded[0]])
        span = max(span, float(load.stamp[loaded[-1]]) - on)
        state = unique_by_stamp(series[STATE])
        ecc.plot(state.stamp - on, np.hypot(state.values[:, 0], state.values[:, 2]) * UM, f"C{i}", lw=1,
                 label=name)
        for topic, ax, scale in ((VOLTAGE, volts, 1.0), (PRESSURE, press, 1.0 / PA_PER_BAR)):
            if topic in series:
                s = unique_by_stamp(series[topic])
                for j in range(4):
                    ax.plot(s.stamp - on, s.values[:, j] * scale, f"C{i}", lw=0.8, alpha=0.4 + 0.15 * j,
                            label=name if j == 0 else None)
    ecc.axhline(SETTLING_BAND * UM, color="0.5", ls="--", lw=0.8, label=f"{SETTLING_BAND * UM:g} um band")
    if predicted_peak is not None and np.isfinite(predicted_peak):
        ecc.axhline(predicted_peak * UM, color="C3", ls=":", lw=1, label="peak predicted (stage 5)")
    ecc.set_xlim(-0.1, span + 0.3)          # the step and its settling after each edge
    ecc.set_ylabel("eccentricity (um)")
    ecc.legend(fontsize=8)
    volts.set_ylabel("valve voltages (V)")
    volts.legend(fontsize=8)
    press.set_ylabel("recess pressures (bar)")
    press.set_xlabel("time since the load came on (s)")
    ecc.set_title(f"the paper's step, {magnitude:g} N")
    _save(fig, path)
