"""The plant models a controller is designed on, discretised at the control period.

Two models, chosen by the ``design_model`` parameter:

- ``bearing``: the paper's model (Eq. 5-7) alone, input the two differential recess
  pressures dp (see ``allocation``). Right when the valve driver's dynamic inverse
  (``inverse_model: dynamic``) makes the valves follow their pressure commands.
- ``bearing_valves``: the bearing in series with the valves (Eq. 12), the paper's
  "future work". With a symmetric allocation and four identical valves only the
  differential valve modes move the shaft (the common modes are uncontrollable from
  dp and invisible in the displacements), so the model adds one valve per axis:
  dp_actual = G_n(s) dp_command with G_n = G / G(0). This is exact when the valve
  driver applies the static inverse V = P / G(0) (``inverse_model: static``).

State order: [delta_x, v_x, delta_y, v_y] (m, m/s), then the valve states of the x
and y axes (Pa-scaled realisation of G_n; two each for Eq. 12).

**Command delay.** On the rig a command computed from the sample at t_k acts from the
next sample (it arrives a latency after t_k; ``hb_plant.command_delay``). With
``delay`` d > 0 the discrete model carries the d commands still on their way as extra
states (2 each, Pa): x_{k+1} = Phi0 x_k + Gamma0 dp_{k-d}, so every method designs for
the delay the plant has. The continuous matrices stay the undelayed model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import block_diag, matrix_balance

from hb_controller.allocation import ALLOCATION_MATRIX
from hb_model.bearing import BearingModel
from hb_model.errors import ParameterError, require_range
from hb_model.sampling import zoh
from hb_model.valve import ValveModel

DESIGN_MODELS = ("bearing", "bearing_valves")
N_BEARING_STATES = 4
MAX_DELAY = 5
"""Largest command delay (samples) a design model carries."""


@dataclass(frozen=True)
class DesignModel:
    """dx/dt = A x + B_u dp + B_w w (undelayed);  xi_{k+1} = Phi xi_k + Gamma_u dp_k + Gamma_w w_k;  y = C xi.

    The discrete state xi is x followed by the ``delay`` commands not yet applied,
    [dp_{k-d}, ..., dp_{k-1}] (Pa). Shapes: A (n0, n0), B_u, B_w (n0, 2) continuous, undelayed;
    Phi (n, n), Gamma_u (n, 2) per Pa of dp, Gamma_w (n, 2) per N of load w = W [cos, sin],
    C (2, n) gives the displacements (m); n = n0 + 2 delay.
    """

    name: str
    period: float
    A: NDArray[np.float64]
    B_u: NDArray[np.float64]
    B_w: NDArray[np.float64]
    C: NDArray[np.float64]
    Phi: NDArray[np.float64]
    Gamma_u: NDArray[np.float64]
    Gamma_w: NDArray[np.float64]
    delay: int = 0

    @property
    def n(self) -> int:
        """Number of discrete states (delay states included)."""
        return self.Phi.shape[0]

    @property
    def n_plant(self) -> int:
        """n0: states of the undelayed model."""
        return self.A.shape[0]

    def undelayed(self) -> DesignModel:
        """The same model without the delay states. A delay changes neither controllability nor
        observability of the other modes (its own modes sit at z = 0), and the tests of both
        are better conditioned without the pascal-valued delay states."""
        if self.delay == 0:
            return self
        n0 = self.n_plant
        return DesignModel(name=self.name, period=self.period, A=self.A, B_u=self.B_u, B_w=self.B_w,
                           C=self.C[:, :n0], Phi=self.Phi[:n0, :n0], Gamma_u=self.Phi[:n0, n0:n0 + 2],
                           Gamma_w=self.Gamma_w[:n0], delay=0)


def design_model(name: str, bearing: BearingModel, valve: ValveModel, period: float,
                 delay: int = 0) -> DesignModel:
    """Build the model ``name`` (one of DESIGN_MODELS), discretise it by ZOH at ``period`` (s)
    and append ``delay`` samples of command delay (0..MAX_DELAY).

    Raises:
        ParameterError: unknown model name, a period outside (0, 1] s, or a delay out of range.
    """
    require_range("control_period", period, 0.0, 1.0, low_open=True)
    if int(delay) != delay or not 0 <= delay <= MAX_DELAY:
        raise ParameterError("design_delay", delay, f"an integer number of samples in [0, {MAX_DELAY}]")
    B_dp = bearing.B @ ALLOCATION_MATRIX
    if name == "bearing":
        A, B_u, B_w, C = bearing.A, B_dp, bearing.E, bearing.C
    elif name == "bearing_valves":
        import control      # python-control for this design model only
        g = control.tf2ss(valve.transfer_function / valve.dc_gain, method="scipy")     # G_n: unit DC gain
        Av, Bv, Cv = (np.asarray(m, float) for m in (g.A, g.B, g.C))
        Av2, Bv2, Cv2 = block_diag(Av, Av), block_diag(Bv, Bv), block_diag(Cv, Cv)
        nv = Av2.shape[0]
        A = np.block([[bearing.A, B_dp @ Cv2], [np.zeros((nv, N_BEARING_STATES)), Av2]])
        B_u = np.vstack([np.zeros((N_BEARING_STATES, 2)), Bv2])
        B_w = np.vstack([bearing.E, np.zeros((nv, 2))])
        C = np.hstack([bearing.C, np.zeros((2, nv))])
    else:
        raise ParameterError("design_model", name, f"one of {list(DESIGN_MODELS)}")
    Phi, Gamma = zoh(A, np.hstack([B_u, B_w]), period)
    Phi_d, Gamma_u, Gamma_w, C_d = with_delay(Phi, Gamma[:, :2], Gamma[:, 2:], C, int(delay))
    return DesignModel(name=name, period=period, A=A, B_u=B_u, B_w=B_w, C=C_d,
                       Phi=Phi_d, Gamma_u=Gamma_u, Gamma_w=Gamma_w, delay=int(delay))


def with_delay(Phi: NDArray[np.float64], Gamma_u: NDArray[np.float64], Gamma_w: NDArray[np.float64],
               C: NDArray[np.float64], delay: int) -> tuple[NDArray[np.float64], ...]:
    """(Phi, Gamma_u, Gamma_w, C) of x_{k+1} = Phi x_k + Gamma_u u_{k-delay} + Gamma_w w_k as one system.

    The state gains the ``delay`` inputs on their way, oldest first: a shift register
    whose oldest entry drives the plant and whose newest is the input of the sample.
    Shapes: Phi (n0, n0), Gamma_u (n0, m), Gamma_w (n0, q), C (p, n0) in; (n, n), (n, m),
    (n, q), (p, n) out with n = n0 + m delay.
    """
    if delay == 0:
        return Phi, Gamma_u, Gamma_w, C
    n0, m = Gamma_u.shape
    n = n0 + m * delay
    Phi_d = np.zeros((n, n))
    Phi_d[:n0, :n0], Phi_d[:n0, n0:n0 + m] = Phi, Gamma_u
    Phi_d[n0:n - m, n0 + m:] = np.eye(m * (delay - 1))
    Gamma_d = np.zeros((n, m))
    Gamma_d[n - m:] = np.eye(m)
    Gamma_w_d = np.vstack([Gamma_w, np.zeros((m * delay, Gamma_w.shape[1]))])
    C_d = np.hstack([C, np.zeros((C.shape[0], m * delay))])
    return Phi_d, Gamma_d, Gamma_w_d, C_d


def uncontrollable_modes(Phi: NDArray[np.float64], Gamma: NDArray[np.float64],
                         tol: float = 1e-13) -> list[complex]:
    """Eigenvalues of Phi that Gamma cannot move (PBH test on a balanced, input-scaled pair).

    The rig's matrices span many decades (metres against pascals), so the pair is first
    balanced (a similarity, which keeps controllability) and each input scaled to unit norm.
    Even so, weakly coupled modes of the bearing + valve model reach relative singular
    values of 1e-12, so only a structural loss (a pole-zero cancellation, ~1e-16) counts.
    """
    _, (scale, _) = matrix_balance(Phi, permute=False, separate=True)
    Phi_b = Phi * scale[None, :] / scale[:, None]
    Gamma_b = Gamma / scale[:, None]
    Gamma_b = Gamma_b / np.maximum(np.linalg.norm(Gamma_b, axis=0), np.finfo(float).tiny)
    modes = []
    for lam in np.linalg.eigvals(Phi_b):
        sv = np.linalg.svd(np.hstack([lam * np.eye(Phi.shape[0]) - Phi_b, Gamma_b]), compute_uv=False)
        if sv[-1] < tol * sv[0]:
            modes.append(complex(lam))
    return modes


def unobservable_modes(Phi: NDArray[np.float64], C: NDArray[np.float64], tol: float = 1e-13) -> list[complex]:
    """Eigenvalues of Phi that the outputs C x do not show (the dual PBH test)."""
    return uncontrollable_modes(Phi.T, C.T, tol)
