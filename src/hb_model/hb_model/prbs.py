"""Two uncorrelated maximum-length pseudo-random binary sequences on a clock (no ROS import).

The excitation that makes a closed-loop record identify the film: a load on the rig's two axes
(``load_profiles.PrbsLoad``) or a known signal added to the valve commands (the valve driver's
``excitation_*`` parameters). Both are this pair: bit k of the x sequence holds over
[start + k / rate, start + (k + 1) / rate), the y sequence is the x one shifted by half its period
(so the two are uncorrelated), each +-1 within [start, start + duration) and 0 outside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hb_model.errors import require_range

__all__ = ["PRBS_ORDER", "PrbsPair"]

PRBS_ORDER = 12
"""the shift register's default length: 4,095 bits before the sequences repeat"""


@dataclass(frozen=True)
class PrbsPair:
    """Bits of two uncorrelated +-1 sequences at ``rate`` (bits/s) from ``start`` (s) for ``duration`` (s).

    ``order``: the shift register's length; the sequences repeat every 2**order - 1 bits.
    """

    rate: float = 200.0
    start: float = 0.0
    duration: float = math.inf
    order: int = PRBS_ORDER
    _bits: tuple[NDArray[np.float64], NDArray[np.float64]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        require_range("rate", self.rate, 0.0, math.inf, low_open=True, high_open=True)
        require_range("duration", self.duration, 0.0, math.inf)
        from scipy.signal import max_len_seq     # scipy.signal only where a sequence is made
        bits = 2.0 * max_len_seq(self.order)[0].astype(float) - 1.0
        object.__setattr__(self, "_bits", (bits, np.roll(bits, bits.size // 2)))

    def at(self, t: float) -> tuple[float, float]:
        """(x bit, y bit) at time ``t`` (s): +-1 inside the window, (0, 0) outside."""
        if not self.start <= t < self.start + self.duration:
            return 0.0, 0.0
        bx, by = self._bits
        k = math.floor((t - self.start) * self.rate + 1e-9) % bx.size
        return float(bx[k]), float(by[k])

    def series(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """The pair at every time of ``t`` (s, n): an (n, 2) array, as ``at`` gives it sample by sample."""
        t = np.asarray(t, dtype=float)
        inside = (t >= self.start) & (t < self.start + self.duration)
        k = np.floor((t - self.start) * self.rate + 1e-9).astype(np.int64) % self._bits[0].size
        return np.where(inside[:, None], np.column_stack([self._bits[0][k], self._bits[1][k]]), 0.0)
