"""Shaft velocity from measured displacements: a filtered difference derivative (no ROS import).

The rig measures displacements only; the state feedback wants [delta, v]. The estimate
is the backward difference over the target's own sample spacing (its timestamps, so a
lost datagram widens the step instead of doubling the slope), smoothed by a first-order
low-pass of corner ``corner`` (rad/s), discretised exactly for that spacing:

    v_raw = (d_k - d_{k-1}) / dt,   v_k = v_{k-1} + (1 - exp(-corner dt)) (v_raw - v_{k-1}).

It lags a true velocity by about 1/corner + dt/2; at the default 2000 rad/s and 1 ms,
1 ms, well below the 12 ms closed-loop time constant (84 rad/s poles).
"""

from __future__ import annotations

import math

import numpy as np
from hb_model.errors import require_range
from numpy.typing import NDArray


class VelocityEstimator:
    """Filtered difference derivative of a displacement vector.

    Args:
        corner: low-pass corner (rad/s).
        n: number of displacement channels.
    """

    def __init__(self, corner: float, n: int = 2) -> None:
        self.corner = require_range("velocity_filter_corner", corner, 0.0, math.inf, low_open=True, high_open=True)
        self._n = n
        self.reset()

    def reset(self) -> None:
        """Forget the history: the next sample restarts the estimate at zero velocity."""
        self._last_d: list[float] | None = None
        self._last_t_ns = 0
        self._v = [0.0] * self._n

    def update(self, displacement: NDArray[np.float64], t_ns: int) -> NDArray[np.float64]:
        """Add the sample taken at ``t_ns`` (ns, target time) and return the velocity (m/s)."""
        # floats, not arrays: for two channels a numpy operation costs more than its arithmetic, and this runs
        # in the I/O thread for every datagram, before the command
        d = [float(x) for x in displacement]
        if self._last_d is not None and t_ns > self._last_t_ns:
            dt = (t_ns - self._last_t_ns) / 1e9
            a = 1.0 - math.exp(-self.corner * dt)
            self._v = [v + a * ((x - x0) / dt - v) for v, x, x0 in zip(self._v, d, self._last_d, strict=True)]
        self._last_d, self._last_t_ns = d, t_ns
        return np.array(self._v)
