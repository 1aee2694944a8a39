"""A valve identified as the documented set describes it: DC gain and poles as factors on a model (no ROS import).

The uncertainty set (``hb_model.uncertainty``) varies each valve by a factor on the model's DC gain and one on
each of its poles, the zero fixed (``hb_model.valve.perturbed_valve``). Fitting those three numbers (for Eq. 12)
rather than every coefficient is the identification the design needs, and it is well conditioned where the
free fit is not: Eq. 12's slow pole (-1.2 rad/s) nearly cancels its zero (-1.7 rad/s), so on a closed-loop
record of seconds a free fit can trade the pair for a second fast pole at a lower loss, while the factors keep
the structure. Output error as ``valve_fit``: initial conditions estimated, the measured samples only
(``measured``), the delay searched over a few samples.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.signal import BadCoefficients

from hb_model.valve import ValveModel, perturbed_valve
from hb_sysid.valve_structure import IdentificationError, Response, free_responses, response, sampled

__all__ = ["FactorFit", "fit_factors"]


@dataclass(frozen=True)
class FactorFit:
    """The factors on ``model`` (gain, then each pole, fastest first) with their standard errors."""

    factors: tuple[float, ...]
    std: tuple[float, ...]
    delay: int
    """samples beyond the hold"""
    model: ValveModel
    """the fitted valve: ``perturbed_valve(reference, gain, poles)``"""
    fit_percent: float
    """on the data fitted"""
    residual_std_bar: float
    losses: dict[int, float]
    """mean squared output error (bar^2) at each delay tried"""

    @property
    def gain(self) -> float:
        return self.factors[0]

    @property
    def poles(self) -> tuple[float, ...]:
        return self.factors[1:]


def _response(reference: ValveModel, x: NDArray[np.float64], u: NDArray[np.float64], y: NDArray[np.float64],
              period: float, delay: int, measured: NDArray[np.bool_] | None) -> Response:
    model = perturbed_valve(reference, float(x[0]), tuple(float(v) for v in x[1:]))
    return response(np.array(model.numerator_bar_per_v), np.array(model.denominator), u, y, period, delay, measured)


def fit_factors(u: NDArray[np.float64], y: NDArray[np.float64], period: float, reference: ValveModel, *,
                measured: NDArray[np.bool_] | None = None, delays: tuple[int, ...] = (0, 1, 2)) -> FactorFit:
    """Fit the gain and pole factors on ``reference`` to voltages ``u`` (V) and pressures ``y`` (bar) (deviations
    from the operating point; u_k held over [t_k, t_k+1)), at each delay of ``delays``, the best kept.

    Raises:
        IdentificationError: too few samples, constant input, or no fit at any delay.
    """
    u, y = np.asarray(u, float), np.asarray(y, float)
    if u.shape != y.shape or u.ndim != 1 or u.size < 200:
        raise IdentificationError(f"u and y must be equal 1-D records of at least 200 samples, got {u.shape}, "
                                  f"{y.shape}")
    if np.ptp(u) == 0.0:
        raise IdentificationError("the input is constant: nothing excites the valve")
    n_poles = len(reference.denominator) - 1
    x0 = np.ones(1 + n_poles)
    best: tuple[float, int, NDArray[np.float64], NDArray[np.float64]] | None = None
    losses: dict[int, float] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BadCoefficients)
        for d in delays:
            def residual(x: NDArray[np.float64], d: int = d) -> NDArray[np.float64]:
                return _response(reference, x, u, y, period, d, measured).residual
            try:
                result = least_squares(residual, x0, bounds=(1e-3, 1e3), x_scale="jac", xtol=1e-12, ftol=1e-12)
            except (ValueError, np.linalg.LinAlgError):
                continue
            count = y.size - d if measured is None else int(np.count_nonzero(measured[d:]))
            loss = float(result.fun @ result.fun) / count
            losses[d] = loss
            if best is None or loss < best[0]:
                best = (loss, d, result.x, result.jac)
    if best is None:
        raise IdentificationError(f"no fit of the factors at any delay of {delays}")
    loss, d, x, jac = best
    count = y.size - d if measured is None else int(np.count_nonzero(measured[d:]))
    s2 = loss * count / max(count - x.size, 1)
    # the Jacobian off the initial-condition directions: those are estimated jointly (as valve_fit's covariance)
    fitted = perturbed_valve(reference, float(x[0]), tuple(float(v) for v in x[1:]))
    _, ad = sampled(np.array(fitted.numerator_bar_per_v), np.array(fitted.denominator), period)
    basis = free_responses(ad, y.size - d).T
    if measured is not None:
        basis = basis * np.asarray(measured, bool)[d:, None]
    q, _ = np.linalg.qr(basis)
    jp = jac - q @ (q.T @ jac)
    cov = s2 * np.linalg.pinv(jp.T @ jp)
    resp = _response(reference, x, u, y, period, d, measured)
    return FactorFit(tuple(float(v) for v in x), tuple(float(v) for v in np.sqrt(np.diag(cov))), d,
                     perturbed_valve(reference, float(x[0]), tuple(float(v) for v in x[1:])), resp.fit_percent,
                     float(np.sqrt(s2)), losses)
