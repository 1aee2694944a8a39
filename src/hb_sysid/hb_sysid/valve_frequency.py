"""The non-parametric frequency response of the valve channel from data (no ROS import)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import coherence, csd, welch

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
