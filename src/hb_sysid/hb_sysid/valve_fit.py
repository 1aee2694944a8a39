"""Continuous-time output-error identification of the valve channel (no ROS import).

The model is the paper's Eq. 12 form, G(s) = B(s)/F(s), voltage (V) in, pressure (bar)
out, F monic, ``n_poles`` poles and ``n_zeros`` zeros (default 2 and 1, as Eq. 12).
Sampled the way the rig samples it: the voltage u_k is held over [t_k, t_{k+1}) (ZOH,
``scipy.signal.cont2discrete``) and y_k is the pressure measured at t_k, so the model's
y_k depends on u_0..u_{k-1}. The system is taken to start at rest at the first measured
pressure. The output error y - y_model is minimised over the coefficients of B and F
by ``scipy.optimize.least_squares`` (MATLAB's ``oe`` minimises the same error),
started from a discrete ARX least-squares fit carried to continuous time by the matrix
logarithm. Fit is MATLAB's ``compare`` figure, 100 (1 - NRMSE); standard errors come
from the Jacobian at the optimum, s^2 (J^T J)^-1. ``h1_estimate`` is the non-parametric
frequency response S_uy / S_uu (``scipy.signal.csd``/``welch``) to check a model against.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import logm
from scipy.optimize import least_squares
from scipy.signal import BadCoefficients, coherence, cont2discrete, csd, freqs, freqz, lfilter, ss2tf, tf2ss, welch

from hb_model.valve import ValveModel


class IdentificationError(ValueError):
    """Data or orders the identification cannot work with; the message says which and why."""


def fit_percent(y: NDArray[np.float64], y_model: NDArray[np.float64]) -> float:
    """MATLAB's ``compare`` fit: 100 (1 - ||y - y_model|| / ||y - mean(y)||) (%)."""
    spread = np.linalg.norm(y - np.mean(y))
    if spread == 0.0:
        raise IdentificationError("fit_percent: the measured output is constant")
    return float(100.0 * (1.0 - np.linalg.norm(y - y_model) / spread))


def simulate(numerator: NDArray[np.float64], denominator: NDArray[np.float64], u: NDArray[np.float64],
             period: float, y0: float) -> NDArray[np.float64]:
    """Output y_k (same unit as ``numerator``/V) of G = num/den for inputs u_k held over each period.

    The system starts at rest at output ``y0``, i.e. settled at the input y0 / G(0).
    """
    num, den = np.atleast_1d(numerator), np.atleast_1d(denominator)
    dc = num[-1] / den[-1]
    u_rest = y0 / dc
    bd, ad, _ = cont2discrete((num, den), period, method="zoh")
    return y0 + lfilter(np.ravel(bd), ad, u - u_rest)


