"""Valve identification from a bag: the data, the fit and its validation, the figures (no ROS import).

``identify`` splits a record into estimation and validation data (or takes a second
record for validation), fits the output-error model with its delay on the first,
judges it on the second (fit, residual analysis, excited band: ``valve_validation``)
and, when asked, tabulates other orders. ``identification_metrics`` is what
``identification.json`` holds; the paper's Eq. 12 enters only with ``eq12=True``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from hb_model.units import PA_PER_BAR
from hb_model.valve import PAPER_DENOMINATOR, PAPER_NUMERATOR_BAR_PER_V, ValveModel
from numpy.typing import NDArray

from hb_bag.bag import PRESSURE, VOLTAGE, Series, unique_by_stamp
from hb_sysid.valve_fit import IdentificationError, Response, ValveFit, fit_output_error, h1_estimate, model_response
from hb_sysid.valve_validation import (OrderRow, ResidualAnalysis, Thresholds, assess, excited_band, order_table,
                                       residual_analysis, validation_response)

DEFAULT_VALIDATION_FRACTION = 0.3
"""the last 30 % of a record validate the model fitted on the first 70 % (unless a second record is given)"""


@dataclass(frozen=True)
class ValveData:
    """Paired samples of one valve channel: t (s), u (V), y (bar); ``measured``: which y were measured (None:
    all; the others were filled in and count in no loss)."""

    t: NDArray[np.float64]
    u: NDArray[np.float64]
    y: NDArray[np.float64]
    measured: NDArray[np.bool_] | None = None

    @property
    def period(self) -> float:
        return float(np.median(np.diff(self.t)))

    def part(self, begin: int, end: int) -> ValveData:
        return ValveData(self.t[begin:end], self.u[begin:end], self.y[begin:end],
                         None if self.measured is None else self.measured[begin:end])

    def about(self, u0: float, y0: float) -> ValveData:
        """The deviations from an operating point (``u0`` V, ``y0`` bar). A rig's valve is calibrated so that
        its safe voltage holds the bias pressure: about that point p - p_bias = G (v - v_safe) whatever G's DC
        gain, where the absolute samples would tie the fitted DC gain to p_bias / v_safe."""
        return ValveData(self.t, self.u - u0, self.y - y0, self.measured)


def valve_data(series: dict[str, Series], *, input_topic: str = VOLTAGE, input_channel: int = 3,
               output_topic: str = PRESSURE, output_channel: int = 3) -> ValveData:
    """Input and output samples with equal stamps; channels count from 1 (paper: valve/sensor 3).

    Raises:
        IdentificationError: a topic is missing, a channel does not exist, or the stamps do not pair.
    """
    for topic in (input_topic, output_topic):
        if topic not in series:
            raise IdentificationError(f"the bag has no topic {topic} (it has {sorted(series)})")
    u_s, y_s = unique_by_stamp(series[input_topic]), unique_by_stamp(series[output_topic])
    for topic, s, ch in ((input_topic, u_s, input_channel), (output_topic, y_s, output_channel)):
        if not 1 <= ch <= s.values.shape[1]:
            raise IdentificationError(f"{topic} has channels 1..{s.values.shape[1]}, not {ch}")
    stamps, iu, iy = np.intersect1d(u_s.stamp, y_s.stamp, return_indices=True)
    if stamps.size < 2:
        raise IdentificationError(f"{input_topic} and {output_topic} share {stamps.size} stamps: nothing to pair")
    y = y_s.values[iy, output_channel - 1]
    if output_topic == PRESSURE or "pressure" in output_topic:
        y = y / PA_PER_BAR
    return ValveData(stamps, u_s.values[iu, input_channel - 1], y)


@dataclass(frozen=True)
class Settings:
    """How to identify: orders, delay, validation data, acceptance, order table."""

    n_poles: int = 2
    n_zeros: int = 1
    delay: int | None = None
    """samples beyond the hold's one; None: estimated over 0..max_delay"""
    max_delay: int = 20
    validation_fraction: float = DEFAULT_VALIDATION_FRACTION
    """0: no validation data (the estimation data are reused, and the report says so)"""
    thresholds: Thresholds = field(default_factory=Thresholds)
    order_table: bool = False


