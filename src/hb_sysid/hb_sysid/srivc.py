"""SRIVC: the simplified refined instrumental-variable method for continuous-time models (no ROS import).

The start of the valve's output-error fit (``hb_sysid.valve_fit``), as in CONTSID's
``srivc`` (Young & Jakeman 1980; Garnier & Wang, *Identification of Continuous-time
Models from Sampled Data*, 2008, ch. 4). With the current denominator F_j, every signal
is passed through the prefilters s^i / F_j(s), i = 0..n; the filtered output's highest
derivative is regressed on its lower ones and on the filtered input, with the
auxiliary model's output x = B_j/F_j u (noise-free) as instrument for the output
terms; the solution gives F_{j+1}, B_{j+1}. At convergence the estimate is the
optimal instrumental-variable estimate for an output-error model with white noise,
consistent, and close to the output-error optimum, so the least-squares search that
follows starts near it rather than in a distant local optimum.

Sampling: the input is held over each period, so its prefiltered samples are exact
(ZOH discretisation of s^i / F, i <= zeros < poles); the output is prefiltered with the
first-order-hold discretisation (linear between samples). Both signals are taken as
deviations from their first samples; the record's start (the system at rest at an
unknown input, or not at rest) enters the filtered equation as a step and n
initial-condition terms, whose prefiltered responses (1/F step, s^i/F impulses) are
regressors of their own (their own instruments), estimated and dropped.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.signal import cont2discrete, lfilter


def _prefilter(power: int, den: NDArray[np.float64], x: NDArray[np.float64], period: float,
               method: str) -> NDArray[np.float64]:
    num = np.zeros(power + 1)
    num[0] = 1.0
    bd, ad, _ = cont2discrete((num, den), period, method=method)
    return lfilter(np.ravel(bd), ad, x)


def _stabilised(den: NDArray[np.float64]) -> NDArray[np.float64]:
    roots = np.roots(den)
    if np.all(np.real(roots) < 0.0):
        return den
    roots = -np.abs(np.real(roots)) + 1j * np.imag(roots)
    roots[np.real(roots) == 0.0] = -1e-6
    return np.real(np.poly(roots))


def srivc(u: NDArray[np.float64], y: NDArray[np.float64], period: float, n_poles: int, n_zeros: int,
          delay: int = 0, denominator: NDArray[np.float64] | None = None, iterations: int = 20,
          tolerance: float = 1e-4) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """SRIVC estimate of G(s) = B(s)/F(s) with input delay ``delay`` samples.

    Args:
        u, y: input held over each period (V) and output sampled at t_k (bar), equal length.
        period: T (s).
        n_poles, n_zeros: orders of F and B.
        delay: whole samples of input delay beyond the hold's one.
        denominator: monic start for F (stable); default (s + 0.1 / T)^n.
        iterations, tolerance: at most that many refinements, fewer once the relative change is below ``tolerance``.

    Returns:
        (numerator, monic denominator), highest power first; F stable (unstable roots mirrored).
    """
    n, m = n_poles, n_zeros
    samples = y.size - delay
    yk = y[delay:] - y[delay]
    v = u[:samples] - u[0]
    num = np.zeros(m + 1)
    den = (np.asarray(denominator, float) if denominator is not None
           else np.real(np.poly(np.full(n, -0.1 / period))))
    den = _stabilised(den / den[0])
    theta = np.zeros(n + m + 1)
    step = np.ones(samples)
    impulse = np.zeros(samples)
    impulse[0] = 1.0 / period
    for _ in range(iterations):
        # the record starts at rest at an unknown input: a step from it, and initial conditions
        nuisance = [_prefilter(0, den, step, period, "zoh")] + [_prefilter(i, den, impulse, period, "zoh")
                                                                 for i in range(n)]
        yf = [_prefilter(i, den, yk, period, "foh") for i in range(n + 1)]
        uf = [_prefilter(i, den, v, period, "zoh") for i in range(m + 1)]
        phi = np.column_stack([-yf[i] for i in range(n - 1, -1, -1)] + [uf[i] for i in range(m, -1, -1)]
                              + nuisance)
        if not np.any(num):     # first pass without an auxiliary model: least squares on the prefiltered data
            zeta = phi
        else:
            bd, ad, _ = cont2discrete((num, den), period, method="zoh")
            x = lfilter(np.ravel(bd), ad, v)
            xf = [_prefilter(i, den, x, period, "foh") for i in range(n)]
            zeta = np.column_stack([-xf[i] for i in range(n - 1, -1, -1)] + [uf[i] for i in range(m, -1, -1)]
                                   + nuisance)
        new = np.linalg.solve(zeta.T @ phi, zeta.T @ yf[n])
        if not np.all(np.isfinite(new)):
            raise np.linalg.LinAlgError("SRIVC diverged")
        den = _stabilised(np.concatenate([[1.0], new[:n]]))
        coefficients = np.asarray(new[:n + m + 1], dtype=float)
        num = coefficients[n:]
        change = float(np.linalg.norm(coefficients - theta)) / max(float(np.linalg.norm(coefficients)), 1e-300)
        theta = coefficients
        if change < tolerance:
            break
    return num, den
