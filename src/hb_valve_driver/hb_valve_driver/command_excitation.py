"""A known signal added to the four valve voltages, for identification while the loop runs (no ROS import).

voltage added at the sample stamped t (s) = ``voltage_x`` * b_x(t) + ``voltage_y`` * b_y(t) (V, per valve),
with (b_x, b_y) the two uncorrelated +-1 sequences of ``hb_model.prbs.PrbsPair`` at ``bit_rate`` from
``start`` for ``duration`` (0 outside). The signal depends on the stamps alone, so an identification
regenerates it from a record's stamps and these parameters (``series``): it is independent of the
sensor noise, and so an instrument for a closed-loop fit. Examples: valve 2 alone,
``voltage_x = [0, a, 0, 0]``; the film on both axes, ``voltage_x = [-a, 0, a, 0]`` (dp_x = P3 - P1) and
``voltage_y = [0, -a, 0, a]`` (dp_y = P4 - P2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from hb_core.param_spec import ParamSpec
from hb_model.prbs import PrbsPair
from numpy.typing import NDArray

__all__ = ["EXCITATION_PARAMETERS", "CommandExcitation", "excitation_from_parameters"]

EXCITATION_PARAMETERS = (
    ParamSpec("excitation_voltage_x", (0.0, 0.0, 0.0, 0.0),
              "identification signal: volts added to valves 1..4 times the first PRBS (+-1); all 0: none",
              "V", low=-5.0, high=5.0, length=4, read_only=False),
    ParamSpec("excitation_voltage_y", (0.0, 0.0, 0.0, 0.0),
              "identification signal: volts added to valves 1..4 times the second PRBS, uncorrelated with the "
              "first", "V", low=-5.0, high=5.0, length=4, read_only=False),
    ParamSpec("excitation_bit_rate", 200.0, "identification signal: PRBS bits per second", "Hz",
              low=1.0, high=1.0e4, read_only=False),
    ParamSpec("excitation_start", 0.0,
              "identification signal: start, on the clock of the sample stamps (simulated time in lockstep, "
              "the host's ROS time on the rig)", "s", low=0.0, high=1.0e10, read_only=False),
    ParamSpec("excitation_duration", 0.0, "identification signal: how long it lasts from excitation_start (0: off)",
              "s", low=0.0, high=1.0e6, read_only=False),
)


@dataclass(frozen=True)
class CommandExcitation:
    """The signal of the module docstring; ``pair`` None when it is off (all volts 0 or no duration)."""

    voltage_x: NDArray[np.float64]
    voltage_y: NDArray[np.float64]
    pair: PrbsPair | None

    @property
    def active(self) -> bool:
        return self.pair is not None

    def at(self, t: float) -> NDArray[np.float64] | None:
        """Volts to add to valves 1..4 at the sample stamped ``t`` (s); None when nothing is added."""
        if self.pair is None:
            return None
        bx, by = self.pair.at(t)
        if bx == 0.0 and by == 0.0:
            return None
        return self.voltage_x * bx + self.voltage_y * by

    def series(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Volts added at each stamp of ``t`` (s, n): (n, 4), zeros where nothing was."""
        t = np.asarray(t, dtype=float)
        if self.pair is None:
            return np.zeros((t.size, 4))
        bits = self.pair.series(t)
        return np.outer(bits[:, 0], self.voltage_x) + np.outer(bits[:, 1], self.voltage_y)

    def summary(self) -> str:
        """For /diagnostics and the log."""
        if self.pair is None:
            return "off"
        return (f"x {self.voltage_x.tolist()} V, y {self.voltage_y.tolist()} V, {self.pair.rate:g} bit/s "
                f"from {self.pair.start:g} s for {self.pair.duration:g} s")


def excitation_from_parameters(p: Mapping[str, Any]) -> CommandExcitation:
    """The excitation the ``excitation_*`` parameters ``p`` describe (off unless a volt and a duration are set)."""
    vx, vy = np.array(p["excitation_voltage_x"], float), np.array(p["excitation_voltage_y"], float)
    on = p["excitation_duration"] > 0.0 and (np.any(vx) or np.any(vy))
    pair = PrbsPair(p["excitation_bit_rate"], p["excitation_start"], p["excitation_duration"]) if on else None
    return CommandExcitation(vx, vy, pair)
