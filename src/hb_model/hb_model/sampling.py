"""Exact zero-order-hold discretisation (matrix exponential, via scipy).

Explicit Euler and RK4 at 1 ms are unstable for the bearing's -3443.5 rad/s mode
(|1 + sT| > 1 for Euler, and RK4 needs |sT| < 2.78), so every discrete model here is
the ZOH equivalent: exact for inputs held constant over each sample.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.signal import cont2discrete

from hb_model.errors import require_range


def zoh(A: NDArray[np.float64], B: NDArray[np.float64],
        period: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Phi = e^(A T), Gamma = int_0^T e^(A s) ds B.

    Args:
        A: (n, n) continuous dynamics matrix.
        B: (n, m) continuous input matrix.
        period: T, sample period (s), > 0.
    """
    require_range("control_period", period, 0.0, np.inf, low_open=True, high_open=True)
    A = np.atleast_2d(np.asarray(A, float))
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    n, m = B.shape
    Phi, Gamma, *_ = cont2discrete((A, B, np.zeros((1, n)), np.zeros((1, m))), period, method="zoh")
    return np.asarray(Phi), np.asarray(Gamma)