def _unpack(theta: NDArray[np.float64], n_zeros: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    return theta[:n_zeros + 1], np.concatenate([[1.0], theta[n_zeros + 1:]])


def _arx_start(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_poles: int,
               n_zeros: int) -> NDArray[np.float64]:
    """Initial coefficients: discrete ARX by least squares, mapped to continuous time."""
    n = n_poles
    k = np.arange(n, y.size)
    rows = [-y[k - i] for i in range(1, n + 1)] + [u[k - i] for i in range(1, n + 1)] + [np.ones(k.size)]
    coef, *_ = np.linalg.lstsq(np.column_stack(rows), y[k], rcond=None)
    ad = np.concatenate([[1.0], coef[:n]])
    bd = np.concatenate([[0.0], coef[n:2 * n]])
    A, B, C, D = tf2ss(bd, ad)
    Ac = np.real(logm(A)) / period
    Bc = Ac @ np.linalg.solve(A - np.eye(n), B)
    num, den = ss2tf(Ac, Bc, C, np.zeros_like(D))
    num, den = np.real(num[0]), np.real(den)
    if not (np.all(np.isfinite(den)) and np.all(np.real(np.roots(den)) < 0.0)):
        raise IdentificationError("the ARX start is unstable")
    return np.concatenate([num[-(n_zeros + 1):], den[1:] / den[0]])


@dataclass(frozen=True)
class ValveFit:
    """An identified G(s) = numerator / denominator (bar/V), with how well it fits."""

    numerator_bar_per_v: tuple[float, ...]
    denominator: tuple[float, ...]
    """monic, highest power first"""
    numerator_std: tuple[float, ...]
    denominator_std: tuple[float, ...]
    """standard errors of the coefficients (the leading 1 has none: 0)"""
    fit_percent: float
    residual_std_bar: float
    samples: int
    period: float
    fit_time_s: float
    evaluations: int

    @property
    def poles(self) -> NDArray[np.complex128]:
        return np.roots(self.denominator).astype(complex)

    @property
    def zeros(self) -> NDArray[np.complex128]:
        return np.roots(self.numerator_bar_per_v).astype(complex)

    def valve_model(self) -> ValveModel:
        """The fit as the plant's and driver's ``ValveModel`` (refuses an unstable fit)."""
        return ValveModel(numerator_bar_per_v=self.numerator_bar_per_v, denominator=self.denominator)

    def parameters_yaml(self) -> dict[str, object]:
        """The fit in the rig's parameter format: a YAML file given after rig.yaml (``/**`` section)."""
        return {"/**": {"ros__parameters": {"valve_numerator": [float(v) for v in self.numerator_bar_per_v],
                                            "valve_denominator": [float(v) for v in self.denominator]}}}

    def as_dict(self) -> dict[str, object]:
        return {"valve_numerator_bar_per_v": list(self.numerator_bar_per_v),
                "valve_denominator": list(self.denominator),
                "valve_numerator_std": list(self.numerator_std), "valve_denominator_std": list(self.denominator_std),
                "poles_rad_per_s": [str(complex(p)) if np.iscomplex(p) else float(np.real(p)) for p in self.poles],
                "zeros_rad_per_s": [str(complex(z)) if np.iscomplex(z) else float(np.real(z)) for z in self.zeros],
                "fit_percent": self.fit_percent, "residual_std_bar": self.residual_std_bar,
                "samples": self.samples, "period_s": self.period, "fit_time_s": self.fit_time_s,
                "evaluations": self.evaluations}


def fit_output_error(u: NDArray[np.float64], y: NDArray[np.float64], period: float, *, n_poles: int = 2,
                     n_zeros: int = 1, start: tuple[tuple[float, ...], tuple[float, ...]] | None = None) -> ValveFit:
    """Fit G(s) = B(s)/F(s) to voltages ``u`` (V) and pressures ``y`` (bar), one sample per ``period`` (s).

    Args:
        u, y: equal-length 1-D arrays, u_k held over [t_k, t_k+1), y_k measured at t_k.
        period: sampling period T (s).
        n_poles, n_zeros: orders of F and B (0 <= n_zeros < n_poles).
        start: (numerator, monic denominator) to start from instead of the ARX fit.

    Raises:
        IdentificationError: bad shapes or orders, too few samples, constant data, or no stable start.
    """
    u, y = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
    if u.ndim != 1 or u.shape != y.shape:
        raise IdentificationError(f"input and output must be 1-D of equal length, got {u.shape} and {y.shape}")
    if not 0 <= n_zeros < n_poles:
        raise IdentificationError(f"orders: need 0 <= zeros < poles (a valve has no feed-through), "
                                  f"got {n_poles} poles, {n_zeros} zeros")
    n_params = n_poles + n_zeros + 1
    minimum = max(10 * n_params, 100)
    if u.size < minimum:
        raise IdentificationError(f"{u.size} samples are too few for {n_params} coefficients (need >= {minimum})")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise IdentificationError("the data contain non-finite values")
    if np.ptp(u) == 0.0:
        raise IdentificationError("the input is constant: nothing excites the system")
    with warnings.catch_warnings():     # far-off trial coefficients overflow; the residual says how bad they are
        warnings.simplefilter("ignore", BadCoefficients)
        warnings.simplefilter("ignore", RuntimeWarning)
        return _fit(u, y, period, n_poles, n_zeros, n_params, start)


def _fit(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_poles: int, n_zeros: int,
         n_params: int, start: tuple[tuple[float, ...], tuple[float, ...]] | None) -> ValveFit:
    began = time.perf_counter()
    if start is None:
        theta0 = _arx_start(u, y, period, n_poles, n_zeros)
    else:
        theta0 = np.concatenate([np.asarray(start[0], float), np.asarray(start[1], float)[1:]])
        if theta0.size != n_params:
            raise IdentificationError(f"start has {theta0.size} free coefficients, the orders need {n_params}")

    def residual(theta: NDArray[np.float64]) -> NDArray[np.float64]:
        num, den = _unpack(theta, n_zeros)
        if num[-1] == 0.0 or den[-1] == 0.0:
            return np.full(y.size, 1e6)
        return simulate(num, den, u, period, y[0]) - y

    result = least_squares(residual, theta0, x_scale="jac", method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12,
                           max_nfev=200 * n_params)
    num, den = _unpack(result.x, n_zeros)
    r = result.fun
    dof = max(y.size - n_params, 1)
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.pinv(result.jac.T @ result.jac)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return ValveFit(numerator_bar_per_v=tuple(map(float, num)), denominator=tuple(map(float, den)),
                    numerator_std=tuple(map(float, std[:n_zeros + 1])),
                    denominator_std=(0.0, *map(float, std[n_zeros + 1:])),
                    fit_percent=fit_percent(y, r + y), residual_std_bar=float(np.sqrt(s2)),
                    samples=int(y.size), period=period, fit_time_s=time.perf_counter() - began,
                    evaluations=int(result.nfev))


@dataclass(frozen=True)
class FrequencyResponse:
    frequency_hz: NDArray[np.float64]
    response: NDArray[np.complex128]
    coherence: NDArray[np.float64]


def h1_estimate(u: NDArray[np.float64], y: NDArray[np.float64], period: float,
                segment: int = 4096) -> FrequencyResponse:
    """H1 = S_uy / S_uu (Welch, Hann windows of ``segment`` samples, linear detrend) and coherence."""
    n = min(segment, u.size)
    f, s_uy = csd(u, y, fs=1.0 / period, nperseg=n, detrend="linear")
    _, s_uu = welch(u, fs=1.0 / period, nperseg=n, detrend="linear")
    _, c = coherence(u, y, fs=1.0 / period, nperseg=n, detrend="linear")
    keep = (f > 0) & (s_uu > 0)
    return FrequencyResponse(f[keep], s_uy[keep] / s_uu[keep], c[keep])


def model_response(fit: ValveFit | ValveModel, frequency_hz: NDArray[np.float64],
                   period: float | None = None) -> NDArray[np.complex128]:
    """G(j 2 pi f) of a fit or a valve model (bar/V); with ``period``, the ZOH-sampled model's response.

    Sampled data (u_k held, y_k measured at t_k) carry the hold's delay, about pi f T of
    phase; the sampled model is what an H1 estimate from such data is compared with.
    """
    num, den = fit.numerator_bar_per_v, fit.denominator
    if period is None:
        _, h = freqs(num, den, worN=2.0 * np.pi * np.asarray(frequency_hz))
        return h
    bd, ad, _ = cont2discrete((num, den), period, method="zoh")
    _, h = freqz(np.ravel(bd), ad, worN=np.asarray(frequency_hz), fs=1.0 / period)
    return h
