"""Proportional pressure valve: the identified model G(s) of paper Eq. 12.

G(s) = (3300.9 s + 5609.6) / (s^2 + 943.8 s + 1132.7) maps valve voltage (V) to
restrictor-input pressure in bar; ``ValveModel`` keeps the paper's coefficients as
identified and converts to Pa at its outputs, so everything outside sees Pa/V.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, Sequence

import numpy as np
from numpy.typing import NDArray

from hb_model.errors import ParameterError
from hb_model.limits import clip_floats
from hb_model.units import PA_PER_BAR

if TYPE_CHECKING:       # python-control is for design code only: a node importing this module does not load it
    import control

PAPER_NUMERATOR_BAR_PER_V: tuple[float, ...] = (3300.9, 5609.6)
PAPER_DENOMINATOR: tuple[float, ...] = (1.0, 943.8, 1132.7)


class StateSpace(NamedTuple):
    """A continuous SISO realisation dx/dt = A x + B u, y = C x + D u (numpy arrays, 2-D)."""

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]


def controllable_canonical(numerator: NDArray[np.float64] | tuple[float, ...],
                           denominator: NDArray[np.float64] | tuple[float, ...]) -> StateSpace:
    """The controller canonical realisation of num(s)/den(s) (descending powers; len(num) <= len(den) >= 2).

    The same matrices as ``scipy.signal.tf2ss`` (and so ``control.tf2ss(..., method="scipy")``), in
    numpy alone: scipy.signal takes longer to import than a node may take to start.

    Raises:
        ValueError: an improper num/den or a denominator of order 0.
    """
    den = np.trim_zeros(np.atleast_1d(np.asarray(denominator, float)), "f")
    num = np.atleast_1d(np.asarray(numerator, float))
    num, den = num / den[0], den / den[0]
    nonzero = np.flatnonzero(np.abs(num) > 1e-14)
    num = num[nonzero[0]:] if nonzero.size else num[-1:]
    k = den.size
    if num.size > k or k < 2:
        raise ValueError(f"need len(num) {num.size} <= len(den) {k} and len(den) >= 2")
    num = np.concatenate([np.zeros(k - num.size), num])[None, :]
    A = np.r_[-den[None, 1:], np.eye(k - 2, k - 1)]
    return StateSpace(A, np.eye(k - 1, 1), num[:, 1:] - np.outer(num[:, 0], den[1:]), num[:, :1].copy())


class VoltageRange(NamedTuple):
    """The valves' input range [low, high] (V): every voltage sent to a valve lies in it."""

    low: float
    high: float

    @classmethod
    def of(cls, low: float, high: float) -> VoltageRange:
        """The range [low, high]; raises ValueError unless both are finite and low < high."""
        lo, hi = float(low), float(high)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"voltage range [{low!r}, {high!r}] V: need finite low < high")
        return cls(lo, hi)

    def clip(self, voltage: NDArray[np.float64]) -> tuple[NDArray[np.float64], bool]:
        """``voltage`` clipped into the range, and whether any element was clipped."""
        clipped, hit = clip_floats(np.asarray(voltage, dtype=float).tolist(), self.low, self.high)
        return np.array(clipped), hit