@dataclass(frozen=True)
class ValveIdentification:
    """A fitted valve model with everything that says whether to trust it."""

    data: ValveData
    """the whole record the estimation data come from"""
    estimation: ValveData
    validation: ValveData
    validation_source: str
    fit: ValveFit
    checked: Response
    """the model on the validation data (initial conditions estimated there)"""
    residuals: ResidualAnalysis
    band_hz: tuple[float, float]
    reasons: tuple[str, ...]
    thresholds: Thresholds
    orders: tuple[OrderRow, ...] = ()

    @property
    def accepted(self) -> bool:
        return not self.reasons

    @property
    def validation_fit(self) -> float:
        return self.checked.fit_percent


def split(data: ValveData, fraction: float) -> tuple[ValveData, ValveData, str]:
    """(estimation, validation, description): the last ``fraction`` of the record validates.

    Raises:
        IdentificationError: ``fraction`` outside [0, 0.9].
    """
    if not 0.0 <= fraction <= 0.9:
        raise IdentificationError(f"validation fraction must be in [0, 0.9], got {fraction}")
    if fraction == 0.0:
        return data, data, "the estimation data (no independent validation data)"
    cut = round(data.t.size * (1.0 - fraction))
    return (data.part(0, cut), data.part(cut, data.t.size),
            f"the last {100 * fraction:g} % of the record ({data.t[cut] - data.t[0]:.3g} s on)")


def identify(data: ValveData, settings: Settings = Settings(),
             validation: ValveData | None = None) -> ValveIdentification:
    """Fit on the estimation data, check on the validation data (``validation``, or the record's end).

    Raises:
        IdentificationError: the data or settings cannot be used; the message says why.
    """
    if validation is None:
        estimation, validation, source = split(data, settings.validation_fraction)
    else:
        estimation, source = data, "the second record"
    fit = fit_output_error(estimation.u, estimation.y, estimation.period, n_poles=settings.n_poles,
                           n_zeros=settings.n_zeros, delay=settings.delay, max_delay=settings.max_delay,
                           measured=estimation.measured)
    if validation.t.size <= fit.delay.samples + 2 * 25:
        raise IdentificationError(f"the validation data ({validation.t.size} samples) are too short")
    checked = validation_response(fit, validation.u, validation.y, validation.measured)
    residuals = residual_analysis(validation.u[:checked.y.size], checked.residual)
    band = excited_band(estimation.u, estimation.period)
    reasons = assess(fit, checked.fit_percent, band, settings.thresholds)
    orders: tuple[OrderRow, ...] = ()
    if settings.order_table:
        orders = tuple(order_table(estimation.u, estimation.y, validation.u, validation.y, estimation.period,
                                   delay=settings.delay, max_delay=settings.max_delay))
    return ValveIdentification(data, estimation, validation, source, fit, checked, residuals, band, tuple(reasons),
                               settings.thresholds, orders)


def relative_errors(fit: ValveFit, reference: ValveModel = ValveModel()) -> dict[str, list[float]] | None:
    """Coefficient-wise (fit - reference) / reference, when the orders agree."""
    ref_num, ref_den = np.asarray(reference.numerator_bar_per_v), np.asarray(reference.denominator)
    if len(fit.numerator_bar_per_v) != ref_num.size or len(fit.denominator) != ref_den.size:
        return None
    return {"valve_numerator": list(map(float, (np.asarray(fit.numerator_bar_per_v) - ref_num) / ref_num)),
            "valve_denominator": list(map(float, (np.asarray(fit.denominator[1:]) - ref_den[1:]) / ref_den[1:]))}


