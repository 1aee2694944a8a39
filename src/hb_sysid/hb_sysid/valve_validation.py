"""Validation of an identified valve model: residuals, excited band, acceptance, order selection (no ROS import).

What MATLAB's System Identification Toolbox offers around ``oe``, for ``ValveFit``:

- ``residual_analysis``: as ``resid``. The normalised autocorrelation of the residuals
  e (lags 0..M) and their cross-correlation with the input u (lags -M..M; a positive
  lag tau pairs u_k with e_k+tau, so correlation there means input effects the model
  missed), with 99 % bounds: +-z / sqrt(N) for the autocorrelation (white e), and
  +-z sqrt(sum_k rho_u(k) rho_e(k)) / sqrt(N) for the cross-correlation (independent u
  and e, whatever their colour).
- ``excited_band``: where the input carries power (Hann periodogram at least 1 % of its
  peak), to judge poles against.
- ``assess``: the reasons not to accept a model: validation fit below ``min_fit``,
  a coefficient with a relative standard error above ``max_relative_std``, a pole more
  than ``band_factor`` times outside the excited band, an estimated delay of which one
  sample is less than ``min_delay_phase`` of phase at the band's top (the data cannot
  tell it from a fast pole), an unstable model.
- ``order_table``: as ``selstruc``/``aic`` over 1-3 poles and 0-2 zeros, each with its
  own delay: the fit on estimation and validation data and Akaike's criterion
  AIC = N ln(V) + 2 p (V the mean squared output error, p the coefficients plus the
  initial conditions plus the delay).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import correlate, periodogram
from scipy.stats import norm

from hb_model.errors import ParameterError
from hb_sysid.valve_fit import IdentificationError, Response, ValveFit, fit_output_error, response


@dataclass(frozen=True)
class ResidualAnalysis:
    """Correlation of the residuals with themselves and with the input, with confidence bounds."""

    lags: NDArray[np.int64]
    """0..M"""
    autocorrelation: NDArray[np.float64]
    auto_bound: float
    cross_lags: NDArray[np.int64]
    """-M..M"""
    cross_correlation: NDArray[np.float64]
    cross_bound: float
    confidence: float

    @property
    def auto_outside(self) -> int:
        """lags 1..M whose autocorrelation leaves the bounds"""
        return int(np.sum(np.abs(self.autocorrelation[1:]) > self.auto_bound))

    @property
    def cross_outside(self) -> int:
        return int(np.sum(np.abs(self.cross_correlation) > self.cross_bound))

    def as_dict(self) -> dict[str, object]:
        return {"confidence": self.confidence, "max_lag": int(self.lags[-1]),
                "autocorrelation_bound": self.auto_bound,
                "autocorrelation_max_abs_lag_ge_1": float(np.max(np.abs(self.autocorrelation[1:]))),
                "autocorrelation_lags_outside": self.auto_outside,
                "cross_correlation_bound": self.cross_bound,
                "cross_correlation_max_abs": float(np.max(np.abs(self.cross_correlation))),
                "cross_correlation_lags_outside": self.cross_outside,
                "autocorrelation": [float(v) for v in self.autocorrelation],
                "cross_correlation": [float(v) for v in self.cross_correlation]}


def residual_analysis(u: NDArray[np.float64], e: NDArray[np.float64], max_lag: int = 25,
                      confidence: float = 0.99) -> ResidualAnalysis:
    """``resid``: correlations of residuals ``e`` and input ``u`` (aligned sample by sample)."""
    u = np.asarray(u, float) - np.mean(u)
    e = np.asarray(e, float) - np.mean(e)
    n = e.size
    if n <= 2 * max_lag or not np.any(e) or not np.any(u):
        raise IdentificationError(f"residual analysis needs more than {2 * max_lag} samples and non-zero signals")
    full_e = correlate(e, e, mode="full", method="fft") / (e @ e)
    full_u = correlate(u, u, mode="full", method="fft") / (u @ u)
    mid = n - 1
    auto = full_e[mid:mid + max_lag + 1]
    # correlate(e, u)[mid + tau] = sum_k e_k+tau u_k
    cross = correlate(e, u, mode="full", method="fft")[mid - max_lag:mid + max_lag + 1] / np.sqrt((e @ e) * (u @ u))
    z = float(norm.ppf(0.5 + confidence / 2))
    rho = full_u[mid - max_lag:mid + max_lag + 1] * full_e[mid - max_lag:mid + max_lag + 1]
    return ResidualAnalysis(np.arange(max_lag + 1), auto, z / np.sqrt(n), np.arange(-max_lag, max_lag + 1),
                            cross, float(z * np.sqrt(max(rho.sum(), 0.0)) / np.sqrt(n)), confidence)


def excited_band(u: NDArray[np.float64], period: float, level: float = 0.01) -> tuple[float, float]:
    """(lowest, highest) frequency (Hz) where the input's periodogram is at least ``level`` of its peak."""
    f, p = periodogram(np.asarray(u, float), fs=1.0 / period, window="hann", detrend="linear")
    f, p = f[1:], p[1:]
    if not np.any(p > 0):
        raise IdentificationError("the input carries no power")
    on = f[p >= level * p.max()]
    return float(on[0]), float(on[-1])


