"""Continuous-time output-error identification of the valve channel, with input delay (no ROS import).

The model is the paper's Eq. 12 form with an input delay, y = G(s) e^{-s d T} u, G(s) =
B(s)/F(s), voltage (V) in, pressure (bar) out, F monic, ``n_poles`` poles and ``n_zeros``
zeros (default 2 and 1, as Eq. 12), ``d`` a whole number of samples (MATLAB's ``nk`` is
d + 1: the hold already delays by one sample). Sampled the way the rig samples it: u_k is
held over [t_k, t_{k+1}) (ZOH, ``scipy.signal.cont2discrete``), y_k is measured at t_k,
so y_k depends on u_0..u_{k-1-d}.

``fit_output_error`` estimates, as MATLAB's ``oe``/``tfest`` with ``InitialCondition='estimate'``
and ``delayest`` do:

- the coefficients of B and F: the output error minimised (``scipy.optimize.least_squares``)
  from the better of two starts, SRIVC (``hb_sysid.srivc``) and a discrete ARX fit carried to
  continuous time;
- the initial conditions: a free response of the sampled model, solved by linear least
  squares for every trial B, F (the first d samples left out);
- the delay, unless given: output-error fits walk from the ARX choice (``valve_arx``) until
  both neighbours are worse, and the delay of the smallest loss is kept, with its 95 %
  likelihood-ratio confidence set (``DelayEstimate``);
- the coefficients' standard errors with the initial conditions estimated jointly, carried to
  poles, zeros, DC gain and frequency response to first order (``ValveFit``).

The method step by step: docs/experiments.md, "Valve identification". Fit is MATLAB's ``compare``
figure, 100 (1 - NRMSE). ``h1_estimate`` (re-exported from ``valve_frequency``) is the
non-parametric frequency response S_uy / S_uu (``scipy.signal.csd``/``welch``).
"""


from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.signal import BadCoefficients, lfilter
from scipy.stats import chi2

from hb_sysid.valve_arx import arx_delay, arx_loss, arx_start
from hb_sysid.valve_fit_result import DelayEstimate, ValveFit, model_response
from hb_sysid.valve_frequency import FrequencyResponse, h1_estimate
from hb_sysid.valve_structure import (IdentificationError, Response, fit_percent, free_responses, response, sampled,
                                      simulate)

__all__ = ["DELAY_CONFIDENCE", "LOOSE", "RECHECK", "DelayEstimate", "FrequencyResponse", "IdentificationError",
           "Response", "ValveFit", "arx_delay", "arx_loss", "arx_start", "check_data", "fit_output_error",
           "fit_percent", "free_responses", "h1_estimate", "model_response", "response", "sampled", "simulate"]

DELAY_CONFIDENCE = 0.95
LOOSE = 1e-3
"""relative tolerance of the output-error fits that only compare delays"""
RECHECK = 100.0
"""delays whose loosely fitted likelihood ratio is below this are refitted to full precision"""


def _unpack(theta: NDArray[np.float64], n_zeros: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(numerator, monic denominator), highest power first, of the free coefficients
    ``theta`` = [numerator (n_zeros + 1)..., denominator[1:]...]."""
    return theta[:n_zeros + 1], np.concatenate([[1.0], theta[n_zeros + 1:]])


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
                     start: tuple[tuple[float, ...], tuple[float, ...]] | None = None,
                     measured: NDArray[np.bool_] | None = None) -> ValveFit:
    """Fit G(s) e^{-s d T} = B(s)/F(s) e^{-s d T} to voltages ``u`` (V) and pressures ``y`` (bar).

    Args:
        u, y: equal-length 1-D arrays, u_k held over [t_k, t_k+1), y_k measured at t_k.
        period: sampling period T (s).
        n_poles, n_zeros: orders of F and B (0 <= n_zeros < n_poles).
        delay: input delay d in samples beyond the hold's one; None: estimated over 0..``max_delay``.
        start: (numerator, monic denominator) to start from instead of SRIVC and ARX.
        measured: (N, bool) the samples of ``y`` that were measured (None: all). The others (filled in where
            a loaded host published no sample) count in no loss; the inputs must be right at every sample.
            The starts (SRIVC, ARX) use every sample: only the optimised loss is restricted.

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
        return _fit(u, y, period, n_poles, n_zeros, delay, max_delay, start,
                    None if measured is None else np.asarray(measured, dtype=bool))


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
                  tolerance: float = 1e-12, measured: NDArray[np.bool_] | None = None) -> _Candidate:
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
    scored = [(_start_loss(u, y, period, n_zeros, delay, theta0, measured), name, theta0) for name, theta0 in starts]
    _, name, theta0 = min(scored, key=lambda s: s[0])
    return _optimise(u, y, period, n_zeros, delay, theta0, name, tolerance, measured)


