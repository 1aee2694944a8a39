"""Discrete-time state-feedback design on the bearing model.

A continuous gain applied at 1 kHz loses much of its speed, so the design is done on
the ZOH-discretised model (Phi, Gamma) with the continuous poles p mapped to
z = exp(p T), by the paper's method (pole placement; scipy's Tits-Yang
``place_poles`` through python-control) on the two differential-pressure inputs
(see ``allocation``). Integral action on the two displacements removes the steady
offset a constant load leaves; feedforward of the measured load (the paper's F_d)
cancels it before it moves the shaft.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import control
import numpy as np
from numpy.typing import NDArray

from hb_controller.allocation import ALLOCATION_MATRIX
from hb_model.bearing import BearingModel
from hb_model.errors import ParameterError, require_range
from hb_model.sampling import zoh

PAPER_POLES: tuple[float, ...] = (-84.0, -84.001, -84.002, -84.003)
"""Closed-loop poles of the paper's design, Section 4.1 (rad/s)."""
DEFAULT_INTEGRAL_POLES: tuple[float, ...] = (-60.0, -60.001)
"""Poles given to the two displacement integrators (rad/s)."""


@dataclass(frozen=True)
class DesignSpec:
    """What to design.

    Attributes:
        period: T (s).
        poles: the four state poles, continuous time (rad/s, real, < 0).
        integral_action: add the two displacement integrators.
        integral_poles: their two poles (rad/s, real, < 0).
    """

    period: float = 1.0e-3
    poles: tuple[float, ...] = PAPER_POLES
    integral_poles: tuple[float, ...] = DEFAULT_INTEGRAL_POLES
    integral_action: bool = True

    def __post_init__(self) -> None:
        require_range("control_period", self.period, 0.0, 1.0, low_open=True)
        for name, poles, count in (("poles", self.poles, 4), ("integral_poles", self.integral_poles, 2)):
            p = np.asarray(poles, float)
            if p.shape != (count,) or not np.all(np.isfinite(p)) or np.any(p >= 0.0):
                raise ParameterError(name, list(poles), f"{count} finite real poles < 0 rad/s")


@dataclass(frozen=True)
class StateFeedbackDesign:
    """Result of a design: dp = -K_x x - K_z z + K_w w.

    Shapes: K_x (2, 4) Pa per SI state unit, K_z (2, 2) Pa/(m s), K_w (2, 2) Pa/N.
    ``closed_loop_poles`` are the discrete eigenvalues of the augmented loop.
    """

    period: float
    K_x: NDArray[np.float64]
    K_z: NDArray[np.float64]
    K_w: NDArray[np.float64]
    closed_loop_poles: NDArray[np.complex128] = field(repr=False)

    @property
    def K(self) -> NDArray[np.float64]:
        """The paper's K (4 x 4, Pa per state unit) for u = P_0 - K x, after allocation."""
        return ALLOCATION_MATRIX @ self.K_x


def design(model: BearingModel, spec: DesignSpec) -> StateFeedbackDesign:
    """Design the gains for ``model`` as ``spec`` asks.

    Raises:
        ParameterError: the design cannot be made (e.g. poles not placeable).
    """
    B_dp = model.B @ ALLOCATION_MATRIX          # (4, 2): effect of dp on the state
    Phi, Gamma = zoh(model.A, np.hstack([B_dp, model.E]), spec.period)
    Gamma_dp, Gamma_w = Gamma[:, :2], Gamma[:, 2:]
    T = spec.period
    if spec.integral_action:
        # z_{k+1} = z_k + T y_k: integral of the displacements (m s).
        Phi_a = np.block([[Phi, np.zeros((4, 2))], [T * model.C, np.eye(2)]])
        Gamma_a = np.vstack([Gamma_dp, np.zeros((2, 2))])
    else:
        Phi_a, Gamma_a = Phi, Gamma_dp
    poles_c = np.array(spec.poles + (spec.integral_poles if spec.integral_action else ()))
    with warnings.catch_warnings():
        # Tits-Yang warns that it cannot make near-coincident poles (the paper's
        # -84, -84.001, ...) well conditioned; the poles are still placed, and the
        # test checks where they land.
        warnings.simplefilter("ignore", UserWarning)
        try:
            K_a = np.asarray(control.place(Phi_a, Gamma_a, np.exp(poles_c * T)))
        except ValueError as err:
            raise ParameterError("poles", list(poles_c), f"poles the design can place ({err})") from err
    K_x, K_z = K_a[:, :4], (K_a[:, 4:] if spec.integral_action else np.zeros((2, 2)))
    # Feedforward: choose dp so that Gamma_dp dp + Gamma_w w = 0 (exact for this model).
    K_w = -np.linalg.pinv(Gamma_dp) @ Gamma_w
    poles_z = np.linalg.eigvals(Phi_a - Gamma_a @ K_a)
    return StateFeedbackDesign(period=T, K_x=K_x, K_z=K_z, K_w=K_w, closed_loop_poles=poles_z)
