"""What the valve fit returns: the identified model, its delay estimate and their uncertainty (no ROS import).

``ValveFit`` (coefficients, covariance, poles, zeros, DC gain and frequency response with
standard errors), ``DelayEstimate`` (the delay and its confidence set) and
``model_response`` (G(j 2 pi f) of a fit or a valve model). See ``hb_sysid.valve_fit``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.signal import freqs, freqz

from hb_model.valve import ValveModel
from hb_sysid.valve_structure import sampled

@dataclass(frozen=True)
class DelayEstimate:
    """The input delay in samples (beyond the hold's one) and how sure the data are of it."""

    samples: int
    period: float
    given: bool
    """True: the user gave it; nothing below was estimated"""
    losses: dict[int, float] = field(default_factory=dict)
    """output-error loss (mean squared error, bar^2) per delay tried"""
    arx_choice: int | None = None
    confidence_set: tuple[int, ...] = ()
    """delays not rejected at 95 % by the likelihood-ratio test (N ln(V_d/V_best) < 3.84)"""
    statistic: dict[int, float] = field(default_factory=dict)
    """N ln(V_d / V_best) per delay tried"""

    @property
    def seconds(self) -> float:
        return self.samples * self.period

    @property
    def determined(self) -> bool:
        return self.given or self.confidence_set == (self.samples,)

    def as_dict(self) -> dict[str, object]:
        return {"samples": self.samples, "seconds": self.seconds, "given": self.given,
                "arx_choice": self.arx_choice, "confidence_set_95": list(self.confidence_set),
                "oe_loss_bar2": {str(k): v for k, v in self.losses.items()},
                "likelihood_ratio": {str(k): v for k, v in self.statistic.items()}}


def _roots_with_std(coefficients: NDArray[np.float64], cov: NDArray[np.float64],
                    monic: bool) -> tuple[NDArray[np.complex128], NDArray[np.float64], NDArray[np.float64]]:
    """Roots of a polynomial and the standard errors of their real and imaginary parts.

    First order: dp = -(sum_k dc_k p^(n-k)) / c'(p), over the free coefficients (all but
    the leading 1 when ``monic``), whose covariance is ``cov``.
    """
    c = np.asarray(coefficients, float)
    roots = np.roots(c).astype(complex)
    if roots.size == 0:
        return roots, np.zeros(0), np.zeros(0)
    dc = np.polyder(c)
    powers = np.arange(c.size - 1, -1, -1)[1:] if monic else np.arange(c.size - 1, -1, -1)
    re_std, im_std = np.empty(roots.size), np.empty(roots.size)
    for i, p in enumerate(roots):
        g = -(p ** powers) / np.polyval(dc, p)
        re_std[i] = np.sqrt(max(float(np.real(g) @ cov @ np.real(g)), 0.0))
        im_std[i] = np.sqrt(max(float(np.imag(g) @ cov @ np.imag(g)), 0.0))
    return roots, re_std, im_std


def _complex_list(values: NDArray[np.complex128]) -> list[object]:
    return [str(complex(v)) if np.iscomplex(v) else float(np.real(v)) for v in values]


@dataclass(frozen=True)
class ValveFit:
    """An identified G(s) e^{-s d T} = numerator / denominator (bar/V) with delay, uncertainty and fit."""

    numerator_bar_per_v: tuple[float, ...]
    denominator: tuple[float, ...]
    """monic, highest power first"""
    covariance: tuple[tuple[float, ...], ...]
    """of the free coefficients [numerator..., denominator[1:]...], initial conditions estimated jointly"""
    delay: DelayEstimate
    fit_percent: float
    """on the estimation data"""
    loss_bar2: float
    """mean squared output error on the estimation data (bar^2)"""
    residual_std_bar: float
    samples: int
    period: float
    fit_time_s: float
    evaluations: int
    start: str
    """which start the accepted optimum came from: 'srivc' or 'arx'"""

    @property
    def n_zeros(self) -> int:
        return len(self.numerator_bar_per_v) - 1

    @property
    def n_poles(self) -> int:
        return len(self.denominator) - 1

    @property
    def theta(self) -> NDArray[np.float64]:
        return np.array([*self.numerator_bar_per_v, *self.denominator[1:]])

    @property
    def cov(self) -> NDArray[np.float64]:
        return np.array(self.covariance)

    @property
    def theta_std(self) -> NDArray[np.float64]:
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))

    @property
    def numerator_std(self) -> tuple[float, ...]:
        return tuple(map(float, self.theta_std[:self.n_zeros + 1]))

    @property
    def denominator_std(self) -> tuple[float, ...]:
        """standard errors of the denominator (the leading 1 has none: 0)"""
        return (0.0, *map(float, self.theta_std[self.n_zeros + 1:]))

    @property
    def relative_std(self) -> NDArray[np.float64]:
        """standard error / |value| of every free coefficient (inf for a zero coefficient)"""
        with np.errstate(divide="ignore"):
            return self.theta_std / np.abs(self.theta)

    def poles_with_std(self) -> tuple[NDArray[np.complex128], NDArray[np.float64], NDArray[np.float64]]:
        m = self.n_zeros + 1
        return _roots_with_std(np.array(self.denominator), self.cov[m:, m:], monic=True)

    def zeros_with_std(self) -> tuple[NDArray[np.complex128], NDArray[np.float64], NDArray[np.float64]]:
        m = self.n_zeros + 1
        return _roots_with_std(np.array(self.numerator_bar_per_v), self.cov[:m, :m], monic=False)

    @property
    def poles(self) -> NDArray[np.complex128]:
        return np.roots(self.denominator).astype(complex)

    @property
    def zeros(self) -> NDArray[np.complex128]:
        return np.roots(self.numerator_bar_per_v).astype(complex)

    @property
    def dc_gain_bar_per_v(self) -> float:
        return self.numerator_bar_per_v[-1] / self.denominator[-1]

    @property
    def dc_gain_std(self) -> float:
        m = self.n_zeros + 1
        g = np.zeros(self.theta.size)
        g[m - 1] = 1.0 / self.denominator[-1]
        g[-1] = -self.numerator_bar_per_v[-1] / self.denominator[-1] ** 2
        return float(np.sqrt(max(float(g @ self.cov @ g), 0.0)))

    def frequency_response(self, frequency_hz: NDArray[np.float64], sampled_model: bool = True,
                           ) -> tuple[NDArray[np.complex128], NDArray[np.float64], NDArray[np.float64]]:
        """G(j 2 pi f) with its delay (bar/V), and the standard errors of ln|G| and of the phase (rad).

        ``sampled_model``: the ZOH-sampled model (what an H1 estimate from sampled data
        shows); else the continuous G(s) e^{-s d T}. The errors propagate the coefficient
        covariance to first order, d ln G = (dB / B - dF / F), evaluated on the continuous G.
        """
        f = np.asarray(frequency_hz, float)
        h = model_response(self, f, self.period if sampled_model else None)
        s = 2j * np.pi * f
        num, den = np.array(self.numerator_bar_per_v), np.array(self.denominator)
        B, F = np.polyval(num, s), np.polyval(den, s)
        grads = [s ** (self.n_zeros - k) / B for k in range(self.n_zeros + 1)]
        grads += [-(s ** (self.n_poles - k)) / F for k in range(1, self.n_poles + 1)]
        g = np.array(grads)                                   # (parameters, frequencies)
        cov = self.cov
        mag_std = np.sqrt(np.clip(np.einsum("if,ij,jf->f", g.real, cov, g.real), 0.0, None))
        phase_std = np.sqrt(np.clip(np.einsum("if,ij,jf->f", g.imag, cov, g.imag), 0.0, None))
        return h, mag_std, phase_std

    def valve_model(self) -> ValveModel:
        """The fit as the plant's and driver's ``ValveModel`` (refuses an unstable fit)."""
        return ValveModel(numerator_bar_per_v=self.numerator_bar_per_v, denominator=self.denominator)

    def parameters_yaml(self) -> dict[str, object]:
        """The fit in the rig's parameter format: a YAML file given after rig.yaml (``/**`` section)."""
        return {"/**": {"ros__parameters": {"valve_numerator": [float(v) for v in self.numerator_bar_per_v],
                                            "valve_denominator": [float(v) for v in self.denominator]}}}

    def as_dict(self) -> dict[str, object]:
        poles, p_re, p_im = self.poles_with_std()
        zeros, z_re, z_im = self.zeros_with_std()
        return {"valve_numerator_bar_per_v": list(self.numerator_bar_per_v),
                "valve_denominator": list(self.denominator),
                "valve_numerator_std": list(self.numerator_std), "valve_denominator_std": list(self.denominator_std),
                "relative_std": [float(v) for v in self.relative_std],
                "poles_rad_per_s": _complex_list(poles), "poles_std_real": list(map(float, p_re)),
                "poles_std_imag": list(map(float, p_im)),
                "zeros_rad_per_s": _complex_list(zeros), "zeros_std_real": list(map(float, z_re)),
                "zeros_std_imag": list(map(float, z_im)),
                "dc_gain_bar_per_v": self.dc_gain_bar_per_v, "dc_gain_std": self.dc_gain_std,
                "delay": self.delay.as_dict(),
                "fit_percent_estimation": self.fit_percent, "loss_bar2": self.loss_bar2,
                "residual_std_bar": self.residual_std_bar,
                "samples": self.samples, "period_s": self.period, "fit_time_s": self.fit_time_s,
                "evaluations": self.evaluations, "start": self.start}


def model_response(fit: ValveFit | ValveModel, frequency_hz: NDArray[np.float64],
                   period: float | None = None) -> NDArray[np.complex128]:
    """G(j 2 pi f) of a fit (with its delay) or a valve model (bar/V); with ``period``, the ZOH-sampled response.

    Sampled data (u_k held, y_k measured at t_k) carry the hold's delay, about pi f T of
    phase; the sampled model is what an H1 estimate from such data is compared with.
    """
    f = np.asarray(frequency_hz, float)
    num, den = fit.numerator_bar_per_v, fit.denominator
    delay_s = fit.delay.seconds if isinstance(fit, ValveFit) else 0.0
    if period is None:
        _, h = freqs(num, den, worN=2.0 * np.pi * f)
    else:
        bd, ad = sampled(np.array(num), np.array(den), period)
        _, h = freqz(bd, ad, worN=f, fs=1.0 / period)
    return h * np.exp(-2j * np.pi * f * delay_s)
