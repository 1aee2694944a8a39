"""Discrete ARX fits of the valve channel: the delay search and a start for the output-error fit (no ROS import)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import logm
from scipy.signal import ss2tf, tf2ss

from hb_sysid.valve_structure import IdentificationError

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
