"""The valve channel's model structure, sampled as the rig samples it (no ROS import).

G(s) = B(s)/F(s) with u_k held over [t_k, t_{k+1}) (ZOH) and y_k measured at t_k: the
sampled model (``sampled``), its free responses (``free_responses``), its output at rest
(``simulate``) and its best output on a record with the initial conditions estimated
(``response``), and the fit figure (``fit_percent``). See ``hb_sysid.valve_fit``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import cont2discrete, lfilter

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
    measured: NDArray[np.bool_] | None = None
    """which samples of ``y`` were measured (None: all); the others (filled in) count in nothing"""

    @property
    def residual(self) -> NDArray[np.float64]:
        """y - y_model at the measured samples, 0 at the others"""
        r = self.y - self.y_model
        return r if self.measured is None else np.where(self.measured, r, 0.0)

    @property
    def fit_percent(self) -> float:
        if self.measured is None:
            return fit_percent(self.y, self.y_model)
        return fit_percent(self.y[self.measured], self.y_model[self.measured])


def response(numerator: NDArray[np.float64], denominator: NDArray[np.float64], u: NDArray[np.float64],
             y: NDArray[np.float64], period: float, delay: int,
             measured: NDArray[np.bool_] | None = None) -> Response:
    """The model's best output on (u, y): forced response plus the least-squares free response.

    This is MATLAB's ``compare`` with ``InitialCondition='estimate'``: the coefficients
    stay as given, only the initial state is fitted to this record. ``measured`` (N, bool): the samples
    of ``y`` that were measured; the initial state is fitted to those only (None: every sample).
    """
    bd, ad = sampled(np.asarray(numerator, float), np.asarray(denominator, float), period)
    n = y.size - delay
    forced = lfilter(bd, ad, u[:n])
    target = y[delay:]
    basis = free_responses(ad, n)
    if not (np.all(np.isfinite(forced)) and np.all(np.isfinite(basis))):
        raise IdentificationError("the model's response is not finite (an unstable trial)")
    mask = None if measured is None else np.asarray(measured, dtype=bool)[delay:]
    if mask is not None:
        basis_m = basis * mask
        gram = basis_m @ basis.T
        scale = np.sqrt(np.abs(np.diag(gram)))
        scale[scale == 0.0] = 1.0
        initial, *_ = np.linalg.lstsq(gram / np.outer(scale, scale), (basis_m @ (target - forced)) / scale,
                                      rcond=1e-12)
        initial = initial / scale
        return Response(forced + initial @ basis, target, initial, mask)
    gram = basis @ basis.T                      # normal equations of the n-row basis, equilibrated
    if not np.all(np.isfinite(gram)):           # a finite but growing free response overflows its square
        raise IdentificationError("the model's response is not finite (an unstable trial)")
    scale = np.sqrt(np.diag(gram))
    scale[scale == 0.0] = 1.0
    initial, *_ = np.linalg.lstsq(gram / np.outer(scale, scale), (basis @ (target - forced)) / scale, rcond=1e-12)
    initial = initial / scale
    return Response(forced + initial @ basis, target, initial)