def identification_metrics(ident: ValveIdentification, eq12: bool = False) -> dict[str, Any]:
    """What ``identification.json`` holds; the comparison with the paper's Eq. 12 only with ``eq12``."""
    data = ident.data
    m: dict[str, Any] = {"fit": ident.fit.as_dict(), "accepted": ident.accepted, "reasons": list(ident.reasons),
                         "thresholds": dict(ident.thresholds.__dict__),
                         "validation": {"data": ident.validation_source, "samples": int(ident.checked.y.size),
                                        "fit_percent": ident.validation_fit,
                                        "residual_std_bar": float(np.std(ident.checked.residual))},
                         "residual_analysis": ident.residuals.as_dict(),
                         "excited_band_hz": list(ident.band_hz),
                         "estimation_samples": int(ident.estimation.t.size)}
    if ident.orders:
        m["order_table"] = [r.as_dict() for r in ident.orders]
    if eq12:
        m["eq12_reference"] = {"valve_numerator": list(PAPER_NUMERATOR_BAR_PER_V),
                               "valve_denominator": list(PAPER_DENOMINATOR)}
        rel = relative_errors(ident.fit)
        if rel is not None:
            m["relative_error_vs_eq12"] = rel
            m["max_abs_relative_error_vs_eq12"] = float(max(abs(v) for vs in rel.values() for v in vs))
    m["input_v"] = {"min": float(data.u.min()), "max": float(data.u.max())}
    m["output_bar"] = {"min": float(data.y.min()), "max": float(data.y.max())}
    m["duration_s"] = float(data.t[-1] - data.t[0])
    return m


def write_parameters(fit: ValveFit, path: Path) -> None:
    """The rig's parameter YAML (give it after rig.yaml to the plant and the valve driver)."""
    fit.valve_model()   # refuses a fit the nodes would refuse
    path.write_text(f"# identified valve model G(s) (bar/V), hb_sysid identify_valve; input delay "
                    f"{fit.delay.samples} samples beyond the hold (not a rig parameter)\n"
                    + yaml.safe_dump(fit.parameters_yaml(), sort_keys=False))


def zoom_window(data: ValveData, transitions: int = 40) -> tuple[int, int]:
    """(begin, end) samples of a window with about ``transitions`` input crossings of its mean."""
    s = np.sign(data.u - np.mean(data.u))
    changes = np.count_nonzero(np.diff(s[s != 0]))
    rate = changes / max(data.t.size, 1)           # per sample
    length = data.t.size if rate == 0 else int(np.clip(transitions / rate, 50, data.t.size))
    return 0, min(length, data.t.size)


