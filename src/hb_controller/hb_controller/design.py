"""Discrete-time state-feedback design: the paper's pole placement, and discrete LQR.

A continuous gain applied at 1 kHz loses much of its speed, so every design is made
on the ZOH-discretised model (``design_models``) at the control period:

- ``pole_placement``: the paper's method (Tits-Yang ``place_poles`` through
  python-control) with the continuous poles p mapped to z = exp(p T); with a command
  delay the gain acts on the state predicted over the delay (``_predictive``);
- ``lqr``: discrete LQR (``riccati.dlqr``, python-control's ``dlqr``) with diagonal weights on displacement,
  velocity, displacement integral and differential pressure.

Both act on the two differential-pressure inputs (see ``allocation``). Integral action
on the two displacements removes the steady offset a constant load leaves;
feedforward of the measured load (the paper's F_d) cancels it before it moves the
shaft. A request the method cannot meet raises ``ParameterError`` naming the
parameter, so a node can refuse it and keep its running gain.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hb_controller.allocation import ALLOCATION_MATRIX
from hb_controller.design_models import DESIGN_MODELS, N_BEARING_STATES, DesignModel, uncontrollable_modes
from hb_controller.riccati import dlqr
from hb_model.errors import ParameterError

DESIGN_METHODS = ("pole_placement", "lqr")
PAPER_POLES: tuple[float, ...] = (-84.0, -84.001, -84.002, -84.003)
"""Closed-loop poles of the paper's design, Section 4.1 (rad/s)."""
DEFAULT_INTEGRAL_POLES: tuple[float, ...] = (-60.0, -60.001)
"""Poles given to the two displacement integrators (rad/s)."""
DEFAULT_VALVE_POLES: tuple[float, ...] = (-900.0, -900.001, -40.0, -40.001)
"""Poles given to the valve modes of the ``bearing_valves`` model (rad/s)."""
N_INPUTS = 2
"""dp_x, dp_y: a pole may be placed at most this many times."""
PLACEMENT_TOLERANCE = 1.0e-3
"""Largest relative distance |p_placed - p| / |p| a pole placement may leave."""


