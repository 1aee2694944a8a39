"""Inverse valve model: pressure command (Pa) to valve voltage (V), one filter per valve.

Each valve k has a model G_k of its own (commissioning identifies the four), calibrated
about the safe point as the simulated rig's valves are (``hb_model.valve.safe_point_offsets``):
p = G_k v + o_k. The driver inverts that, v = H_k (p - o_k), with H_k built from G_k as below.

G(s) of Eq. 12 is strictly proper, so G^-1(s) is improper. The driver realises

    H(s) = G^-1(s) * (w_c / (s + w_c))^r,   r = relative degree of G,

which is biproper and equals G^-1 below the roll-off corner w_c. H is discretised
at the command period by the bilinear (Tustin) map, which keeps its frequency
response: in series with the ZOH-sampled valve, a pressure step is followed in one
period without overshoot, where a ZOH-discretised H overshoots by ~30 % at
w_c = 2000 rad/s (``test_inverse_valve`` measures both). Voltages are then clamped
to the valve's input range.

``inverse_model: static`` replaces H by the DC inverse 1/G(0): the valve's dynamics
are then left in the loop, for a controller designed on the bearing + valve model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np
from numpy.typing import NDArray

from hb_model.errors import ParameterError, require_range
from hb_model.sampling import tustin
from hb_model.units import PA_PER_BAR
from hb_model.valve import ValveModel, VoltageRange, controllable_canonical

if TYPE_CHECKING:       # python-control is for analysis only: the driver does not load it
    import control

N_VALVES = 4
INVERSE_MODELS = ("dynamic", "static")


def inverse_polynomials(valve: ValveModel, rolloff_corner: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(numerator, denominator) of H(s) = G^-1(s) (w_c/(s + w_c))^r in V/Pa, descending powers of s.

    Args:
        valve: the valve model G.
        rolloff_corner: w_c (rad/s), > 0.

    Raises:
        ParameterError: naming ``rolloff_corner`` unless w_c is finite and > 0.
    """
    w_c = require_range("rolloff_corner", rolloff_corner, 0.0, np.inf, low_open=True, high_open=True)
    num, den = np.asarray(valve.denominator, float), np.asarray(valve.numerator_bar_per_v, float) * PA_PER_BAR
    for _ in range(valve.relative_degree):
        num, den = np.polymul(num, np.array([w_c])), np.polymul(den, np.array([1.0, w_c]))
    return num, den


def inverse_transfer_function(valve: ValveModel, rolloff_corner: float) -> control.TransferFunction:
    """H(s) of ``inverse_polynomials`` as a python-control object (imports python-control: analysis code)."""
    import control
    return control.tf(*inverse_polynomials(valve, rolloff_corner))


