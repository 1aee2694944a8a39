"""Per-channel calibration of the I/O target's sensor channels (no ROS import).

Each channel is linear: SI value = gain * raw + offset. The hardware plant applies it
to what the target sends; the rig emulator applies the inverse, so both read the same
parameter YAML and agree by construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
from hb_model.errors import ParameterError
from numpy.typing import NDArray

from hb_plant.io_layout import N_DISPLACEMENT, N_LOAD, N_PRESSURE, RawMeasurement

CHANNEL_GROUPS = {"displacement": N_DISPLACEMENT, "pressure": N_PRESSURE, "load": N_LOAD}
"""Calibrated channel groups and their channel counts (the parameters are ``<group>_gain``, ``<group>_offset``)."""


@dataclass(frozen=True)
class LinearCalibration:
    """SI = gain * raw + offset, element-wise over a group's channels."""

    gain: NDArray[np.float64]
    offset: NDArray[np.float64]

    def to_si(self, raw: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.gain * np.asarray(raw, dtype=float) + self.offset

    def to_raw(self, si: NDArray[np.float64]) -> NDArray[np.float64]:
        return (np.asarray(si, dtype=float) - self.offset) / self.gain


@dataclass(frozen=True)
class Calibrated:
    """One sample in SI units."""

    displacement: NDArray[np.float64]
    """delta_x, delta_y (m)"""
    pressure: NDArray[np.float64]
    """P_s1..P_s4 (Pa)"""
    load_force: NDArray[np.float64]
    """load cell F_x, F_y (N)"""


@dataclass(frozen=True)
class SensorCalibration:
    displacement: LinearCalibration
    pressure: LinearCalibration
    load: LinearCalibration

    _gain: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _offset: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # every channel in one product and one sum: a group at a time is three times the numpy calls, in the I/O
        # thread, for every datagram
        groups = ((self.displacement, N_DISPLACEMENT), (self.pressure, N_PRESSURE), (self.load, N_LOAD))
        object.__setattr__(self, "_gain", np.concatenate([np.broadcast_to(g.gain, n) for g, n in groups]))
        object.__setattr__(self, "_offset", np.concatenate([np.broadcast_to(g.offset, n) for g, n in groups]))

    def apply(self, m: RawMeasurement) -> Calibrated:
        si = self._gain * np.concatenate((m.displacement, m.pressure, m.load)) + self._offset
        i, j = N_DISPLACEMENT, N_DISPLACEMENT + N_PRESSURE
        return Calibrated(si[:i], si[i:j], si[j:])


def calibration_from_parameters(p: Mapping[str, Any]) -> SensorCalibration:
    """The calibration the ``<group>_gain`` / ``<group>_offset`` parameters describe.

    Raises:
        ParameterError: a gain of 0 (the channel could not be inverted).
    """
    groups = {}
    for group in CHANNEL_GROUPS:
        gain = np.asarray(p[f"{group}_gain"], dtype=float)
        if np.any(gain == 0.0):
            raise ParameterError(f"{group}_gain", list(gain), "non-zero gains")
        groups[group] = LinearCalibration(gain, np.asarray(p[f"{group}_offset"], dtype=float))
    return SensorCalibration(**groups)