def plot_figure11(ident: ValveIdentification, path: Path, title: str = "") -> None:
    """The paper's Figure 11, readable for any signal: the whole record (left) and a zoomed window (right).

    Measured pressure and the model's (``compare``: initial conditions estimated on the
    record); the validation part is shaded; the window is at the start of the validation data.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    data, fit = ident.data, ident.fit
    whole = validation_response(fit, data.u, data.y)
    t_model = data.t[fit.delay.samples:]
    v0 = ident.validation.t[0]
    begin = int(np.searchsorted(data.t, v0))
    _, length = zoom_window(ident.validation)
    end = min(begin + length, data.t.size)
    fig, ax = plt.subplots(2, 2, figsize=(12, 6), sharex="col", gridspec_kw={"width_ratios": [3, 2]})
    for col, (a, b) in enumerate(((0, data.t.size), (begin, end))):
        lw = 0.4 if col == 0 else 1.2
        ax[0, col].plot(data.t[a:b], data.u[a:b], "g-", lw=lw, label="u: valve voltage")
        ax[1, col].plot(data.t[a:b], data.y[a:b], "b-", lw=lw, label="y: measured pressure")
        ma, mb = max(a - fit.delay.samples, 0), max(b - fit.delay.samples, 0)
        ax[1, col].plot(t_model[ma:mb], whole.y_model[ma:mb], "r--", lw=lw,
                        label=f"model (validation fit {ident.validation_fit:.2f} %)")
        for r in range(2):
            if ident.validation is not ident.estimation and col == 0:
                ax[r, col].axvspan(v0, data.t[-1], color="0.9", zorder=0,
                                   label="validation data" if r == 0 else None)
            ax[r, col].grid(True, alpha=0.3)
        ax[1, col].set_xlabel("time (s)")
    ax[0, 0].set_ylabel("voltage (V)")
    ax[1, 0].set_ylabel("pressure (bar)")
    ax[0, 0].set_title("whole record")
    ax[0, 1].set_title(f"zoom: {data.t[begin]:.3g}-{data.t[end - 1]:.3g} s")
    ax[0, 0].legend(fontsize="small", loc="upper right")
    ax[1, 1].legend(fontsize="small", loc="upper right")
    fig.suptitle("Figure 11: identification" + (f" - {title}" if title else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_bode(ident: ValveIdentification, path: Path, *, eq12: bool = False, min_coherence: float = 0.8,
              sigmas: float = 3.0) -> None:
    """H1 estimate of the data (where coherent) against the model with a +-``sigmas`` band; Eq. 12 only if asked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    data, fit = ident.estimation, ident.fit
    h1 = h1_estimate(data.u - data.u.mean(), data.y - data.y.mean(), data.period)
    good = h1.coherence >= min_coherence
    f = np.logspace(np.log10(max(h1.frequency_hz[0], 1e-3)), np.log10(0.5 / data.period), 400)
    h, mag_std, phase_std = fit.frequency_response(f)
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    mag = 20 * np.log10(np.abs(h))
    ph = np.degrees(np.unwrap(np.angle(h)))
    db = 20 / np.log(10)
    ax[0].fill_between(f, mag - sigmas * db * mag_std, mag + sigmas * db * mag_std, color="r", alpha=0.25,
                       label=f"+-{sigmas:g} standard errors (covariance)")
    ax[1].fill_between(f, ph - sigmas * np.degrees(phase_std), ph + sigmas * np.degrees(phase_std), color="r",
                       alpha=0.25)
    ax[0].semilogx(f, mag, "r-", zorder=3, label=f"model, ZOH-sampled, delay {fit.delay.samples} samples")
    ax[1].semilogx(f, ph, "r-", zorder=3)
    hc = model_response(fit, f)
    ax[0].semilogx(f, 20 * np.log10(np.abs(hc)), "m--", lw=0.8, label="model, continuous")
    ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(hc))), "m--", lw=0.8)
    if eq12:
        he = model_response(ValveModel(), f, data.period)
        ax[0].semilogx(f, 20 * np.log10(np.abs(he)), "k:", label="Eq. 12, ZOH-sampled")
        ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(he))), "k:")
    h1_phase = np.degrees(np.angle(h1.response))
    ref = np.interp(h1.frequency_hz, f, ph)
    h1_phase = h1_phase + 360.0 * np.round((ref - h1_phase) / 360.0)       # on the model's branch
    ax[0].semilogx(h1.frequency_hz[good], 20 * np.log10(np.abs(h1.response[good])), "b.", ms=1.5,
                   label=f"H1 from data (coherence >= {min_coherence:g})")
    ax[1].semilogx(h1.frequency_hz[good], h1_phase[good], "b.", ms=1.5)
    lo, hi = ident.band_hz
    for a in ax:
        a.axvspan(lo, hi, color="g", alpha=0.05, zorder=0)
        a.grid(True, which="both", alpha=0.3)
    ax[0].set_ylabel("|G| (dB, bar/V)")
    ax[1].set_ylabel("phase (deg)")
    ax[1].set_xlabel("frequency (Hz)  (green: excited band)")
    ax[0].legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_residuals(ident: ValveIdentification, path: Path) -> None:
    """``resid``: autocorrelation of the validation residuals and their cross-correlation with the input."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    r = ident.residuals
    fig, ax = plt.subplots(2, 1, figsize=(8, 6))
    ax[0].stem(r.lags, r.autocorrelation, basefmt=" ")
    ax[0].axhspan(-r.auto_bound, r.auto_bound, color="b", alpha=0.15,
                  label=f"{100 * r.confidence:g} % bound, white residuals")
    ax[0].set_title(f"autocorrelation of the residuals ({r.auto_outside} of {r.lags[-1]} lags >= 1 outside)")
    ax[0].set_xlabel("lag (samples)")
    ax[1].stem(r.cross_lags, r.cross_correlation, basefmt=" ")
    ax[1].axhspan(-r.cross_bound, r.cross_bound, color="b", alpha=0.15,
                  label=f"{100 * r.confidence:g} % bound, independent of the input")
    ax[1].set_title(f"cross-correlation input -> residuals ({r.cross_outside} of {r.cross_lags.size} lags outside)")
    ax[1].set_xlabel("lag (samples; > 0: input leads)")
    for a in ax:
        a.legend(fontsize="small")
        a.grid(True, alpha=0.3)
    fig.suptitle(f"residual analysis on {ident.validation_source}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
