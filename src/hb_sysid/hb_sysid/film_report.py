"""Film identification from a bag: the paired data, the fit, validation and the YAML (no ROS import)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, Sequence

import numpy as np
import yaml
from numpy.typing import NDArray
from hb_model.bearing import BearingParameters, FilmCoefficients
from hb_model.valve import ValveModel

from hb_bag.bag import LOAD, PRESSURE, STATE, VOLTAGE, Series, unique_by_stamp
from hb_sysid.film_displacement import fit_film_displacements, validation_fit_displacements
from hb_sysid.film_fit import NAMES, FilmData, FilmFit, fit_film, validation_fit
from hb_sysid.valve_fit import IdentificationError

DEFAULT_VALIDATION_FRACTION = 0.3
RUN_NOISE = {"noise_displacement_std": 5.0e-9, "noise_velocity_std": 1.0e-6, "noise_pressure_std": 500.0}
"""m, m/s, Pa: the simulated plant's sensor noise in film runs (the fit faces noise as on the rig)"""


class LoopArrays(Protocol):
    """What ``loop_film_data`` reads (``hb_analysis.reference.LoopRecord`` has it): N rows each."""

    time: NDArray[np.float64]
    state: NDArray[np.float64]
    recess_pressure: NDArray[np.float64]
    load: NDArray[np.float64]
    voltage: NDArray[np.float64]


def loop_film_data(record: LoopArrays, excitation: NDArray[np.float64] | None = None) -> FilmData:
    """The film fit's data from an in-process run: the load (W, theta) as [W cos theta, W sin theta];
    ``excitation``: (N, 4) the known signal added to the voltages (V), if the run had one."""
    W, theta = record.load[:, 0], record.load[:, 1]
    return FilmData(record.time, record.state, record.recess_pressure,
                    np.column_stack([W * np.cos(theta), W * np.sin(theta)]), record.voltage, excitation)


def film_data(series: dict[str, Series]) -> FilmData:
    """State, pressures, load (and voltages, if recorded) with equal stamps.

    Raises:
        IdentificationError: a topic is missing, the state has no velocity, or the stamps do not pair.
    """
    for topic in (STATE, PRESSURE, LOAD):
        if topic not in series:
            raise IdentificationError(f"the bag has no topic {topic} (it has {sorted(series)})")
    parts = {t: unique_by_stamp(series[t]) for t in (STATE, PRESSURE, LOAD, VOLTAGE) if t in series}
    stamps = parts[STATE].stamp
    for s in parts.values():
        stamps = np.intersect1d(stamps, s.stamp)
    if stamps.size < 2:
        raise IdentificationError("state, pressure and load share no stamps")
    pick = {t: s.values[np.searchsorted(s.stamp, stamps)] for t, s in parts.items()}
    state = pick[STATE]
    if np.any(np.isnan(state)):
        raise IdentificationError("the state has no velocity (publish_velocity: false): the film fit needs it")
    W, theta = pick[LOAD][:, 0], pick[LOAD][:, 1]
    return FilmData(stamps, state, pick[PRESSURE], np.column_stack([W * np.cos(theta), W * np.sin(theta)]),
                    pick.get(VOLTAGE))


@dataclass(frozen=True)
class FilmIdentification:
    fit: FilmFit
    validation_fit: tuple[float, float]
    validation_source: str
    estimation_samples: int


def _estimation_samples(data: FilmData, validation_fraction: float) -> int:
    """Samples of the estimation part: the record less its last ``validation_fraction``.

    Raises:
        IdentificationError: a validation fraction outside (0, 0.9].
    """
    if not 0.0 < validation_fraction <= 0.9:
        raise IdentificationError(f"validation fraction must be in (0, 0.9], got {validation_fraction}")
    return round(data.t.size * (1.0 - validation_fraction))


def identify_film(data: FilmData, *, valve: ValveModel = ValveModel(),
                  bearing: BearingParameters = BearingParameters(),
                  validation_fraction: float = DEFAULT_VALIDATION_FRACTION, lags: int = 20,
                  command_delay: int | None = None, instrument: str | None = None) -> FilmIdentification:
    """Fit on the first part of the record, validate on the rest (``command_delay``: None estimates it;
    ``instrument``: ``fit_film``'s, None: the valve excitation if the record has one, else the load).

    Raises:
        IdentificationError: a validation fraction outside (0, 0.9], or what ``fit_film`` raises.
    """
    cut = _estimation_samples(data, validation_fraction)
    fit = fit_film(data.part(0, cut), bearing=bearing, valve=valve if data.voltage is not None else None, lags=lags,
                   command_delay=command_delay, instrument=instrument)
    val = validation_fit(fit, data.part(cut, data.t.size), valve if data.voltage is not None else None)
    return FilmIdentification(fit, val, f"the last {100 * validation_fraction:g} % of the record", cut)


def identify_film_displacements(data: FilmData, start: FilmCoefficients, *, valves: Sequence[ValveModel] | None = None,
                                bearing: BearingParameters = BearingParameters(),
                                validation_fraction: float = DEFAULT_VALIDATION_FRACTION,
                                instrument: str = "valve_excitation") -> FilmIdentification:
    """``identify_film`` without the velocity (``hb_sysid.film_displacement``): fit on the first part of the
    record from ``start``, validate the two-step equation on the rest; ``valves``: the four valves (recess
    1..4) whose fast poles shape the pressures inside a sample.

    Raises:
        IdentificationError: a validation fraction outside (0, 0.9], or what ``fit_film_displacements`` raises.
    """
    cut = _estimation_samples(data, validation_fraction)
    fit = fit_film_displacements(data.part(0, cut), start, bearing=bearing, valves=valves, instrument=instrument)
    val = validation_fit_displacements(fit, data.part(cut, data.t.size), valves)
    return FilmIdentification(fit, val, f"the last {100 * validation_fraction:g} % of the record", cut)


def film_metrics(ident: FilmIdentification, truth: FilmCoefficients | None = None) -> dict[str, Any]:
    m: dict[str, Any] = {"fit": ident.fit.as_dict(), "validation": {
        "data": ident.validation_source, "fit_percent_x_row": ident.validation_fit[0],
        "fit_percent_y_row": ident.validation_fit[1]}, "estimation_samples": ident.estimation_samples}
    if truth is not None:
        t = np.concatenate([truth.stiffness.ravel(), truth.damping.ravel()])
        m["relative_error_vs_truth"] = {n: float(v) for n, v in zip(NAMES, (ident.fit.theta - t) / t, strict=True)}
    return m


def write_film_parameters(fit: FilmFit, path: Path) -> None:
    path.write_text("# identified film K (N/m), C (N s/m), hb_sysid identify_film: give it after rig.yaml to\n"
                    "# sim_plant (the simulated rig's film) and to sfc_controller / design_tool (the design model's)\n"
                    + yaml.safe_dump(fit.parameters_yaml(), sort_keys=False))
