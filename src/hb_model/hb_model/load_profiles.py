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
from hb_model.prbs import PrbsPair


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


@dataclass(frozen=True)
class MillingLoad:
    """Cutting-force pulses: W during the first ``duty_cycle`` of every tooth period.

    A milling cutter with z teeth at n rev/s loads the spindle bearing with one pulse
    per tooth engagement, at the tooth-passing frequency f = z n (Hz), in a direction
    fixed by the feed (``angle``), from ``start`` for ``duration``.
    """

    magnitude: float = 100.0
    angle: float = math.radians(35.0)
    start: float = 0.1
    duration: float = 0.5
    frequency: float = 50.0
    duty_cycle: float = 0.3

    def __post_init__(self) -> None:
        require_range("load_magnitude", self.magnitude, 0.0, math.inf, high_open=True)
        require_range("load_frequency", self.frequency, 0.0, math.inf, low_open=True, high_open=True)
        require_range("load_duty_cycle", self.duty_cycle, 0.0, 1.0, low_open=True)

    def at(self, t: float) -> tuple[float, float]:
        if not self.start <= t < self.start + self.duration:
            return 0.0, self.angle
        phase = ((t - self.start) * self.frequency) % 1.0
        return (self.magnitude if phase < self.duty_cycle else 0.0), self.angle


@dataclass(frozen=True)
class UnbalanceLoad:
    """Rotating unbalance: W = m e omega^2, turning with the shaft at omega (rad/s).

    ``mass_eccentricity`` is m e (kg m), ``speed`` the shaft speed omega (rad/s), ``angle``
    the unbalance's angle at ``start``.
    """

    mass_eccentricity: float = 1.0e-3
    speed: float = 3000.0 * 2.0 * math.pi / 60.0
    angle: float = 0.0
    start: float = 0.1
    duration: float = 0.5

    def __post_init__(self) -> None:
        require_range("unbalance_mass_eccentricity", self.mass_eccentricity, 0.0, math.inf, high_open=True)
        require_range("speed", self.speed, 0.0, math.inf, high_open=True)   # rad/s

    @property
    def magnitude(self) -> float:
        """m e omega^2 (N)."""
        return self.mass_eccentricity * self.speed**2

    def at(self, t: float) -> tuple[float, float]:
        if not self.start <= t < self.start + self.duration:
            return 0.0, self.angle
        return self.magnitude, self.angle + self.speed * (t - self.start)


@dataclass(frozen=True)
class RampLoad(StepLoad):
    """W rising linearly from 0 at ``start`` to ``magnitude`` at ``start + duration``, then held."""

    def __post_init__(self) -> None:
        super().__post_init__()
        require_range("load_duration", self.duration, 0.0, math.inf, low_open=True, high_open=True)

    def at(self, t: float) -> tuple[float, float]:
        ramp = min(max((t - self.start) / self.duration, 0.0), 1.0)
        return self.magnitude * ramp, self.angle


@dataclass(frozen=True)
class PrbsLoad:
    """A force whose x and y components are two independent maximum-length PRBS of +-``magnitude``.

    One bit per 1 / ``frequency`` s from ``start`` for ``duration``; the y sequence is the
    x one shifted by half its period, so the two are uncorrelated. The excitation that
    makes the film identifiable from a closed-loop record (``hb_sysid.film_fit``).
    """

    magnitude: float = 100.0
    start: float = 0.0
    duration: float = math.inf
    frequency: float = 200.0
    order: int = 12

    def __post_init__(self) -> None:
        require_range("load_magnitude", self.magnitude, 0.0, math.inf, high_open=True)
        require_range("load_frequency", self.frequency, 0.0, math.inf, low_open=True, high_open=True)
        object.__setattr__(self, "_pair", PrbsPair(self.frequency, self.start, self.duration, self.order))

    def at(self, t: float) -> tuple[float, float]:
        bx, by = self._pair.at(t)     # type: ignore[attr-defined]
        wx, wy = self.magnitude * bx, self.magnitude * by
        return math.hypot(wx, wy), math.atan2(wy, wx)


LOAD_PROFILES: dict[str, type] = {"none": NoLoad, "step": StepLoad, "rotating": RotatingLoad,
                                  "milling": MillingLoad, "unbalance": UnbalanceLoad, "ramp": RampLoad,
                                  "prbs": PrbsLoad}


@dataclass(frozen=True)
class LoadSettings:
    """Every load parameter of the plant, SI (the ``load_*`` parameters after unit conversion)."""

    magnitude: float = 100.0
    """W (N)"""
    angle: float = math.radians(35.0)
    """theta (rad)"""
    start: float = 0.1
    """s"""
    duration: float = 0.5
    """s"""
    frequency: float = 10.0
    """rotation ('rotating') or tooth-passing ('milling') frequency, bit rate ('prbs') (Hz)"""
    duty_cycle: float = 0.3
    """fraction of a tooth period the tooth cuts ('milling')"""
    mass_eccentricity: float = 1.0e-3
    """m e of the unbalance (kg m)"""
    shaft_speed: float = 3000.0 * 2.0 * math.pi / 60.0
    """omega (rad/s)"""
    load_file: str = ""
    """CSV table t_s,W_N,theta_rad of the 'recorded' profile"""


def make_load_profile(name: str, s: LoadSettings) -> LoadProfile:
    """Build the profile named ``name`` from the plant's load settings.

    Raises:
        ParameterError: unknown name or a value out of range.
    """
    if name == "none":
        return NoLoad()
    if name == "prbs":
        return PrbsLoad(magnitude=s.magnitude, start=s.start, duration=s.duration, frequency=s.frequency)
    if name == "step":
        return StepLoad(magnitude=s.magnitude, angle=s.angle, start=s.start, duration=s.duration)
    if name == "rotating":
        return RotatingLoad(magnitude=s.magnitude, angle=s.angle, start=s.start, duration=s.duration,
                            frequency=s.frequency)
    if name == "milling":
        return MillingLoad(magnitude=s.magnitude, angle=s.angle, start=s.start, duration=s.duration,
                           frequency=s.frequency, duty_cycle=s.duty_cycle)
    if name == "unbalance":
        return UnbalanceLoad(mass_eccentricity=s.mass_eccentricity, speed=s.shaft_speed, angle=s.angle,
                             start=s.start, duration=s.duration)
    if name == "ramp":
        return RampLoad(magnitude=s.magnitude, angle=s.angle, start=s.start, duration=s.duration)
    if name == "recorded":
        return RecordedLoad(s.load_file)
    raise ParameterError("load_profile", name, f"one of {sorted(LOAD_PROFILES)}")


@dataclass(frozen=True)
class RecordedLoad:
    """A recorded load played back: W and theta held from each recorded time to the next.

    ``load_file`` is a CSV table with the columns ``t_s, W_N, theta_rad`` (a header line
    starting with '#' or a letter is skipped), times strictly increasing; before the
    first time the load is zero, after the last the last value holds. ``ros2 run
    hb_bag export_load <bag>`` writes such a table from a recorded run's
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
