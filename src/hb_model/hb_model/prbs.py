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
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from hb_model.errors import require_range

__all__ = ["MLS_TAPS", "PRBS_ORDER", "PrbsPair", "max_length_sequence"]

PRBS_ORDER = 12
"""the shift register's default length: 4,095 bits before the sequences repeat"""

MLS_TAPS = {2: (1,), 3: (2,), 4: (3,), 5: (3,), 6: (5,), 7: (6,), 8: (7, 6, 1), 9: (5,), 10: (7,), 11: (9,),
            12: (11, 10, 4), 13: (12, 11, 8), 14: (13, 12, 2), 15: (14,), 16: (15, 13, 4)}
"""feedback taps of a maximum-length sequence per register length (scipy.signal.max_len_seq's); longer
registers are scipy's (made in Python, their 2**17 and more bits would take seconds)"""


@lru_cache(maxsize=None)
def max_length_sequence(order: int) -> tuple[int, ...]:
    """The 0/1 maximum-length sequence of a register of ``order`` bits (2**order - 1 of them), bit for bit
    scipy.signal.max_len_seq(order)'s. Here and not scipy's: a valve driver that starts an identification
    signal while armed makes it in its control thread, where importing scipy.signal stalls the loop for about
    a second.

    Raises:
        ValueError: an order scipy has no taps for.
    """
    if order not in MLS_TAPS:
        from scipy.signal import max_len_seq
        return tuple(int(b) for b in max_len_seq(order)[0])
    taps, state, idx, seq = MLS_TAPS[order], [1] * order, 0, []
    for _ in range(2 ** order - 1):
        bit = state[idx]
        seq.append(bit)
        for tap in taps:
            bit ^= state[(tap + idx) % order]
        state[idx] = bit
        idx = (idx + 1) % order
    return tuple(seq)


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
        bits = 2.0 * np.array(max_length_sequence(self.order), dtype=float) - 1.0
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
