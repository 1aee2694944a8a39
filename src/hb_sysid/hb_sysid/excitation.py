"""Excitation signals: open-loop valve identification, and the closed-loop film fit's valve excitation (no ROS import).

An excitation of the valve channel is any object with ``at(t) -> V`` (valve voltage at time t,
s -> V); ``EXCITATIONS`` maps the names the ``signal`` parameter accepts to their classes, and
``make_excitation`` builds one from the node's parameters. All signals are
``offset + amplitude * s(t)`` with |s| <= 1, and hold ``offset`` before ``start``.

``ValveForceExcitation`` is of another kind: ``at(t) -> (4,) V`` to add to the four valve
commands of the closed loop (push-pull on opposite valves), the known signal the film fit
takes its instruments from when the rig has no load device the host drives
(``hb_sysid.film_fit``, docs/film_identification.md).

- ``sine``: the paper's identification input (0.25 Hz, 1 V; section 4.2, Figure 11).
- ``chirp``: a logarithmic swept sine from ``f0`` to ``f1`` over ``duration`` (the
  paper's planned swept-sine identification), via ``scipy.signal.chirp``, repeated
  (periodic), so that a record of two sweeps splits into estimation and validation data.
- ``prbs``: a maximum-length pseudo-random binary sequence (the first of ``hb_model.prbs.PrbsPair``,
  ``scipy.signal.max_len_seq``'s sequence), one bit per ``bit_period``: flat spectrum up to about
  1 / (2 bit_period).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.signal import chirp

from hb_model.errors import ParameterError, require_range
from hb_model.prbs import PRBS_ORDER, PrbsPair
from hb_valve_driver.command_excitation import CommandExcitation


@dataclass(frozen=True)
class SineExcitation:
    offset: float = 3.0
    amplitude: float = 1.0
    frequency: float = 0.25
    start: float = 0.0

    def __post_init__(self) -> None:
        require_range("frequency", self.frequency, 0.0, math.inf, low_open=True, high_open=True)

    def at(self, t: float) -> float:
        if t < self.start:
            return self.offset
        return self.offset + self.amplitude * math.sin(2.0 * math.pi * self.frequency * (t - self.start))


@dataclass(frozen=True)
class ChirpExcitation:
    offset: float = 3.0
    amplitude: float = 1.0
    f0: float = 0.05
    f1: float = 200.0
    duration: float = 60.0
    start: float = 0.0

    def __post_init__(self) -> None:
        require_range("f0", self.f0, 0.0, math.inf, low_open=True, high_open=True)
        require_range("f1", self.f1, self.f0, math.inf, low_open=True, high_open=True)
        require_range("duration", self.duration, 0.0, math.inf, low_open=True, high_open=True)

    def at(self, t: float) -> float:
        if t < self.start:
            return self.offset
        tau = (t - self.start) % self.duration      # periodic: a second sweep validates the first
        s = chirp(tau, f0=self.f0, t1=self.duration, f1=self.f1, method="logarithmic", phi=-90.0)
        return self.offset + self.amplitude * float(s)


@dataclass(frozen=True)
class PrbsExcitation:
    offset: float = 3.0
    amplitude: float = 1.0
    bit_period: float = 0.002
    order: int = 14
    start: float = 0.0
    _pair: PrbsPair = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        require_range("bit_period", self.bit_period, 0.0, math.inf, low_open=True, high_open=True)
        require_range("prbs_order", self.order, 2, 24)
        object.__setattr__(self, "_pair", PrbsPair(1.0 / self.bit_period, self.start, math.inf, int(self.order)))

    def at(self, t: float) -> float:
        """``offset`` before ``start``, then ``offset`` +- ``amplitude`` (the first sequence of ``PrbsPair``)."""
        return self.offset + self.amplitude * self._pair.at(t)[0]


@dataclass(frozen=True)
class ValveForceExcitation:
    """Push-pull voltages (V) to add to the valve commands of the closed loop: a force on each axis.

    Two independent maximum-length PRBS of +-1, one bit per ``bit_period`` s from ``start``
    (the y sequence is the x one shifted by half its period): valve 3 (+x) gets
    +``amplitude`` s_x and valve 1 (-x) -``amplitude`` s_x, valve 4 (+y) +``amplitude`` s_y and
    valve 2 (-y) -``amplitude`` s_y; zero before ``start``. Opposite recesses move
    opposite ways, so the force on the shaft changes (about 2 x amplitude x 3.5 bar/V x beta A_e,
    140 N per axis at 0.25 V, above 2 rad/s) and the sum of the pressures does not.

    The valve driver's identification signal in its film pattern (``hb_valve_driver.command_excitation``):
    ``driver_parameters()`` are the driver's values that add this signal on the rig.
    """

    amplitude: float = 0.25
    """V on each valve"""
    bit_period: float = 0.02
    """s"""
    order: int = 12
    start: float = 0.0
    _signal: CommandExcitation = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        require_range("excitation_amplitude", self.amplitude, 0.0, math.inf, high_open=True)
        require_range("bit_period", self.bit_period, 0.0, math.inf, low_open=True, high_open=True)
        require_range("prbs_order", self.order, 2, 24)
        a = self.amplitude
        object.__setattr__(self, "_signal", CommandExcitation(
            np.array([-a, 0.0, a, 0.0]), np.array([0.0, -a, 0.0, a]),
            PrbsPair(1.0 / self.bit_period, self.start, math.inf, int(self.order))))

    def at(self, t: float) -> NDArray[np.float64]:
        """The four voltages (V) to add at time ``t`` (s), valves 1..4."""
        added = self._signal.at(t)
        return np.zeros(4) if added is None else added

    def series(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """The voltages added at each time of ``t`` (s, n): (n, 4)."""
        return self._signal.series(t)

    def driver_parameters(self, duration: float) -> dict[str, object]:
        """The valve driver's ``excitation_*`` values that add this signal from ``start`` for ``duration`` s.

        Only for the default order (12, the driver's).
        """
        if self.order != PRBS_ORDER:
            raise ValueError(f"the valve driver's sequences are of order {PRBS_ORDER}, not {self.order}")
        a = self.amplitude
        return {"excitation_voltage_x": [-a, 0.0, a, 0.0], "excitation_voltage_y": [0.0, -a, 0.0, a],
                "excitation_bit_rate": 1.0 / self.bit_period, "excitation_start": self.start,
                "excitation_duration": duration}


EXCITATIONS: dict[str, type] = {"sine": SineExcitation, "chirp": ChirpExcitation, "prbs": PrbsExcitation}


def make_excitation(name: str, *, offset: float, amplitude: float, frequency: float, f0: float, f1: float,
                    duration: float, bit_period: float, order: int, start: float = 0.0) -> object:
    """The excitation named ``name`` from the excitation node's parameters.

    Raises:
        ParameterError: unknown name or a value out of range.
    """
    if name == "sine":
        return SineExcitation(offset, amplitude, frequency, start)
    if name == "chirp":
        return ChirpExcitation(offset, amplitude, f0, f1, duration, start)
    if name == "prbs":
        return PrbsExcitation(offset, amplitude, bit_period, order, start)
    raise ParameterError("signal", name, f"one of {sorted(EXCITATIONS)}")
