"""State estimation: the controller's view of the design model's state.

The real rig measures displacements (and recess pressures), not velocities, and the
``bearing_valves`` model has valve states nobody measures. ``StateEstimator`` gives
the control law x_hat_{k|k} every sample, in one of two ways (``state_source``):

- ``measured``: the bearing state is taken as measured (the sim plant can publish the
  velocity); valve states, if the model has any, are predicted from the commands sent
  (the valves are stable and known, so the prediction converges);
- ``estimated``: a discrete steady-state Kalman filter in its current form, from the
  two displacements only:

      x_hat_{k|k}   = x_hat_{k|k-1} + M (y_k - C x_hat_{k|k-1})
      x_hat_{k+1|k} = Phi x_hat_{k|k} + Gamma_u dp_k + Gamma_w w_k

  with M = P C' (C P C' + R)^-1 and P from the filter Riccati equation
  (``control.dlqe``). The process noise is a white force on each axis (N), the
  measurement noise white on each displacement (m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import matrix_balance

from hb_controller.design_models import N_BEARING_STATES, DesignModel, unobservable_modes
from hb_model.errors import ParameterError

STATE_SOURCES = ("measured", "estimated")


@dataclass(frozen=True)
class NoiseSpec:
    """Noise levels the Kalman filter is designed for.

    Attributes:
        force: standard deviation of the process force on each axis per sample (N), >= 0.
        displacement: standard deviation of each displacement measurement (m), > 0.
    """

    force: float = 10.0
    displacement: float = 1.0e-8

    def check(self) -> None:
        if not (np.isfinite(self.force) and self.force >= 0.0):
            raise ParameterError("estimator_force_noise", self.force, ">= 0 N (a covariance is semi-definite)")
        if not (np.isfinite(self.displacement) and self.displacement > 0.0):
            raise ParameterError("estimator_displacement_noise", self.displacement,
                                 "> 0 m (the measurement covariance must be positive definite)")


def kalman_gain(model: DesignModel, noise: NoiseSpec) -> tuple[NDArray[np.float64], NDArray[np.complex128]]:
    """Current-form gain M (n, 2) and the filter's discrete poles eig((I - M C) Phi).

    Raises:
        ParameterError: noise levels refused, or a model whose unstable modes the
            displacements do not show.
    """
    noise.check()
    u = model.undelayed()
    hidden = [z for z in unobservable_modes(u.Phi, u.C) if abs(z) >= 1.0]
    if hidden:
        raise ParameterError("state_source", "estimated", "a model whose unstable modes the displacements show "
                             f"(unobservable: z = {', '.join(f'{z:.4g}' for z in hidden)})")
    # The Riccati solver fails on the raw matrices (metres against newtons, covariances
    # of 1e-16): solve it for unit noises in balanced state coordinates x = D x_s.
    G = model.Gamma_w * noise.force
    C = model.C / noise.displacement
    D = _balancing_scale(model.Phi, G, C)
    Phi_s, G_s, C_s = model.Phi * D[None, :] / D[:, None], G / D[:, None], C * D[None, :]
    import control      # python-control for the estimator's design only
    try:
        _, P_s, _ = control.dlqe(Phi_s, G_s, C_s, np.eye(2), np.eye(2), method="scipy")
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as err:
        raise ParameterError("estimator_force_noise", noise.force,
                             f"noise levels with a stabilising filter solution ({err})") from err
    P_s = np.asarray(P_s)
    M_s = P_s @ C_s.T @ np.linalg.inv(C_s @ P_s @ C_s.T + np.eye(2))
    M = D[:, None] * M_s / noise.displacement
    poles = np.linalg.eigvals((np.eye(model.n) - M @ model.C) @ model.Phi).astype(complex)
    return M, poles


def _balancing_scale(Phi: NDArray[np.float64], G: NDArray[np.float64], C: NDArray[np.float64]) -> NDArray[np.float64]:
    """Diagonal D (as a vector) that balances the block matrix [[Phi, G], [C, 0]] (powers of 2)."""
    n = Phi.shape[0]
    k = n + max(G.shape[1], C.shape[0])
    S = np.zeros((k, k))
    S[:n, :n], S[:n, n:n + G.shape[1]], S[n:n + C.shape[0], :n] = Phi, G, C
    _, (scale, _) = matrix_balance(np.abs(S), permute=False, separate=True)
    return np.asarray(scale[:n], float)


class StateEstimator:
    """x_hat of ``model``'s state, corrected with each sample and predicted with each command.

    Each step is one matrix product on a stacked vector: on these few states a numpy call
    costs more than its arithmetic, and the per-sample cost is the real-time loop's.

    Args:
        model: the design model.
        gain: the Kalman gain M (n, 2) for ``estimated``; None for ``measured``.
    """

    def __init__(self, model: DesignModel, gain: NDArray[np.float64] | None) -> None:
        self._use_model(model)
        n = model.n
        self._prediction_input = np.zeros(n + 4)
        self._correction_input = np.zeros(n + 2)
        self.set_gain(gain)
        self.x_prior = np.zeros(n)
        """x_hat_{k|k-1}: deviation from the centred, biased operating point."""

    @property
    def predicts(self) -> bool:
        # The bearing model fed its measured state needs no prediction at all.
        return self.gain is not None or self.model.n > N_BEARING_STATES

    def reset(self) -> None:
        self.x_prior = np.zeros(self.model.n)

    def set_model(self, model: DesignModel, gain: NDArray[np.float64] | None) -> None:
        """Predict with ``model`` (same state size: e.g. another film) and ``gain`` from now on; keep the estimate.

        Raises:
            ValueError: ``model`` has another state size.
        """
        if model.n != self.model.n:
            raise ValueError(f"a model of {model.n} states cannot take over an estimate of {self.model.n}")
        self._use_model(model)
        self.set_gain(gain)

    def _use_model(self, model: DesignModel) -> None:
        self.model = model
        self._predictor = np.hstack([model.Phi, model.Gamma_u, model.Gamma_w])
        """[Phi, Gamma_u, Gamma_w]: x_hat_{k+1|k} = this @ [x_hat_{k|k}, dp_k, w_k]"""

    def set_gain(self, gain: NDArray[np.float64] | None) -> None:
        """Switch gain (same model) and keep the estimate."""
        self.gain = gain
        # x_hat_{k|k} = (I - M C) x_hat_{k|k-1} + M y_k = this @ [x_hat_{k|k-1}, y_k]
        self._corrector = None if gain is None else np.hstack([np.eye(self.model.n) - gain @ self.model.C, gain])
        self._predicts = self.predicts

    def correct(self, x_measured: NDArray[np.float64]) -> NDArray[np.float64]:
        """x_hat_{k|k} from the measured [delta_x, v_x, delta_y, v_y] (velocities unread when estimated)."""
        if self._corrector is None:
            x = self.x_prior.copy()
            x[:N_BEARING_STATES] = x_measured
            return x
        c, n = self._correction_input, self.model.n
        c[:n] = self.x_prior
        c[n], c[n + 1] = x_measured[0], x_measured[2]
        return self._corrector.dot(c)

    def predict(self, x_posterior: NDArray[np.float64], dp: tuple[float, float], w: tuple[float, float]) -> None:
        """Advance to x_hat_{k+1|k} with the differential pressure applied (Pa, 2) and load (N, 2)."""
        if self._predicts:
            q, n = self._prediction_input, self.model.n
            q[:n] = x_posterior
            q[n], q[n + 1], q[n + 2], q[n + 3] = dp[0], dp[1], w[0], w[1]
            self.x_prior = self._predictor.dot(q)
