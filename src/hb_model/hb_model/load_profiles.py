"""External load profiles W(t), theta(t) applied to the simulated shaft.

A profile is any object with ``at(t) -> (W, theta)``; ``LOAD_PROFILES`` maps the names
accepted by the ``load_profile`` parameter to their classes (the pattern of rosbags'
storage plugins), so a new profile is one class and one table entry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from hb_model.errors import ParameterError, require_range


class LoadProfile(Protocol):
    def at(self, t: float) -> tuple[float, float]:
        """Load magnitude W (N) and angle theta (rad) at time t (s)."""
        ...


@dataclass(frozen=True)
class NoLoad:
    """No external load."""

    def at(self, t: float) -> tuple[float, float]:
        return 0.0, 0.0


@dataclass(frozen=True)
class StepLoad:
    """W switched on at ``start`` for ``duration`` (the paper's Figure 7a: 100 N, 35 deg, 0.1 s, 0.5 s)."""

    magnitude: float = 100.0
    angle: float = math.radians(35.0)
    start: float = 0.1
    duration: float = 0.5

    def __post_init__(self) -> None:
        require_range("load_magnitude", self.magnitude, 0.0, math.inf, high_open=True)
        require_range("load_start", self.start, 0.0, math.inf, high_open=True)
        require_range("load_duration", self.duration, 0.0, math.inf, high_open=True)

    def at(self, t: float) -> tuple[float, float]:
        on = self.start <= t < self.start + self.duration
        return (self.magnitude if on else 0.0), self.angle


@dataclass(frozen=True)
class RotatingLoad:
    """A load of constant magnitude rotating at ``frequency`` (Hz) from ``start``: a shaft unbalance."""

    magnitude: float = 100.0
    angle: float = 0.0
    start: float = 0.0
    duration: float = math.inf
    frequency: float = 10.0

    def __post_init__(self) -> None:
        require_range("load_magnitude", self.magnitude, 0.0, math.inf, high_open=True)
        require_range("load_frequency", self.frequency, 0.0, math.inf, high_open=True)

    def at(self, t: float) -> tuple[float, float]:
        if not self.start <= t < self.start + self.duration:
            return 0.0, self.angle
        return self.magnitude, self.angle + 2.0 * math.pi * self.frequency * (t - self.start)


LOAD_PROFILES: dict[str, type] = {"none": NoLoad, "step": StepLoad, "rotating": RotatingLoad}


def make_load_profile(name: str, *, magnitude: float, angle: float, start: float,
                      duration: float, frequency: float) -> LoadProfile:
    """Build the profile named ``name`` from the plant's load parameters.

    Raises:
        ParameterError: unknown name or a value out of range.
    """
    if name == "none":
        return NoLoad()
    if name == "step":
        return StepLoad(magnitude=magnitude, angle=angle, start=start, duration=duration)
    if name == "rotating":
        return RotatingLoad(magnitude=magnitude, angle=angle, start=start, duration=duration, frequency=frequency)
    raise ParameterError("load_profile", name, f"one of {sorted(LOAD_PROFILES)}")
