"""Continuous-time output-error identification of the valve channel, with input delay (no ROS import).

The model is the paper's Eq. 12 form with an input delay, y = G(s) e^{-s d T} u, G(s) =
B(s)/F(s), voltage (V) in, pressure (bar) out, F monic, ``n_poles`` poles and ``n_zeros``
zeros (default 2 and 1, as Eq. 12), ``d`` a whole number of samples (MATLAB's ``nk`` is
d + 1: the hold already delays by one sample). Sampled the way the rig samples it: u_k is
held over [t_k, t_{k+1}) (ZOH, ``scipy.signal.cont2discrete``), y_k is measured at t_k,
so y_k depends on u_0..u_{k-1-d}.

What is estimated, and how (MATLAB's ``oe``/``tfest`` with ``InitialCondition='estimate'``
and ``delayest``; CONTSID's SRIVC as the start):

- **Initial conditions.** The first d samples, which depend on inputs before the record,
  are left out; from sample d on, the model's output is the ZOH response to u plus a
  free response of the sampled model, an element of the n-dimensional space spanned by
  the impulse responses of 1/F(q) started at samples 0..n-1 (the same space as
  C Phi^k x0 over all initial states x0: a documented equivalent of estimating x0).
  Its n coefficients are solved by linear least squares for every trial B, F (variable
  projection), so the fit is anchored at no single noisy sample.
- **Coefficients.** ``scipy.optimize.least_squares`` minimises the output error over
  B and F (what MATLAB's ``oe`` minimises), from the better of two starts: SRIVC
  (``hb_sysid.srivc``) and a discrete ARX fit carried to continuous time by the matrix
  logarithm.
- **Delay.** Given, or searched: ARX losses over 0..``max_delay`` (as ``delayest``)
  pick a candidate, the output-error fit is run there and at both neighbours, and the
  delay of the smallest loss is kept. Its uncertainty is a likelihood-ratio confidence
  set: every delay whose loss exceeds the best by less than chi^2_1(95 %) = 3.84 in
  N ln(V_d / V_best) (one integer: the delay is determined by the data).
- **Standard errors.** s^2 (J^T P J)^-1 with J the Jacobian of the model output
  w.r.t. the coefficients (central differences) and P the projection off the
  initial-condition directions: the covariance of the coefficients with the initial
  conditions estimated jointly. Poles, zeros, DC gain and the frequency response get
  theirs from it by first-order propagation.

Fit is MATLAB's ``compare`` figure, 100 (1 - NRMSE). ``h1_estimate`` is the
non-parametric frequency response S_uy / S_uu (``scipy.signal.csd``/``welch``).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import logm
from scipy.optimize import least_squares
from scipy.signal import BadCoefficients, coherence, cont2discrete, csd, freqs, freqz, lfilter, ss2tf, tf2ss, welch
from scipy.stats import chi2

from hb_model.valve import ValveModel

DELAY_CONFIDENCE = 0.95
LOOSE = 1e-3
"""relative tolerance of the output-error fits that only compare delays"""
RECHECK = 100.0
"""delays whose loosely fitted likelihood ratio is below this are refitted to full precision"""


class IdentificationError(ValueError):
    """Data or orders the identification cannot work with; the message says which and why."""


def fit_percent(y: NDArray[np.float64], y_model: NDArray[np.float64]) -> float:
    """MATLAB's ``compare`` fit: 100 (1 - ||y - y_model|| / ||y - mean(y)||) (%)."""
    spread = np.linalg.norm(y - np.mean(y))
    if spread == 0.0:
        raise IdentificationError("fit_percent: the measured output is constant")
    return float(100.0 * (1.0 - np.linalg.norm(y - y_model) / spread))


