"""Allocation of the two differential pressures to the four recesses.

B (Eq. 5) has four inputs but rank 2: only the differences P_s3 - P_s1 (force along x)
and P_s4 - P_s2 (along y) move the shaft. The controller therefore designs on
dp = [dp_x, dp_y] (Pa) and allocates symmetrically around the bias P_0:

    P_s1 = P_0 - dp_x / 2,  P_s3 = P_0 + dp_x / 2,
    P_s2 = P_0 - dp_y / 2,  P_s4 = P_0 + dp_y / 2.

This is the minimum-norm solution of B u = B M dp (the pseudo-inverse), keeps the sum
of the recess pressures (and so the oil flow) at its operating value, and with
P_0 = P_s / 2 leaves equal headroom to 0 and to P_s on both sides, so no other split
of the same dp reaches a pressure limit later.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hb_model.errors import require_range

ALLOCATION_MATRIX = np.array([[-0.5, 0.0], [0.0, -0.5], [0.5, 0.0], [0.0, 0.5]])
"""M (4 x 2): recess pressures P = P_0 + M dp."""


def allocate(dp_x: float, dp_y: float, bias_pressure: float) -> tuple[float, float, float, float]:
    """Recess pressures (P_s1..P_s4) (Pa) for differential pressures ``dp_x``, ``dp_y`` (Pa) around
    ``bias_pressure`` (Pa): P_0 + M dp written out, on floats (every sample: no array call)."""
    half_x, half_y = 0.5 * dp_x, 0.5 * dp_y
    return (bias_pressure - half_x, bias_pressure - half_y, bias_pressure + half_x, bias_pressure + half_y)


def differential(pressure: Sequence[float]) -> tuple[float, float]:
    """dp = (P_s3 - P_s1, P_s4 - P_s2) (Pa): the part of ``pressure`` that moves the shaft."""
    return pressure[2] - pressure[0], pressure[3] - pressure[1]


def check_bias(bias_pressure: float, supply_pressure: float) -> float:
    """Refuse a bias outside (0, P_s)."""
    return require_range("bias_pressure", bias_pressure, 0.0, supply_pressure, low_open=True, high_open=True)
