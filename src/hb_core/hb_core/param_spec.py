"""Parameter tables: what a node's parameters are, their units and allowed values.

Pure Python (no ROS import): the nodes declare these rows through ``hb_common.params``,
and tests, benchmarks and the in-process reference loop read the same rows, so a
default or a range is written once.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Iterator, Mapping, Sequence

from hb_model.bearing import N_RECESSES, PAPER_FILM, SUPPLY_PRESSURE
from hb_model.errors import ParameterError
from hb_model.valve import PAPER_DENOMINATOR, PAPER_NUMERATOR_BAR_PER_V


@dataclass(frozen=True)
class ParamSpec:
    """One parameter.

    Attributes:
        name: the ROS parameter name.
        default: its default (its type fixes the parameter type).
        description: what it is; the unit goes in ``unit``.
        unit: SI unit (or the non-SI unit its name carries, e.g. ``_deg``).
        low, high: inclusive range for numbers (each element of an array).
        choices: allowed strings.
        length: required array length (None: any non-empty).
        read_only: fixed after start-up (values that need a re-design or a restart).
    """

    name: str
    default: Any
    description: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    length: int | None = None
    read_only: bool = True

    def allowed(self) -> str:
        if self.choices is not None:
            return f"one of {list(self.choices)}"
        if isinstance(self.default, bool):
            return "true or false"
        if isinstance(self.default, str):
            return "any text"
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        rng = f"[{lo}, {hi}]" + (f" {self.unit}" if self.unit else "")
        if isinstance(self.default, (list, tuple)):
            n = f"{self.length} " if self.length else "1 or more "
            if self.default and isinstance(self.default[0], str):
                return f"{n}names"
            return f"{n}finite values in {rng}"
        return rng

    def check(self, value: Any) -> None:
        """Raise ParameterError if ``value`` is not allowed."""
        if self.choices is not None:
            if value not in self.choices:
                raise ParameterError(self.name, value, self.allowed())
            return
        if isinstance(value, (bool, str)):
            return
        values = list(value) if isinstance(value, (list, tuple)) else [value]
        if isinstance(self.default, (list, tuple)):
            if (self.length is not None and len(values) != self.length) or not values:
                raise ParameterError(self.name, values, self.allowed())
            if all(isinstance(v, str) for v in values):
                return
        for v in values:
            if not math.isfinite(v) or (self.low is not None and v < self.low) or (
                    self.high is not None and v > self.high):
                raise ParameterError(self.name, value, self.allowed())


def defaults(specs: Sequence[ParamSpec], **overrides: Any) -> dict[str, Any]:
    """The table's default values by name, with ``overrides`` applied and checked."""
    by_name = {s.name: s for s in specs}
    values = {s.name: (list(s.default) if isinstance(s.default, tuple) else s.default) for s in specs}
    for name, value in overrides.items():
        if name not in by_name:
            raise ParameterError(name, value, f"one of the parameters {sorted(by_name)}")
        by_name[name].check(value)
        values[name] = value
    return values


class ParamSnapshot(Mapping[str, Any]):
    """Base of the frozen, typed parameter snapshots ``snapshot_type`` makes.

    A node reads ``p.control_period``; the cores, which take any mapping of parameter
    values (the in-process loop gives them plain dicts), read ``p["control_period"]``.
    ``replace`` gives the snapshot after a set; the old one is never changed.
    """

    def __getitem__(self, name: str) -> Any:
        if name not in self._names():
            raise KeyError(name)
        return getattr(self, name)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    def _names(self) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(self))  # type: ignore[arg-type]

    def replace(self, **changes: Any) -> ParamSnapshot:
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


def _field_type(spec: ParamSpec) -> Any:
    d = spec.default
    if isinstance(d, (list, tuple)):
        return list[str] if d and isinstance(d[0], str) else list[float]
    return type(d)


def snapshot_type(specs: Sequence[ParamSpec], name: str = "Parameters") -> type[ParamSnapshot]:
    """A frozen dataclass with one typed field per row of ``specs`` (generate_parameter_library's shape).

    Made once per (name, fields); the rows themselves need not be hashable (list defaults).
    """
    fields = tuple((s.name, _field_type(s)) for s in specs)
    return _snapshot_type(name, fields)


@lru_cache(maxsize=None)
def _snapshot_type(name: str, fields: tuple[tuple[str, Any], ...]) -> type[ParamSnapshot]:
    return dataclasses.make_dataclass(name, list(fields), bases=(ParamSnapshot,), frozen=True, eq=True)


def snapshot(specs: Sequence[ParamSpec], values: Mapping[str, Any], name: str = "Parameters") -> ParamSnapshot:
    """The snapshot of ``values`` (every row of ``specs`` must be there)."""
    cls = snapshot_type(specs, name)
    return cls(**{s.name: values[s.name] for s in specs})


def check_all(specs: Sequence[ParamSpec], values: Mapping[str, Any]) -> None:
    """Check every value of ``values`` that the table knows."""
    for s in specs:
        if s.name in values:
            s.check(values[s.name])


