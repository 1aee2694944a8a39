"""Exact zero-order-hold discretisation (matrix exponential, via scipy), and the bilinear (Tustin) map.

Explicit Euler and RK4 at 1 ms are unstable for the bearing's -3443.5 rad/s mode
(|1 + sT| > 1 for Euler, and RK4 needs |sT| < 2.78), so every discrete model here is
the ZOH equivalent: exact for inputs held constant over each sample.

Both give ``scipy.signal.cont2discrete``'s matrices with scipy.linalg alone: scipy.signal
(and python-control, which imports it) takes longer to import than a node may take to start.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
import scipy.linalg

from hb_model.errors import require_range


def zoh(A: NDArray[np.float64], B: NDArray[np.float64],
        period: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Phi = e^(A T), Gamma = int_0^T e^(A s) ds B.

    Args:
        A: (n, n) continuous dynamics matrix.
        B: (n, m) continuous input matrix.
        period: T, sample period (s), > 0.

    Raises:
        ParameterError: naming ``control_period`` unless T is finite and > 0.
    """
    require_range("control_period", period, 0.0, np.inf, low_open=True, high_open=True)
    A = np.atleast_2d(np.asarray(A, float))
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    n, m = B.shape
    M = scipy.linalg.expm(period * np.vstack((np.hstack((A, B)), np.zeros((m, n + m)))))[:n, :]
    return M[:, :n], M[:, n:]


def tustin(A: NDArray[np.float64], B: NDArray[np.float64], C: NDArray[np.float64], D: NDArray[np.float64],
           period: float) -> tuple[NDArray[np.float64], ...]:
    """The bilinear (Tustin) discretisation (Phi, Gamma, C_d, D_d) of (A, B, C, D) at ``period`` T (s), > 0.

    Raises:
        ParameterError: naming ``control_period`` unless T is finite and > 0.
    """
    T = require_range("control_period", period, 0.0, np.inf, low_open=True, high_open=True)
    A, B, C, D = (np.atleast_2d(np.asarray(x, float)) for x in (A, B, C, D))
    ima = np.eye(A.shape[0]) - 0.5 * T * A
    Phi = scipy.linalg.solve(ima, np.eye(A.shape[0]) + 0.5 * T * A)
    Gamma = scipy.linalg.solve(ima, T * B)
    return Phi, Gamma, scipy.linalg.solve(ima.transpose(), C.transpose()).transpose(), D + 0.5 * np.dot(C, Gamma)