class InverseValveBank:
    """Four independent discrete inverse-valve filters, one per valve, with output clamping.

    Args:
        valves: the valve models G_1..G_4 (recess 1..4, all of one order), or one model G shared by the four.
        period: command period T (s).
        rolloff_corner: w_c (rad/s).
        voltage_limits: (v_min, v_max) of the valves' input (V); ValueError unless finite, v_min < v_max.
        inverse_model: ``dynamic`` (H_k above) or ``static`` (1/G_k(0)).
        pressure_offset: o_k (Pa, 4) of each valve's calibration p = G_k v + o_k
            (``hb_model.valve.safe_point_offsets``); default 0, which is the shared model's.

    Raises:
        ParameterError: an unknown ``inverse_model``, not four valves of one order, an offset that is not a finite
            4-vector, or a roll-off corner that is not > 0.
    """

    def __init__(self, valves: ValveModel | Sequence[ValveModel], period: float, rolloff_corner: float,
                 voltage_limits: tuple[float, float], inverse_model: str = "dynamic",
                 pressure_offset: Sequence[float] | NDArray[np.float64] | None = None) -> None:
        if inverse_model not in INVERSE_MODELS:
            raise ParameterError("inverse_model", inverse_model, f"one of {list(INVERSE_MODELS)}")
        self.voltage_limits = VoltageRange.of(*voltage_limits)
        models = (valves,) * N_VALVES if isinstance(valves, ValveModel) else tuple(valves)
        if len(models) != N_VALVES or len({len(v.denominator) for v in models}) != 1:
            raise ParameterError("valves", len(models), f"{N_VALVES} valve models of the same order")
        self.valves = models
        offset = np.zeros(N_VALVES) if pressure_offset is None else np.array(pressure_offset, dtype=float)
        if offset.shape != (N_VALVES,) or not np.all(np.isfinite(offset)):
            raise ParameterError("pressure_offset", pressure_offset, f"a finite {N_VALVES}-vector (Pa)")
        self.pressure_offset = offset
        """o_k (Pa, 4): valve k is driven with H_k (p - o_k)"""
        filters = [_Filter.of(v, period, rolloff_corner, inverse_model) for v in models]
        self._Phi = np.stack([f.Phi for f in filters])
        self._Gamma = np.stack([f.Gamma for f in filters])
        self._C = np.stack([f.C for f in filters])
        self._D = np.array([f.D for f in filters])
        # State per unit constant input, to settle the filters: x = Phi x + Gamma u.
        self._x_per_unit = np.stack([f.x_per_unit for f in filters])
        # The four filters as one block-diagonal system, state X = [x_1, .., x_4] (valve by valve), in one
        # product per command: [v_raw; X_next] = step @ [X; p - o] (each numpy call costs more than its
        # arithmetic here).
        n_h = self._Phi.shape[1]
        self._n_states = N_VALVES * n_h
        self._step = np.zeros((N_VALVES + self._n_states, self._n_states + N_VALVES))
        for k, f in enumerate(filters):
            rows, cols = slice(N_VALVES + k * n_h, N_VALVES + (k + 1) * n_h), slice(k * n_h, (k + 1) * n_h)
            self._step[k, cols], self._step[k, self._n_states + k] = f.C, f.D
            self._step[rows, cols], self._step[rows, self._n_states + k] = f.Phi, f.Gamma
        self._input = np.zeros(self._n_states + N_VALVES)
        """[X; p - o]: the filter states live here between commands"""
        self.initialised = False

    @property
    def filter_matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                                       NDArray[np.float64]]:
        """(Phi (4, n_h, n_h), Gamma (4, n_h), C (4, n_h), D (4,)): valve k's discrete filter x+ = Phi[k] x +
        Gamma[k] u, v = C[k] x + D[k] u from u = p_k - o_k (Pa) to volts (n_h = 0 for static)."""
        return self._Phi, self._Gamma, self._C, self._D

    @property
    def step_matrix(self) -> NDArray[np.float64]:
        """The four filters as one block-diagonal system, (4 + 4 n_h, 4 n_h + 4): [v_raw; X_next] = M @ [X; u],
        X = [x_1, .., x_4] valve by valve, u = p - o (Pa, 4), v_raw the unclamped voltages (V). Read-only."""
        view = self._step.view()
        view.flags.writeable = False
        return view

    def voltage_for_pressure(self, pressure: float | NDArray[np.float64]) -> NDArray[np.float64]:
        """The steady-state voltages (V, 4) that hold ``pressure`` (Pa, scalar or 4) on each modelled valve,
        (p - o_k) / G_k(0); at the bias pressure, the safe voltage on every valve."""
        return (np.asarray(pressure, float) - self.pressure_offset) / np.array([v.dc_gain for v in self.valves])

    def reset(self, pressure: NDArray[np.float64]) -> None:
        """Settle every filter at the steady state for ``pressure`` (Pa, 4)."""
        u = np.asarray(pressure, float) - self.pressure_offset
        self._input[:self._n_states] = (u[:, None] * self._x_per_unit).ravel()
        self.initialised = True

    def update(self, pressure: NDArray[np.float64], applied: bool = True,
               added: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], bool]:
        """Voltages (V, 4) for this period's pressure command (Pa, 4), and whether any was clamped.

        ``added`` (V, 4): volts added to the inverse's output before the voltage limits (an
        identification signal, ``command_excitation``); the filters do not see it.

        The first command settles the filters on itself, so start-up has no transient.
        With ``applied`` false (the rig holds its safe voltages, ``hb_core.applied_output``)
        the filters are held settled on ``pressure`` instead, which the controller then makes
        the safe (bias) pressure: they track the output the valves actually get.
        The caller guarantees a finite 4-vector.
        """
        if not applied or not self.initialised:
            self.reset(pressure)
        u, k = self._input, self._n_states
        np.subtract(pressure, self.pressure_offset, out=u[k:])
        out = self._step.dot(u)
        u[:k] = out[N_VALVES:]
        return self.voltage_limits.clip(out[:N_VALVES] if added is None else out[:N_VALVES] + added)


@dataclass(frozen=True)
class _Filter:
    """One valve's discrete inverse: x+ = Phi x + Gamma u, v = C x + D u (V/Pa), and its state per unit input."""

    Phi: NDArray[np.float64]
    Gamma: NDArray[np.float64]
    C: NDArray[np.float64]
    D: float
    x_per_unit: NDArray[np.float64]

    @classmethod
    def of(cls, valve: ValveModel, period: float, rolloff_corner: float, inverse_model: str) -> _Filter:
        """H of ``inverse_polynomials`` by Tustin (``dynamic``), or the pure gain 1/G(0) (``static``)."""
        if inverse_model == "static":       # no filter state
            return cls(np.zeros((0, 0)), np.zeros(0), np.zeros(0), 1.0 / valve.dc_gain, np.zeros(0))
        Phi, Gamma, C, D = tustin(*controllable_canonical(*inverse_polynomials(valve, rolloff_corner)), period)
        x_per_unit = np.asarray(np.linalg.solve(np.eye(Phi.shape[0]) - Phi, Gamma[:, 0]), dtype=np.float64)
        return cls(Phi, Gamma[:, 0], C[0], float(D[0, 0]), x_per_unit)