@dataclass(frozen=True)
class LqrWeights:
    """Diagonal LQR weights, J = sum x'Qx + dp'R dp (Q on the bearing states and integrals).

    Attributes:
        displacement: on delta_x, delta_y (1/m^2).
        velocity: on v_x, v_y (s^2/m^2).
        integral: on the displacement integrals (1/(m s)^2).
        pressure: R on dp_x, dp_y (1/Pa^2), > 0.
    """

    displacement: float = 1.0e12
    velocity: float = 1.0e8
    integral: float = 3.0e15
    pressure: float = 1.0e-8

    def check(self) -> None:
        for name in ("displacement", "velocity", "integral"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ParameterError(f"lqr_{name}_weight", value, ">= 0 (Q must be positive semi-definite)")
        if not (np.isfinite(self.pressure) and self.pressure > 0.0):
            raise ParameterError("lqr_pressure_weight", self.pressure, "> 0 (R must be positive definite)")


EARLIER_LQR = {"lqr_displacement_weight": 1.0e13, "lqr_velocity_weight": 0.0, "lqr_integral_weight": 1.0e17,
               "lqr_pressure_weight": 1.0e-10}
"""Fast LQR weights (as parameters), those of the ``lqr_*`` designs the comparison runs (``hb_analysis.cases``):
fast on the model, but they rely on the film's 45-degree axes and leave no margin for a sample of delay
(docs/robustness.md)."""


@dataclass(frozen=True)
class DesignSpec:
    """What to design.

    The period T is the design model's (``design_models.design_model``).

    Attributes:
        method: one of DESIGN_METHODS.
        poles: the four bearing poles for pole placement, continuous (rad/s, real, < 0).
        valve_poles: the four valve-mode poles (``bearing_valves`` only; rad/s, < 0).
        integral_action: add the two displacement integrators.
        integral_poles: their two poles for pole placement (rad/s, real, < 0).
        lqr: the LQR weights.
    """

    method: str = "lqr"
    poles: tuple[float, ...] = PAPER_POLES
    valve_poles: tuple[float, ...] = DEFAULT_VALVE_POLES
    integral_poles: tuple[float, ...] = DEFAULT_INTEGRAL_POLES
    integral_action: bool = True
    lqr: LqrWeights = LqrWeights()

    def __post_init__(self) -> None:
        if self.method not in DESIGN_METHODS:
            raise ParameterError("design_method", self.method, f"one of {list(DESIGN_METHODS)}")
        for name, poles, count in (("poles", self.poles, 4), ("integral_poles", self.integral_poles, 2),
                                   ("valve_poles", self.valve_poles, 4)):
            p = np.asarray(poles, float)
            if p.shape != (count,) or not np.all(np.isfinite(p)):
                raise ParameterError(name, list(poles), f"{count} finite real poles < 0 rad/s")
            if np.any(p >= 0.0):
                # z = exp(p T) lies on or outside the unit circle: not a stable target
                raise ParameterError(name, list(poles), f"{count} poles < 0 rad/s (p >= 0 maps to |z| = "
                                     "exp(p T) >= 1, outside the unit circle: an unstable target)")
        self.lqr.check()


@dataclass(frozen=True)
class StateFeedbackDesign:
    """Result of a design: dp = -K_x x - K_z z + K_w w.

    Shapes: K_x (2, n) Pa per SI state unit of ``model``, K_z (2, 2) Pa/(m s), K_w (2, 2)
    Pa/N. ``closed_loop_poles`` are the discrete eigenvalues of the augmented loop.
    """

    model: DesignModel = field(repr=False)
    method: str
    K_x: NDArray[np.float64]
    K_z: NDArray[np.float64]
    K_w: NDArray[np.float64]
    closed_loop_poles: NDArray[np.complex128] = field(repr=False)

    @property
    def period(self) -> float:
        return self.model.period

    @property
    def K(self) -> NDArray[np.float64]:
        """The paper's K (4 x 4, Pa per bearing-state unit) for u = P_0 - K x, after allocation."""
        return ALLOCATION_MATRIX @ self.K_x[:, :N_BEARING_STATES]

    @property
    def closed_loop_poles_continuous(self) -> NDArray[np.complex128]:
        """log(z) / T of the discrete closed-loop poles (rad/s), sorted by real part."""
        return np.sort_complex(np.log(self.closed_loop_poles.astype(complex)) / self.period)


def augmented(model: DesignModel, integral_action: bool) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(Phi_a, Gamma_a): the model with z_{k+1} = z_k + T y_k appended when ``integral_action``."""
    if not integral_action:
        return model.Phi, model.Gamma_u
    n = model.n
    Phi_a = np.block([[model.Phi, np.zeros((n, 2))], [model.period * model.C, np.eye(2)]])
    return Phi_a, np.vstack([model.Gamma_u, np.zeros((2, 2))])


def _target_poles(model: DesignModel, spec: DesignSpec) -> tuple[NDArray[np.float64], str]:
    poles = list(spec.poles)
    names = "poles"
    if model.n_plant > N_BEARING_STATES:
        poles += list(spec.valve_poles)
        names += " / valve_poles"
    if spec.integral_action:
        poles += list(spec.integral_poles)
        names += " / integral_poles"
    p = np.array(poles)
    for value in p:
        if np.count_nonzero(np.isclose(p, value, rtol=1e-12, atol=0.0)) > N_INPUTS:
            raise ParameterError(names, [float(v) for v in p],
                                 f"no pole repeated more than {N_INPUTS} times (the number of inputs; "
                                 "pole placement cannot give a pole a higher multiplicity)")
    return p, names


def _place(Phi_a: NDArray[np.float64], Gamma_a: NDArray[np.float64], model: DesignModel,
           spec: DesignSpec) -> NDArray[np.float64]:
    poles_c, names = _target_poles(model, spec)
    want = np.exp(poles_c * model.period)
    with warnings.catch_warnings():
        # Tits-Yang warns that it cannot make near-coincident poles (the paper's
        # -84, -84.001, ...) well conditioned; the poles are still placed, and the
        # check below verifies where they land.
        warnings.simplefilter("ignore", UserWarning)
        import control      # python-control only for this method: the default (LQR) start-up does without it
        try:
            K_a = np.asarray(control.place(Phi_a, Gamma_a, want))
        except ValueError as err:
            raise ParameterError(names, [float(v) for v in poles_c], f"poles the method can place ({err})") from err
    # Near-coincident poles are sensitive: on the 10-state bearing + valve model Tits-Yang
    # can miss them by percent (even across the unit circle), so check where they landed.
    got = np.sort_complex(np.log(np.linalg.eigvals(Phi_a - Gamma_a @ K_a).astype(complex)) / model.period)
    miss = np.max(np.abs(got - np.sort_complex(poles_c.astype(complex))) / np.abs(np.sort_complex(
        poles_c.astype(complex))))
    if miss > PLACEMENT_TOLERANCE:
        raise ParameterError(names, [float(v) for v in poles_c],
                             f"poles the method can place accurately on the '{model.name}' model (they landed "
                             f"up to {100 * miss:.2g} % away; spread near-coincident poles apart, or use lqr)")
    return K_a


def _predictive(K_0: NDArray[np.float64], model: DesignModel, integral_action: bool) -> NDArray[np.float64]:
    """The gain K_0 of the undelayed (augmented) model applied to the state predicted ``model.delay`` samples ahead.

    xi_{k+d} = Phi^d xi_k + sum_j Phi^(d-1-j) Gamma dp_{k-d+j} (the commands on their way are
    known), so dp_k = -K_0 xi_{k+d|k} gives the undelayed loop's poles plus 2 d at z = 0: the
    pole placement acts on the shaft as designed, one delay later. Columns are ordered as
    ``augmented(model)``: [x, dp_{k-d} .. dp_{k-1}, z].
    """
    d = model.delay
    if d == 0:
        return K_0
    Phi, Gamma = augmented(model.undelayed(), integral_action)
    n0 = model.n_plant
    K = np.zeros((K_0.shape[0], Phi.shape[0] + 2 * d))
    ahead = K_0 @ np.linalg.matrix_power(Phi, d)
    K[:, :n0], K[:, n0 + 2 * d:] = ahead[:, :n0], ahead[:, n0:]
    for j in range(d):
        K[:, n0 + 2 * j:n0 + 2 * j + 2] = K_0 @ np.linalg.matrix_power(Phi, d - 1 - j) @ Gamma
    return K


def _lqr(Phi_a: NDArray[np.float64], Gamma_a: NDArray[np.float64], model: DesignModel,
         spec: DesignSpec) -> NDArray[np.float64]:
    w = spec.lqr
    q = [w.displacement, w.velocity, w.displacement, w.velocity] + [0.0] * (model.n - N_BEARING_STATES)
    if spec.integral_action:
        q += [w.integral, w.integral]
    Q, R = np.diag(q), w.pressure * np.eye(2)
    try:
        K_a, _, _ = dlqr(Phi_a, Gamma_a, Q, R)     # control.dlqr(method="scipy"); slycot's fails here
    except (ValueError, np.linalg.LinAlgError) as err:
        raise ParameterError("lqr_*_weight", [w.displacement, w.velocity, w.integral, w.pressure],
                             f"weights with a stabilising LQR solution ({err})") from err
    return np.asarray(K_a)


def design(model: DesignModel, spec: DesignSpec) -> StateFeedbackDesign:
    """Design the gains for ``model`` as ``spec`` asks.

    Raises:
        ParameterError: the design cannot be made (poles not placeable, an uncontrollable
            model, weights without a stabilising solution); the message names the parameter.
    """
    if model.name not in DESIGN_MODELS:
        raise ParameterError("design_model", model.name, f"one of {list(DESIGN_MODELS)}")
    stuck = [z for z in uncontrollable_modes(*augmented(model.undelayed(), spec.integral_action)) if abs(z) >= 1.0]
    Phi_a, Gamma_a = augmented(model, spec.integral_action)
    if stuck:
        raise ParameterError("design_model", model.name, "a model whose unstable modes the pressures can move "
                             f"(uncontrollable: z = {', '.join(f'{z:.4g}' for z in stuck)})")
    if spec.method == "pole_placement":
        u = model.undelayed()
        K_a = _predictive(_place(*augmented(u, spec.integral_action), u, spec), model, spec.integral_action)
    else:
        K_a = _lqr(Phi_a, Gamma_a, model, spec)
    n = model.n
    K_x, K_z = K_a[:, :n], (K_a[:, n:] if spec.integral_action else np.zeros((2, 2)))
    # Feedforward: the static dp whose force cancels the load's, dp = -pinv(B_u G_n(0)) B_w w.
    # For the bearing model the load and dp enter the same channels, so this also cancels
    # the load exactly in the discrete model within one period.
    K_w = -np.linalg.pinv(model.B_u[:N_BEARING_STATES] if model.n_plant == N_BEARING_STATES
                          else _static_force_map(model)) @ model.B_w[:N_BEARING_STATES]
    poles_z = np.linalg.eigvals(Phi_a - Gamma_a @ K_a)
    if np.max(np.abs(poles_z)) >= 1.0:
        raise ParameterError("design_method", spec.method, "a design whose sampled loop is stable "
                             f"(largest |z| = {np.max(np.abs(poles_z)):.6f})")
    return StateFeedbackDesign(model=model, method=spec.method, K_x=K_x, K_z=K_z, K_w=K_w,
                               closed_loop_poles=np.asarray(poles_z, dtype=complex))


def _static_force_map(model: DesignModel) -> NDArray[np.float64]:
    """d(bearing state derivative)/d(dp command) in steady state of the valves: B_dp G_n(0)."""
    nb = N_BEARING_STATES
    A_vv, B_v = model.A[nb:, nb:], model.B_u[nb:]         # continuous, undelayed
    valve_state_per_dp = -np.linalg.solve(A_vv, B_v)          # steady valve states per unit dp
    return model.A[:nb, nb:] @ valve_state_per_dp