@dataclass(frozen=True)
class Thresholds:
    """When a model is not accepted (its YAML not written without an explicit accept)."""

    min_fit: float = 70.0
    """%, on the validation data"""
    max_relative_std: float = 0.1
    """largest standard error / |value| of any coefficient"""
    band_factor: float = 10.0
    """a pole beyond band_factor x the highest excited frequency (or below the lowest / band_factor)"""
    min_delay_phase: float = 0.1
    """rad: an estimated delay is not determined when one sample is less phase than this at the band's top"""


def assess(fit: ValveFit, validation_fit: float, band: tuple[float, float],
           thresholds: Thresholds = Thresholds()) -> list[str]:
    """The reasons (one line each) not to accept ``fit``; empty: accepted."""
    reasons: list[str] = []
    if validation_fit < thresholds.min_fit:
        reasons.append(f"fit on the validation data {validation_fit:.1f} % is below {thresholds.min_fit:g} %")
    names = [f"b{fit.n_zeros - i}" for i in range(fit.n_zeros + 1)] + [f"a{fit.n_poles - i}"
                                                                        for i in range(1, fit.n_poles + 1)]
    for name, value, rel in zip(names, fit.theta, fit.relative_std, strict=True):
        if not rel <= thresholds.max_relative_std:
            reasons.append(f"{name} = {value:.4g} is not determined by the data: relative standard error "
                           f"{rel:.2g} > {thresholds.max_relative_std:g}")
    low, high = band
    for p in fit.poles:
        f = abs(p) / (2 * np.pi)
        if f > thresholds.band_factor * high or f < low / thresholds.band_factor:
            reasons.append(f"pole {complex(p):.4g} rad/s ({f:.3g} Hz) is far outside the excited band "
                           f"{low:.3g}-{high:.3g} Hz")
    phase = 2 * np.pi * high * fit.period
    if not fit.delay.given and phase < thresholds.min_delay_phase:
        reasons.append(f"the delay ({fit.delay.samples} samples) is not determined by the data: one sample is "
                       f"{np.degrees(phase):.2g} deg of phase at the top of the excited band ({high:.3g} Hz); "
                       f"excite faster or give --delay")
    try:
        fit.valve_model()
    except ParameterError as err:
        reasons.append(f"the model cannot be used by the rig: {err}")
    return reasons


@dataclass(frozen=True)
class OrderRow:
    n_poles: int
    n_zeros: int
    delay: int
    fit_estimation: float
    fit_validation: float
    aic: float
    max_relative_std: float

    def as_dict(self) -> dict[str, object]:
        return dict(self.__dict__)


def validation_response(fit: ValveFit, u: NDArray[np.float64], y: NDArray[np.float64],
                        measured: NDArray[np.bool_] | None = None) -> Response:
    """The fitted model on other data (``compare``: coefficients fixed, initial conditions estimated;
    ``measured``: the samples of ``y`` measured, None: all)."""
    return response(np.array(fit.numerator_bar_per_v), np.array(fit.denominator), u, y, fit.period,
                    fit.delay.samples, measured)


ORDERS = ((1, 0), (2, 0), (2, 1), (3, 0), (3, 1), (3, 2))


def order_table(u_est: NDArray[np.float64], y_est: NDArray[np.float64], u_val: NDArray[np.float64],
                y_val: NDArray[np.float64], period: float, *, delay: int | None = None, max_delay: int = 20,
                orders: tuple[tuple[int, int], ...] = ORDERS) -> list[OrderRow]:
    """One output-error fit per (poles, zeros), with its own delay (or the given one), judged on validation data."""
    rows = []
    for n_poles, n_zeros in orders:
        try:
            fit = fit_output_error(u_est, y_est, period, n_poles=n_poles, n_zeros=n_zeros, delay=delay,
                                   max_delay=max_delay)
        except IdentificationError:
            continue
        v = validation_response(fit, u_val, y_val)
        n = fit.samples - fit.delay.samples
        p = fit.theta.size + n_poles + (0 if delay is not None else 1)
        aic = n * np.log(fit.loss_bar2) + 2 * p
        rows.append(OrderRow(n_poles, n_zeros, fit.delay.samples, fit.fit_percent, v.fit_percent, float(aic),
                             float(np.max(fit.relative_std))))
    return rows