def sampled(numerator: NDArray[np.float64], denominator: NDArray[np.float64],
            period: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(b, a) of the ZOH-sampled G (``lfilter`` form, b[0] = 0 for a strictly proper G)."""
    bd, ad, _ = cont2discrete((np.atleast_1d(numerator), np.atleast_1d(denominator)), period, method="zoh")
    return np.ravel(bd), np.asarray(ad, dtype=float)


def free_responses(ad: NDArray[np.float64], samples: int) -> NDArray[np.float64]:
    """(n, samples) basis of the sampled model's free responses: 1/F(q) impulse responses started at 0..n-1."""
    n = ad.size - 1
    impulse = np.zeros(samples)
    impulse[0] = 1.0
    h = lfilter([1.0], ad, impulse)
    basis = np.zeros((n, samples))
    for i in range(n):
        basis[i, i:] = h[:samples - i]
    return basis


def simulate(numerator: NDArray[np.float64], denominator: NDArray[np.float64], u: NDArray[np.float64],
             period: float, y0: float) -> NDArray[np.float64]:
    """Output y_k of G = num/den (no delay) for inputs u_k held over each period, at rest at ``y0``.

    "At rest at y0": settled at the input y0 / G(0) before the record starts.
    """
    num, den = np.atleast_1d(numerator), np.atleast_1d(denominator)
    u_rest = y0 / (num[-1] / den[-1])
    bd, ad = sampled(num, den, period)
    return y0 + lfilter(bd, ad, u - u_rest)


@dataclass(frozen=True)
class Response:
    """A model's output on a record, initial conditions estimated: y_k for k = delay .. N-1."""

    y_model: NDArray[np.float64]
    y: NDArray[np.float64]
    """the measured samples it is compared with (the record without its first ``delay`` samples)"""
    initial: NDArray[np.float64]
    """coefficients of the free-response basis (``free_responses``)"""

    @property
    def residual(self) -> NDArray[np.float64]:
        return self.y - self.y_model

    @property
    def fit_percent(self) -> float:
        return fit_percent(self.y, self.y_model)


def response(numerator: NDArray[np.float64], denominator: NDArray[np.float64], u: NDArray[np.float64],
             y: NDArray[np.float64], period: float, delay: int) -> Response:
    """The model's best output on (u, y): forced response plus the least-squares free response.

    This is MATLAB's ``compare`` with ``InitialCondition='estimate'``: the coefficients
    stay as given, only the initial state is fitted to this record.
    """
    bd, ad = sampled(np.asarray(numerator, float), np.asarray(denominator, float), period)
    n = y.size - delay
    forced = lfilter(bd, ad, u[:n])
    target = y[delay:]
    basis = free_responses(ad, n)
    if not (np.all(np.isfinite(forced)) and np.all(np.isfinite(basis))):
        raise IdentificationError("the model's response is not finite (an unstable trial)")
    gram = basis @ basis.T                      # normal equations of the n-row basis, equilibrated
    if not np.all(np.isfinite(gram)):           # a finite but growing free response overflows its square
        raise IdentificationError("the model's response is not finite (an unstable trial)")
    scale = np.sqrt(np.diag(gram))
    scale[scale == 0.0] = 1.0
    initial, *_ = np.linalg.lstsq(gram / np.outer(scale, scale), (basis @ (target - forced)) / scale, rcond=1e-12)
    initial = initial / scale
    return Response(forced + initial @ basis, target, initial)


def _unpack(theta: NDArray[np.float64], n_zeros: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    return theta[:n_zeros + 1], np.concatenate([[1.0], theta[n_zeros + 1:]])


def arx_loss(u: NDArray[np.float64], y: NDArray[np.float64], n: int, delay: int,
             skip: int) -> tuple[float, NDArray[np.float64]]:
    """Mean squared equation error and coefficients of the ARX model y_k + sum a_i y_k-i = sum b_i u_k-i-delay + c.

    Rows k = ``skip`` .. N-1 (``skip`` >= n + delay, the same for every delay compared).
    """
    k = np.arange(skip, y.size)
    rows = ([-y[k - i] for i in range(1, n + 1)] + [u[k - i - delay] for i in range(1, n + 1)]
            + [np.ones(k.size)])
    phi = np.column_stack(rows)
    coef, *_ = np.linalg.lstsq(phi, y[k], rcond=None)
    e = y[k] - phi @ coef
    return float(e @ e) / k.size, np.asarray(coef, dtype=float)


def arx_delay(u: NDArray[np.float64], y: NDArray[np.float64], n: int, max_delay: int) -> tuple[int, list[float]]:
    """The delay (samples) of the smallest ARX loss over 0..``max_delay`` (MATLAB's ``delayest``), and the losses."""
    losses = [arx_loss(u, y, n, d, n + max_delay)[0] for d in range(max_delay + 1)]
    return int(np.argmin(losses)), losses


def arx_start(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_poles: int, n_zeros: int,
              delay: int) -> NDArray[np.float64]:
    """Coefficients [b..., a...] from a discrete ARX fit at ``delay``, mapped to continuous time.

    Raises:
        IdentificationError: the ARX model maps to no stable continuous one.
    """
    n = n_poles
    _, coef = arx_loss(u, y, n, delay, n + delay)
    ad = np.concatenate([[1.0], coef[:n]])
    bd = np.concatenate([[0.0], coef[n:2 * n]])
    A, B, C, D = tf2ss(bd, ad)
    Ac = np.real(logm(A)) / period
    Bc = Ac @ np.linalg.solve(A - np.eye(n), B)
    num, den = ss2tf(Ac, Bc, C, np.zeros_like(D))
    num, den = np.real(num[0]), np.real(den)
    if not (np.all(np.isfinite(den)) and np.all(np.isfinite(num)) and np.all(np.real(np.roots(den)) < 0.0)):
        raise IdentificationError("the ARX start is unstable")
    return np.concatenate([num[-(n_zeros + 1):], den[1:] / den[0]])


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


def check_data(u: NDArray[np.float64], y: NDArray[np.float64], n_poles: int, n_zeros: int,
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The data as float arrays, refused when no fit of these orders can use them.

    Raises:
        IdentificationError: bad shapes or orders, too few samples, non-finite or constant data.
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
    return u, y


def fit_output_error(u: NDArray[np.float64], y: NDArray[np.float64], period: float, *, n_poles: int = 2,
                     n_zeros: int = 1, delay: int | None = None, max_delay: int = 20,
                     start: tuple[tuple[float, ...], tuple[float, ...]] | None = None) -> ValveFit:
    """Fit G(s) e^{-s d T} = B(s)/F(s) e^{-s d T} to voltages ``u`` (V) and pressures ``y`` (bar).

    Args:
        u, y: equal-length 1-D arrays, u_k held over [t_k, t_k+1), y_k measured at t_k.
        period: sampling period T (s).
        n_poles, n_zeros: orders of F and B (0 <= n_zeros < n_poles).
        delay: input delay d in samples beyond the hold's one; None: estimated over 0..``max_delay``.
        start: (numerator, monic denominator) to start from instead of SRIVC and ARX.

    Raises:
        IdentificationError: bad shapes or orders, too few samples, constant data, or no stable start.
    """
    u, y = check_data(u, y, n_poles, n_zeros)
    if delay is not None and not 0 <= delay < u.size // 2:
        raise IdentificationError(f"delay must be 0..{u.size // 2 - 1} samples, got {delay}")
    if not 0 <= max_delay < u.size // 2:
        raise IdentificationError(f"max_delay must be 0..{u.size // 2 - 1} samples, got {max_delay}")
    with warnings.catch_warnings():     # far-off trial coefficients overflow; the residual says how bad they are
        warnings.simplefilter("ignore", BadCoefficients)
        warnings.simplefilter("ignore", RuntimeWarning)
        return _fit(u, y, period, n_poles, n_zeros, delay, max_delay, start)


@dataclass(frozen=True)
class _Candidate:
    theta: NDArray[np.float64]
    loss: float
    """mean squared output error (bar^2)"""
    samples: int
    evaluations: int
    start: str


def _fit_at_delay(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_poles: int, n_zeros: int,
                  delay: int, start: tuple[tuple[float, ...], tuple[float, ...]] | None,
                  tolerance: float = 1e-12) -> _Candidate:
    from hb_sysid.srivc import srivc
    n_params = n_poles + n_zeros + 1
    starts: list[tuple[str, NDArray[np.float64]]] = []
    if start is not None:
        theta0 = np.concatenate([np.asarray(start[0], float), np.asarray(start[1], float)[1:]])
        if theta0.size != n_params:
            raise IdentificationError(f"start has {theta0.size} free coefficients, the orders need {n_params}")
        starts.append(("given", theta0))
    else:
        arx: NDArray[np.float64] | None = None
        try:
            arx = arx_start(u, y, period, n_poles, n_zeros, delay)
            starts.append(("arx", arx))
        except (IdentificationError, np.linalg.LinAlgError, ValueError):
            pass
        try:
            den0 = None if arx is None else np.concatenate([[1.0], arx[n_zeros + 1:]])
            num, den = srivc(u, y, period, n_poles, n_zeros, delay, den0)
            starts.insert(0, ("srivc", np.concatenate([num, den[1:]])))
        except (IdentificationError, np.linalg.LinAlgError, ValueError):
            pass
        if not starts:
            raise IdentificationError(f"no stable start (SRIVC and ARX both failed) at delay {delay}")
    # several starts, each judged by its output error; the best one is optimised
    scored = [(_start_loss(u, y, period, n_zeros, delay, theta0), name, theta0) for name, theta0 in starts]
    _, name, theta0 = min(scored, key=lambda s: s[0])
    return _optimise(u, y, period, n_zeros, delay, theta0, name, tolerance)


def _start_loss(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_zeros: int, delay: int,
                theta: NDArray[np.float64]) -> float:
    num, den = _unpack(theta, n_zeros)
    try:
        r = response(num, den, u, y, period, delay).residual
    except (np.linalg.LinAlgError, ValueError):
        return np.inf
    loss = float(r @ r)
    return loss if np.isfinite(loss) else np.inf


def _optimise(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_zeros: int, delay: int,
              theta0: NDArray[np.float64], name: str, tolerance: float = 1e-12) -> _Candidate:
    n = y.size - delay
    bad = np.full(n, 1e6)

    def residual(theta: NDArray[np.float64]) -> NDArray[np.float64]:
        num, den = _unpack(theta, n_zeros)
        if num[-1] == 0.0 or den[-1] == 0.0 or not np.all(np.isfinite(theta)):
            return bad
        try:
            r = response(num, den, u, y, period, delay).residual
        except (np.linalg.LinAlgError, ValueError):     # a trial far off: non-finite sampled model
            return bad
        return r if np.all(np.isfinite(r)) else bad

    result = least_squares(residual, theta0, x_scale="jac", method="trf", xtol=tolerance, ftol=tolerance,
                           gtol=tolerance, max_nfev=100 * theta0.size)
    r = result.fun
    return _Candidate(result.x, float(r @ r) / n, n, int(result.nfev + result.njev * theta0.size), name)


def _covariance(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_zeros: int, delay: int,
                theta: NDArray[np.float64], s2: float) -> NDArray[np.float64]:
    """s^2 (J^T P J)^-1: coefficients with the initial conditions estimated jointly (see the module doc)."""
    num, den = _unpack(theta, n_zeros)
    fixed = response(num, den, u, y, period, delay)
    n = fixed.y.size

    def output(th: NDArray[np.float64]) -> NDArray[np.float64]:
        b, a = _unpack(th, n_zeros)
        bd, ad = sampled(b, a, period)
        return lfilter(bd, ad, u[:n]) + fixed.initial @ free_responses(ad, n)

    J = np.empty((n, theta.size))
    for i in range(theta.size):
        h = 1e-6 * max(abs(theta[i]), 1e-3)
        up, down = theta.copy(), theta.copy()
        up[i] += h
        down[i] -= h
        J[:, i] = (output(up) - output(down)) / (2 * h)
    _, ad = sampled(num, den, period)
    q, _ = np.linalg.qr(free_responses(ad, n).T)
    Jp = J - q @ (q.T @ J)
    return np.asarray(s2 * np.linalg.pinv(Jp.T @ Jp), dtype=float)


def _fit(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_poles: int, n_zeros: int,
         delay: int | None, max_delay: int, start: tuple[tuple[float, ...], tuple[float, ...]] | None) -> ValveFit:
    began = time.perf_counter()
    if delay is not None:
        best = _fit_at_delay(u, y, period, n_poles, n_zeros, delay, start)
        estimate = DelayEstimate(delay, period, given=True, losses={delay: best.loss})
        chosen, evaluations = best, best.evaluations
    else:
        arx_choice, _ = arx_delay(u, y, n_poles, max_delay)
        tried: dict[int, _Candidate] = {}
        d = arx_choice
        while True:     # walk downhill from the ARX choice until both neighbours are worse (loose fits)
            for c in (d - 1, d, d + 1):
                if 0 <= c <= max_delay and c not in tried:
                    tried[c] = _fit_at_delay(u, y, period, n_poles, n_zeros, c, start, LOOSE)
            best_d = min(tried, key=lambda k: tried[k].loss)
            if best_d == d:
                break
            d = best_d
        # the best one, and every one close to it, to full precision (a loose loss only bounds the optimum)
        for c, cand in list(tried.items()):
            if c == d or cand.samples * np.log(cand.loss / tried[d].loss) < RECHECK:
                tried[c] = _optimise(u, y, period, n_zeros, c, cand.theta, cand.start)
        d = min(tried, key=lambda k: tried[k].loss)
        chosen = tried[d]
        evaluations = sum(c.evaluations for c in tried.values())
        # likelihood ratio on a common sample count (the record without the largest delay tried)
        stat = {k: float(min(c.samples, chosen.samples) * np.log(c.loss / chosen.loss)) for k, c in tried.items()}
        limit = float(chi2.ppf(DELAY_CONFIDENCE, 1))
        estimate = DelayEstimate(d, period, given=False, losses={k: c.loss for k, c in sorted(tried.items())},
                                 arx_choice=arx_choice,
                                 confidence_set=tuple(sorted(k for k, s in stat.items() if s < limit)),
                                 statistic=dict(sorted(stat.items())))
    theta = chosen.theta
    dof = max(chosen.samples - theta.size - n_poles, 1)
    s2 = chosen.loss * chosen.samples / dof
    cov = _covariance(u, y, period, n_zeros, estimate.samples, theta, s2)
    num, den = _unpack(theta, n_zeros)
    resp = response(num, den, u, y, period, estimate.samples)
    return ValveFit(numerator_bar_per_v=tuple(map(float, num)), denominator=tuple(map(float, den)),
                    covariance=tuple(tuple(map(float, row)) for row in cov), delay=estimate,
                    fit_percent=resp.fit_percent, loss_bar2=chosen.loss, residual_std_bar=float(np.sqrt(s2)),
                    samples=int(y.size), period=period, fit_time_s=time.perf_counter() - began,
                    evaluations=evaluations, start=chosen.start)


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
