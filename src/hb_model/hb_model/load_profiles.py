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


@dataclass(frozen=True)
class RecordedLoad:
    """A recorded load played back: W and theta held from each recorded time to the next.

    ``load_file`` is a CSV table with the columns ``t_s, W_N, theta_rad`` (a header line
    starting with '#' or a letter is skipped), times strictly increasing; before the
    first time the load is zero, after the last the last value holds. ``ros2 run
    hb_experiments export_load <bag>`` writes such a table from a recorded run's
    /bearing/load, so a run can be repeated under the load another run saw.
    """

    load_file: str = ""

    def __post_init__(self) -> None:
        import numpy as np
        try:
            table = np.loadtxt(self.load_file, delimiter=",", comments="#", ndmin=2,
                               skiprows=_header_lines(self.load_file))
        except (OSError, ValueError) as err:
            raise ParameterError("load_file", self.load_file, f"a readable CSV table t_s,W_N,theta_rad ({err})") \
                from err
        if table.shape[1] != 3 or table.shape[0] < 1 or not np.all(np.isfinite(table)) \
                or np.any(np.diff(table[:, 0]) <= 0.0) or np.any(table[:, 1] < 0.0):
            raise ParameterError("load_file", self.load_file,
                                 "rows t_s,W_N,theta_rad with finite values, increasing times and W >= 0")
        object.__setattr__(self, "_table", table)

    def at(self, t: float) -> tuple[float, float]:
        import numpy as np
        table = self._table  # type: ignore[attr-defined]
        # the small tolerance keeps t = k T (a float product) on its own recorded row
        i = int(np.searchsorted(table[:, 0], t + 1e-12, side="right")) - 1
        if i < 0:
            return 0.0, float(table[0, 2])
        return float(table[i, 1]), float(table[i, 2])


def _header_lines(path: str) -> int:
    with open(path) as f:
        first = f.readline().strip()
    return 1 if first and (first[0].isalpha()) else 0


LOAD_PROFILES["recorded"] = RecordedLoad
