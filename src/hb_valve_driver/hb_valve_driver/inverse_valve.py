"""Inverse valve model: pressure command (Pa) to valve voltage (V), one filter per valve.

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

from typing import TYPE_CHECKING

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
    """Four independent discrete inverse-valve filters with output clamping.

    Args:
        valve: the valve model G (shared by the four valves).
        period: command period T (s).
        rolloff_corner: w_c (rad/s).
        voltage_limits: (v_min, v_max) of the valves' input (V); ValueError unless finite, v_min < v_max.
        inverse_model: ``dynamic`` (H above) or ``static`` (1/G(0)).
    """

    def __init__(self, valve: ValveModel, period: float, rolloff_corner: float,
                 voltage_limits: tuple[float, float], inverse_model: str = "dynamic") -> None:
        if inverse_model not in INVERSE_MODELS:
            raise ParameterError("inverse_model", inverse_model, f"one of {list(INVERSE_MODELS)}")
        self.voltage_limits = VoltageRange.of(*voltage_limits)
        self.valve = valve
        if inverse_model == "dynamic":
            Phi, Gamma, C, D = tustin(*controllable_canonical(*inverse_polynomials(valve, rolloff_corner)), period)
            self._Phi, self._Gamma, self._C, self._D = Phi, Gamma[:, 0], C[0], float(D[0, 0])
            # State per unit constant input, to settle the filters: x = Phi x + Gamma u.
            self._x_per_unit = np.linalg.solve(np.eye(self._Phi.shape[0]) - self._Phi, self._Gamma)
        else:       # a pure gain: no filter state
            self._Phi, self._Gamma, self._C = np.zeros((0, 0)), np.zeros(0), np.zeros(0)
            self._D, self._x_per_unit = 1.0 / valve.dc_gain, np.zeros(0)
        # The four filters as one system, state X = [x_1, .., x_4] (valve by valve), in one product
        # per command: [v_raw; X_next] = step @ [X; p] (each numpy call costs more than its arithmetic here).
        n_h, eye = self._Phi.shape[0], np.eye(N_VALVES)
        self._step = np.block([[np.kron(eye, self._C[None, :]), self._D * eye],
                               [np.kron(eye, self._Phi), np.kron(eye, self._Gamma[:, None])]])
        self._input = np.zeros(N_VALVES * n_h + N_VALVES)
        """[X; p]: the filter states live here between commands"""
        self._n_states = N_VALVES * n_h
        self.initialised = False

    @property
    def filter_matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]:
        """(Phi (n_h, n_h), Gamma (n_h,), C (n_h,), D) of each valve's discrete filter (V/Pa; n_h = 0 for static)."""
        return self._Phi, self._Gamma, self._C, self._D

    def reset(self, pressure: NDArray[np.float64]) -> None:
        """Settle every filter at the steady state for ``pressure`` (Pa, 4)."""
        self._input[:self._n_states] = np.outer(np.asarray(pressure, float), self._x_per_unit).ravel()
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
        u[k:] = pressure
        out = self._step.dot(u)
        u[:k] = out[N_VALVES:]
        return self.voltage_limits.clip(out[:N_VALVES] if added is None else out[:N_VALVES] + added)