@dataclass(frozen=True)
class ValveModel:
    """G(s) = num(s) / den(s), coefficients in descending powers of s.

    ``numerator_bar_per_v`` is in bar/V (as identified); ``den`` is monic-normalised.
    """

    numerator_bar_per_v: tuple[float, ...] = PAPER_NUMERATOR_BAR_PER_V
    denominator: tuple[float, ...] = PAPER_DENOMINATOR

    def __post_init__(self) -> None:
        num, den = np.asarray(self.numerator_bar_per_v, float), np.asarray(self.denominator, float)
        if den.ndim != 1 or den.size < 2 or den[0] == 0.0 or not np.all(np.isfinite(den)):
            raise ParameterError("valve_denominator", list(den),
                                 "finite coefficients, highest power first, leading one non-zero, order >= 1")
        if num.ndim != 1 or num.size == 0 or num.size >= den.size or not np.all(np.isfinite(num)):
            raise ParameterError("valve_numerator", list(num),
                                 f"finite coefficients, fewer than the denominator's {den.size} "
                                 "(a strictly proper G: a valve has no direct feed-through)")
        if np.any(np.real(np.roots(den)) >= 0.0):
            raise ParameterError("valve_denominator", list(den), "a stable denominator (all roots in Re s < 0)")
        if self.dc_gain == 0.0:
            raise ParameterError("valve_numerator", list(num), "a non-zero DC gain")

    @property
    def transfer_function(self) -> control.TransferFunction:
        """G(s) in Pa/V, as a python-control object (imports python-control: design and analysis code)."""
        import control
        return control.tf(np.asarray(self.numerator_bar_per_v) * PA_PER_BAR, self.denominator)

    @property
    def dc_gain(self) -> float:
        """G(0) (Pa/V)."""
        return float(self.numerator_bar_per_v[-1] / self.denominator[-1] * PA_PER_BAR)

    def state_space(self) -> StateSpace:
        """A minimal continuous realisation of G(s) (Pa/V): ``control.tf2ss(G, method="scipy")``'s matrices."""
        return controllable_canonical(np.asarray(self.numerator_bar_per_v) * PA_PER_BAR, self.denominator)

    @property
    def relative_degree(self) -> int:
        """Order of the denominator minus that of the numerator (>= 1)."""
        return len(self.denominator) - len(self.numerator_bar_per_v)

    def voltage_for_pressure(self, pressure: float) -> float:
        """Steady-state voltage (V) that holds ``pressure`` (Pa)."""
        return pressure / self.dc_gain


def perturbed_valve(valve: ValveModel, gain_scale: float = 1.0,
                    pole_scale: tuple[float, ...] | None = None) -> ValveModel:
    """``valve`` with its DC gain times ``gain_scale`` and each pole times ``pole_scale``.

    The zeros stay. Poles are taken in order of increasing real part (Eq. 12: the fast
    pole -942.6 rad/s first, then the slow one -1.202 rad/s); they must be real.

    Raises:
        ParameterError: a scale that is not finite and > 0, a wrong count, or complex poles.
    """
    den = np.asarray(valve.denominator, float)
    poles = np.roots(den)
    if np.any(np.abs(poles.imag) > 1e-9 * np.abs(poles)):
        raise ParameterError("valve_denominator", list(den), "real poles (to scale them one by one)")
    poles = np.sort(poles.real)
    scale = np.ones(poles.size) if pole_scale is None else np.asarray(pole_scale, float)
    if scale.shape != poles.shape or not np.all(np.isfinite(scale) & (scale > 0)):
        raise ParameterError("valve_pole_scale", list(np.atleast_1d(scale)), f"{poles.size} finite factors > 0")
    if not (np.isfinite(gain_scale) and gain_scale > 0):
        raise ParameterError("valve_gain_scale", gain_scale, "a finite factor > 0")
    new_den = np.poly(poles * scale) * den[0]
    num = np.asarray(valve.numerator_bar_per_v, float)
    dc_bar = valve.dc_gain / PA_PER_BAR * gain_scale
    new_num = num * (dc_bar * new_den[-1] / num[-1])
    return ValveModel(numerator_bar_per_v=tuple(float(c) for c in new_num),
                      denominator=tuple(float(c) for c in new_den))


def steady_state(sys: StateSpace, u: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """State x with A x + B u = 0 for a constant input u (continuous-time ``sys``)."""
    return np.asarray(-np.linalg.solve(sys.A, sys.B @ np.atleast_1d(u)), dtype=float)


def safe_point_offsets(valves: Sequence[ValveModel], model: ValveModel, bias_pressure: float) -> NDArray[np.float64]:
    """Pressure offsets o_k (Pa, one per valve) that calibrate each valve about the safe point.

    Valve k gives p = G_k v + o_k with o_k = P_0 - G_k(0) v_safe, where v_safe = P_0 / G(0) is the safe voltage
    of the shared ``model`` G: the safe voltage holds ``bias_pressure`` P_0 (Pa) on every valve, so
    p = P_0 + G_k (v - v_safe). o_k is exactly 0 for a valve equal to ``model``.
    """
    safe = model.voltage_for_pressure(bias_pressure)
    offsets = bias_pressure - np.array([v.dc_gain for v in valves]) * safe
    offsets[[v == model for v in valves]] = 0.0
    return offsets
