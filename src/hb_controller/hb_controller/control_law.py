"""The running control law: measured state (and load) in, recess-pressure command out."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hb_controller.allocation import allocate, check_bias
from hb_controller.design import StateFeedbackDesign
from hb_model.bearing import load_components


@dataclass(frozen=True)
class PressureCommand:
    pressure: NDArray[np.float64]
    """P_s1..P_s4 (Pa), inside [0, P_s]"""
    saturated: bool
    """True if the unclipped command left [0, P_s] (the integrators were then held)."""


class StateFeedbackController:
    """dp_k = -K_x x_k - K_z z_k + K_w w_k;  P_k = clip(P_0 + M dp_k, 0, P_s);  z_{k+1} = z_k + T y_k.

    The integrators stop while the command saturates (conditional-integration
    anti-windup), so a long saturation does not leave a windup overshoot behind.

    Args:
        gains: the design.
        bias_pressure: P_0 (Pa), in (0, P_s).
        supply_pressure: P_s (Pa).
        load_feedforward: use the measured load w (else w is ignored).
    """

    def __init__(self, gains: StateFeedbackDesign, bias_pressure: float, supply_pressure: float,
                 *, load_feedforward: bool = True) -> None:
        self.gains = gains
        self.bias_pressure = check_bias(bias_pressure, supply_pressure)
        self.supply_pressure = supply_pressure
        self.load_feedforward = load_feedforward
        self.z = np.zeros(2)
        """Displacement integrals [int delta_x dt, int delta_y dt] (m s)."""

    def reset(self) -> None:
        self.z = np.zeros(2)

    def update(self, x: NDArray[np.float64], load: tuple[float, float] | None = None) -> PressureCommand:
        """One control step for state x (m, m/s) and load (W (N), theta (rad)).

        The caller guarantees x is a finite 4-vector (the node validates messages).
        """
        g = self.gains
        dp = -g.K_x @ x - g.K_z @ self.z
        if self.load_feedforward and load is not None:
            dp = dp + g.K_w @ load_components(*load)
        p_raw = allocate(dp, self.bias_pressure)
        p = np.clip(p_raw, 0.0, self.supply_pressure)
        saturated = bool(np.any(p != p_raw))
        if not saturated:
            self.z = self.z + g.period * x[[0, 2]]
        return PressureCommand(pressure=p, saturated=saturated)
