"""Discrete LQR from the Riccati equation, without python-control (no ROS import).

``control.dlqr(A, B, Q, R, method="scipy")`` is scipy's ``solve_discrete_are`` and one
linear solve; this is the same computation, operation for operation (a test holds the two
equal), so that a controller designing its default LQR gain at start-up does not import
python-control and its plotting stack (a large part of a node's start: docs/benchmarks.md,
"Start-up time").
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import eigvals, solve, solve_discrete_are


def dlqr(A: NDArray[np.float64], B: NDArray[np.float64], Q: NDArray[np.float64],
         R: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.complex128]]:
    """The gain K minimising sum x'Qx + u'Ru for x+ = Ax + Bu (u = -Kx), the Riccati solution X and the
    closed-loop eigenvalues of A - BK; python-control's ``(K, S, E)`` order.

    Raises:
        ValueError, numpy.linalg.LinAlgError: no stabilising solution (scipy's words).
    """
    A, B = np.array(A, ndmin=2, dtype=float), np.array(B, ndmin=2, dtype=float)
    Q, R = np.array(Q, ndmin=2, dtype=float), np.array(R, ndmin=2, dtype=float)
    N = np.zeros((Q.shape[0], R.shape[1]))
    X = solve_discrete_are(A, B, Q, R, e=None, s=N)
    K = solve(B.T @ X @ B + R, B.T @ X @ A + N.T)
    return K, X, eigvals(A - B @ K)


__all__ = ["dlqr"]