SHARED_PARAMETERS = (
    ParamSpec("control_period", 1.0e-3, "control / command period T of the rig", "s", low=1.0e-5, high=0.1),
    ParamSpec("supply_pressure", SUPPLY_PRESSURE,
              "supply pressure P_s (Table 1: 30 bar); recess pressures live in [0, P_s]", "Pa", low=1.0e3, high=1.0e8),
    ParamSpec("bias_pressure", SUPPLY_PRESSURE / 2.0, "operating-point pressure P_0 of every recess, inside (0, P_s)",
              "Pa", low=1.0, high=1.0e8),
    ParamSpec("valve_numerator", PAPER_NUMERATOR_BAR_PER_V,
              "numerator of the valve model G(s), highest power first (paper Eq. 12; volts to bar)", "bar/V",
              low=-1.0e12, high=1.0e12),
    ParamSpec("valve_denominator", PAPER_DENOMINATOR,
              "denominator of the valve model G(s), highest power first (paper Eq. 12)", "", low=-1.0e12, high=1.0e12),
)
"""Parameters every rig node reads; bringup's YAML sets them once under ``/**``."""

REALTIME_PARAMETERS = (
    ParamSpec("thread_priority", 0,
              "SCHED_FIFO priority of the node's real-time threads (deadline loop or I/O thread, and the executor "
              "thread of its process); 0: default scheduling. Not permitted: default scheduling, reported on "
              "/diagnostics (ros2_control's thread_priority)", low=0, high=99),
    ParamSpec("cpu_affinity", (-1,),
              "CPU cores the node's real-time threads may run on; [-1]: any. Not permitted: any core, reported "
              "on /diagnostics (ros2_control's cpu_affinity)", low=-1, high=1023),
    ParamSpec("cpu_wakeup_latency", 0.0,
              "in a real-time process (thread_priority above 0, or started under chrt): the longest any core may "
              "take to wake from idle, asked of the kernel for as long as the process runs (/dev/cpu_dma_latency, "
              "as cyclictest holds it); 0: no idle state deeper than polling; -1: ask nothing. Not permitted: not "
              "held, reported on /diagnostics", "s",
              low=-1.0, high=0.01),
    ParamSpec("gc_freeze", True,
              "after start-up, collect once and freeze the garbage collector's generations (gc.freeze), so "
              "the collections the loop triggers never walk the start-up objects"),
)
"""Timing hygiene of every rig node (``hb_core.realtime``)."""

STALE_PARAMETER = ParamSpec(
    "max_sample_age_periods", 5.0,
    "real time (not use_sim_time): an input whose stamp (the sample it answers) is more than this many control "
    "periods older than the node's clock when it is taken is stale: dropped and counted, never answered late "
    "(superseded samples never reach the node: the control path reads the newest only)", "periods",
    low=0.1, high=1000.0)
"""Controller, valve driver and hardware plant (there: a command whose sample it received longer ago is not
forwarded): the age at which an input is stale in real time."""

VOLTAGE_LIMIT_PARAMETERS = (
    ParamSpec("voltage_min", 0.0, "lowest voltage ever sent to a valve", "V", low=-100.0, high=100.0),
    ParamSpec("voltage_max", 10.0, "highest voltage ever sent to a valve (must be > voltage_min)", "V",
              low=-100.0, high=100.0),
)
"""The valves' input range: the valve driver clamps to it, the hardware plant's output gate enforces it."""

FILM_PARAMETERS = (
    ParamSpec("film_stiffness", (PAPER_FILM.K_xx, PAPER_FILM.K_xy, PAPER_FILM.K_yx, PAPER_FILM.K_yy),
              "oil-film stiffness [K_xx, K_xy, K_yx, K_yy] (Eq. 1): the simulated rig's in sim_plant, the design "
              "model's in sfc_controller and design_tool (default: the film derived from the paper's open-loop "
              "poles, hb_model.bearing.PAPER_FILM)", "N/m", low=-1.0e12, high=1.0e12, length=4),
    ParamSpec("film_damping", (PAPER_FILM.C_xx, PAPER_FILM.C_xy, PAPER_FILM.C_yx, PAPER_FILM.C_yy),
              "oil-film damping [C_xx, C_xy, C_yx, C_yy] (Eq. 1), as film_stiffness", "N s/m",
              low=-1.0e12, high=1.0e12, length=4),
)
"""The bearing's film (one home: ``hb_model.bearing.FilmCoefficients``); an identified film given under
``/**`` reaches the plant and the controller's design model alike."""


VALVE_GAIN_SCALE = ParamSpec(
    "valve_gain_scale", (1.0,) * N_RECESSES,
    "DC gain of each valve (recess 1..4) relative to the valve model: the simulated rig's real valves in sim_plant "
    "and rig_emulator, the models the valve_driver inverts (commissioning writes the identified valves'); each "
    "valve is calibrated so that the safe voltage still holds bias_pressure", "",
    low=0.01, high=100.0, length=N_RECESSES)
VALVE_POLE_SCALE = ParamSpec(
    "valve_pole_scale", (1.0,) * 8,
    "each valve's poles relative to the valve model's, valve by valve, fastest pole first (4 x the valve order "
    "values), as valve_gain_scale", "", low=0.01, high=100.0)
VALVE_SPREAD_PARAMETERS = (VALVE_GAIN_SCALE, VALVE_POLE_SCALE)
"""The four valves spread around the valve model (built in one place, ``rig_parameters.valves_from_parameters``):
the simulated plant's truth, the valve driver's models of it."""


def markdown_table(specs: Sequence[ParamSpec]) -> str:
    """The parameter table as Markdown (the README embeds it; a test keeps the two equal)."""
    rows = ["| parameter | default | unit | allowed | set at run time | description |",
            "|---|---|---|---|---|---|"]
    for s in specs:
        default = list(s.default) if isinstance(s.default, tuple) else s.default
        rows.append(f"| `{s.name}` | `{default}` | {s.unit or '-'} | {s.allowed()} | "
                    f"{'no' if s.read_only else 'yes'} | {s.description} |")
    return "\n".join(rows)
