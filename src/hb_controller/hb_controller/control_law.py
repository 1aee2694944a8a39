"""The running control law: measured state (and load) in, recess-pressure command out."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hb_controller.allocation import allocate, check_bias, differential
from hb_controller.design import StateFeedbackDesign
from hb_controller.estimator import StateEstimator
from hb_model.bearing import load_xy
from hb_model.limits import clip_floats


@dataclass(frozen=True)
class GainSwitch:
    """What a switch of gains did to the differential pressures [dp_x, dp_y] at the present estimate (Pa)."""

    gap: float
    """the largest change that swapping the gains alone would have made"""
    bump: float
    """the largest change left after the integrals took it up (0: bumpless)"""


@dataclass(frozen=True)
class PressureCommand:
    pressure: NDArray[np.float64]
    """P_s1..P_s4 (Pa), inside [0, P_s]"""
    saturated: bool
    """True if the unclipped command left [0, P_s] (the integrators were then held)."""


class StateFeedbackController:
    """dp_k = -K_x x_hat_k - K_z z_k + K_w w_k;  P_k = clip(P_0 + M dp_k, 0, P_s);  z_{k+1} = z_k + T y_k.

    x_hat comes from the estimator (the measured state itself, or a Kalman filter on the
    displacements); y_k are the measured displacements. The integrators stop while the
    command saturates (conditional-integration anti-windup), so a long saturation does
    not leave a windup overshoot behind.

    Args:
        gains: the design.
        bias_pressure: P_0 (Pa), in (0, P_s).
        supply_pressure: P_s (Pa).
        load_feedforward: use the measured load w (else w is ignored).
        estimator_gain: the Kalman gain for ``state_source: estimated``; None uses the
            measured bearing state.
    """

    def __init__(self, gains: StateFeedbackDesign, bias_pressure: float, supply_pressure: float,
                 *, load_feedforward: bool = True, estimator_gain: NDArray[np.float64] | None = None) -> None:
        self.bias_pressure = check_bias(bias_pressure, supply_pressure)
        self.supply_pressure = supply_pressure
        self.load_feedforward = load_feedforward
        self.estimator = StateEstimator(gains.model, estimator_gain)
        n = gains.model.n
        self._feedback_input = np.zeros(n + 4)
        """[x_hat, z, w]: the integrals z live here between samples"""
        self._set_gains(gains)
        self.x_hat = np.zeros(n)
        """The latest x_hat_{k|k} (SI units of the design model's state)."""

    def _set_gains(self, gains: StateFeedbackDesign) -> None:
        self.gains = gains
        # dp = -K_x x_hat - K_z z + K_w w in one product (each numpy call costs more than its arithmetic here)
        self._feedback = np.hstack([-gains.K_x, -gains.K_z, gains.K_w])
        self._period = gains.period

    @property
    def z(self) -> NDArray[np.float64]:
        """Displacement integrals [int delta_x dt, int delta_y dt] (m s), a copy."""
        n = self.gains.model.n
        return self._feedback_input[n:n + 2].copy()

    def reset(self) -> None:
        self._feedback_input[:] = 0.0
        self.estimator.reset()

    def retune(self, gains: StateFeedbackDesign, estimator_gain: NDArray[np.float64] | None) -> GainSwitch:
        """Switch to ``gains`` between two samples, bumplessly: the next command is the one the old gains would give.

        The estimate carries over (the estimator predicts with the new design model from now on). The
        integrals are re-initialised so that the integral term takes up the whole difference at the
        present estimate: K_z' z' = K_z z + (K_x - K_x') x_hat (least squares where K_z' is singular,
        e.g. without integral action; the rest is then the bump). Call it with nothing updating at the
        same time (the node holds its lock).

        Returns:
            the change the switch would have made and the one it made (``GainSwitch``).

        Raises:
            ValueError: ``gains`` is a design on a model of another state size.
        """
        if gains.model.n != self.gains.model.n:
            raise ValueError("retune needs a design on a model of the same state size")
        n, s = self.gains.model.n, self._feedback_input
        before = self._feedback.dot(s)
        self._set_gains(gains)
        self.estimator.set_model(gains.model, estimator_gain)
        gap = before - self._feedback.dot(s)                      # what the new gains would change now
        if np.any(gains.K_z):
            # -K_z' dz = gap: the integrals absorb it
            s[n:n + 2] += np.linalg.lstsq(-gains.K_z, gap, rcond=None)[0]
        return GainSwitch(gap=float(np.abs(gap).max()), bump=float(np.abs(before - self._feedback.dot(s)).max()))

    def update(self, x: NDArray[np.float64], load: tuple[float, float] | None = None,
               applied: bool = True) -> PressureCommand:
        """One control step for measured x (m, m/s) and load (W (N), theta (rad)).

        ``applied``: whether the rig applies this command (``hb_core.applied_output``). When it
        does not, the rig holds the bias pressure on every recess (safe voltages); the command is
        then that safe one, the integrators stand still and the model is predicted with it, so
        nothing winds up and the first applied command starts from the present state.

        The caller guarantees finite displacements x[0], x[2], and finite velocities
        x[1], x[3] unless the estimator is a Kalman filter (which does not read them).
        Written on floats and one product per stage: it runs every sample, in the real-time loop.
        """
        w = load_xy(*load) if self.load_feedforward and load is not None else (0.0, 0.0)
        x_hat = self.estimator.correct(x)
        s, n = self._feedback_input, self.gains.model.n
        s[:n] = x_hat
        s[n + 2], s[n + 3] = w
        dp_x, dp_y = self._feedback.dot(s).tolist() if applied else (0.0, 0.0)
        p, saturated = clip_floats(allocate(dp_x, dp_y, self.bias_pressure), 0.0, self.supply_pressure)
        if applied and not saturated:
            s[n] += self._period * x[0]
            s[n + 1] += self._period * x[2]
        self.estimator.predict(x_hat, differential(p), w)
        self.x_hat = x_hat
        return PressureCommand(pressure=np.array(p), saturated=saturated)