def _start_loss(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_zeros: int, delay: int,
                theta: NDArray[np.float64], measured: NDArray[np.bool_] | None = None) -> float:
    num, den = _unpack(theta, n_zeros)
    try:
        r = response(num, den, u, y, period, delay, measured).residual
    except (np.linalg.LinAlgError, ValueError):
        return np.inf
    loss = float(r @ r)
    return loss if np.isfinite(loss) else np.inf


def _optimise(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_zeros: int, delay: int,
              theta0: NDArray[np.float64], name: str, tolerance: float = 1e-12,
              measured: NDArray[np.bool_] | None = None) -> _Candidate:
    n = y.size - delay if measured is None else int(np.count_nonzero(measured[delay:]))
    bad = np.full(n, 1e6)

    def residual(theta: NDArray[np.float64]) -> NDArray[np.float64]:
        num, den = _unpack(theta, n_zeros)
        if num[-1] == 0.0 or den[-1] == 0.0 or not np.all(np.isfinite(theta)):
            return bad
        try:
            r = response(num, den, u, y, period, delay, measured).residual
        except (np.linalg.LinAlgError, ValueError):     # a trial far off: non-finite sampled model
            return bad
        return r if np.all(np.isfinite(r)) else bad

    result = least_squares(residual, theta0, x_scale="jac", method="trf", xtol=tolerance, ftol=tolerance,
                           gtol=tolerance, max_nfev=100 * theta0.size)
    r = result.fun
    return _Candidate(result.x, float(r @ r) / n, n, int(result.nfev + result.njev * theta0.size), name)


def _covariance(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_zeros: int, delay: int,
                theta: NDArray[np.float64], s2: float,
                measured: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
    """s^2 (J^T P J)^-1, J the Jacobian of the model output (central differences), P the projection off the
    initial-condition directions: the coefficients' covariance with the initial conditions estimated jointly."""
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
    basis = free_responses(ad, n).T
    if measured is not None:        # only the measured samples carry information
        rows = measured[delay:delay + n]
        J, basis = J[rows], basis[rows]
    q, _ = np.linalg.qr(basis)
    Jp = J - q @ (q.T @ J)
    return np.asarray(s2 * np.linalg.pinv(Jp.T @ Jp), dtype=float)


def _fit(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_poles: int, n_zeros: int,
         delay: int | None, max_delay: int, start: tuple[tuple[float, ...], tuple[float, ...]] | None,
         measured: NDArray[np.bool_] | None = None) -> ValveFit:
    began = time.perf_counter()
    if delay is not None:
        best = _fit_at_delay(u, y, period, n_poles, n_zeros, delay, start, measured=measured)
        estimate = DelayEstimate(delay, period, given=True, losses={delay: best.loss})
        chosen, evaluations = best, best.evaluations
    else:
        arx_choice, _ = arx_delay(u, y, n_poles, max_delay)
        tried: dict[int, _Candidate] = {}
        d = arx_choice
        while True:     # walk downhill from the ARX choice until both neighbours are worse (loose fits)
            for c in (d - 1, d, d + 1):
                if 0 <= c <= max_delay and c not in tried:
                    tried[c] = _fit_at_delay(u, y, period, n_poles, n_zeros, c, start, LOOSE, measured)
            best_d = min(tried, key=lambda k: tried[k].loss)
            if best_d == d:
                break
            d = best_d
        # the best one, and every one close to it, to full precision (a loose loss only bounds the optimum)
        for c, cand in list(tried.items()):
            if c == d or cand.samples * np.log(cand.loss / tried[d].loss) < RECHECK:
                tried[c] = _optimise(u, y, period, n_zeros, c, cand.theta, cand.start, measured=measured)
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
    cov = _covariance(u, y, period, n_zeros, estimate.samples, theta, s2, measured)
    num, den = _unpack(theta, n_zeros)
    resp = response(num, den, u, y, period, estimate.samples, measured)
    return ValveFit(numerator_bar_per_v=tuple(map(float, num)), denominator=tuple(map(float, den)),
                    covariance=tuple(tuple(map(float, row)) for row in cov), delay=estimate,
                    fit_percent=resp.fit_percent, loss_bar2=chosen.loss, residual_std_bar=float(np.sqrt(s2)),
                    samples=int(y.size), period=period, fit_time_s=time.perf_counter() - began,
                    evaluations=evaluations, start=chosen.start)
