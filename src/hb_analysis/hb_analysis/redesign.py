"""Stage 5 of commissioning: a design for the identified plant, checked over the set around it (no ROS import).

What commissioning knows of its rig after stages 1 to 4 is an ``IdentifiedPlant``: the film
coefficients with their covariance, the four valves relative to the rig's valve model with
their standard errors, the loop delay measured in stage 1 and the supply pressure.
``set_around`` draws the plants that knowledge does not rule out (sim plant parameter dicts;
the nominal identified plant first). ``redesign`` checks each candidate design over that set
and keeps the robust default unless a candidate beats it:

- **The candidates** (``candidates``): the robust default (the controller's own parameters:
  LQR on the isotropic soft film) and LQR designs on the identified film (``design_film:
  parameters``) over a small grid of the displacement and pressure weights.
- **The criteria** (``Requirement``, the margins of docs/robustness.md): stable on every member
  (closed-loop spectral radius < 1); disk margins at the plant input of at least 6 dB / 35 deg
  on the nominal identified plant with the measured delay; the step specification
  (``StepSpec``, with load feedforward) met on at least 95 % of the members; stable over the
  set up to a delay at least the measured one (``tolerated_delay``, which the design then
  declares). A design on the identified film is refused too when the set does not agree on
  whether the film has an unstable pole (``SIGN_AGREEMENT``): the film is then not known
  better than the documented set that the default is made for.
- **The score**: the median of the step's peak eccentricity over the set (the nominal member
  included): where the plant most likely is, without one unlucky member deciding, while the
  95 % criterion covers the tail. The best passing candidate is chosen; the default is kept
  unless that candidate's score is below the default's by ``KEEP_DEFAULT_MARGIN`` (5 %).

``best_on_truth`` is the same selection on one known plant with no uncertainty, the offline
best that the commissioned design is compared with. See docs/commissioning.md, "Stage 5".
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Protocol, Sequence

import numpy as np
import yaml
from hb_core.param_files import node_parameters
from hb_controller.config import CONTROLLER_PARAMETERS, FILM_FROM_PARAMETERS
from hb_controller.design_models import MAX_DELAY
from hb_model.bearing import SETTLING_BAND
from hb_model.errors import ParameterError
from hb_model.uncertainty import BOUNDS, N_VALVES
from hb_plant.config import PLANT_PARAMETERS
from numpy.typing import ArrayLike, NDArray

from hb_analysis.batch_simulation import BatchLoop, PlantBatch
from hb_analysis.robustness import (NO_MARGIN, REQUIREMENT, SPEC, UM, Requirement, StepSpec,
                                    cores_from_parameters, disk_margins_at_input, tolerated_delay)
from hb_analysis.step_metrics import settling_time

Array = NDArray[np.float64]

SET_SAMPLES, SET_SEED = 60, 1
"""Members of the set around the identified plant drawn by ``redesign`` (the nominal one comes on top)."""
CLIP_SIGMA = 3.0
"""Film and valve draws are clipped at this many standard deviations (each whitened component)."""
DELAY_SPREAD = 1
"""The set's delays: the measured one +- this, within the documented set's 0..2 samples (the measured one
always in)."""
KEEP_DEFAULT_MARGIN = 0.05
"""The default is kept unless the best passing candidate's score is lower by this share."""
SIGN_AGREEMENT = 0.95
"""Share of the set whose film has the nominal's sign of det K (an unstable pole or none) below which the
identified film is not used for a design."""
DISPLACEMENT_FACTORS = (1.0, 3.0, 10.0)
PRESSURE_FACTORS = (1.0, 0.3)
"""The candidates' grid: factors on the controller's lqr_displacement_weight and lqr_pressure_weight."""
DEFAULT = "default"
VALVE_ORDER = 2


class FilmEstimate(Protocol):
    """What a film fit gives (``hb_sysid.film_fit_result.FilmFit`` is one)."""

    @property
    def theta(self) -> Array: ...

    @property
    def covariance(self) -> Any: ...


@dataclass(frozen=True)
class IdentifiedPlant:
    """What commissioning knows of its rig.

    Attributes:
        theta: film coefficients K_xx, K_xy, K_yx, K_yy (N/m), C_xx, C_xy, C_yx, C_yy (N s/m), shape (8,).
        covariance: of ``theta``, shape (8, 8).
        valve_gain_scale: each valve's DC gain relative to the rig's valve model, shape (4,).
        valve_gain_std: their standard errors, shape (4,).
        valve_pole_scale: each valve's poles relative to the model's, fastest first, valve by valve, shape (8,).
        valve_pole_std: their standard errors, shape (8,).
        delay: the loop delay measured in stage 1 (samples, 0..MAX_DELAY).
        supply_pressure: P_s (Pa).
    """

    theta: Array
    covariance: Array
    valve_gain_scale: Array = field(default_factory=lambda: np.ones(N_VALVES))
    valve_gain_std: Array = field(default_factory=lambda: np.zeros(N_VALVES))
    valve_pole_scale: Array = field(default_factory=lambda: np.ones(N_VALVES * VALVE_ORDER))
    valve_pole_std: Array = field(default_factory=lambda: np.zeros(N_VALVES * VALVE_ORDER))
    delay: int = 1
    supply_pressure: float = 3.0e6

    def __post_init__(self) -> None:
        shapes = {"theta": (8,), "covariance": (8, 8), "valve_gain_scale": (N_VALVES,),
                  "valve_gain_std": (N_VALVES,), "valve_pole_scale": (N_VALVES * VALVE_ORDER,),
                  "valve_pole_std": (N_VALVES * VALVE_ORDER,)}
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ParameterError(name, value.tolist(), f"finite values of shape {shape}")
            object.__setattr__(self, name, value)
        if np.any(np.diag(self.covariance) < 0.0):
            raise ParameterError("covariance", self.covariance.tolist(), "a covariance (non-negative diagonal)")
        if np.any(self.valve_gain_scale <= 0.0) or np.any(self.valve_pole_scale <= 0.0):
            raise ParameterError("valve_gain_scale / valve_pole_scale",
                                 [*self.valve_gain_scale, *self.valve_pole_scale], "positive factors")
        if int(self.delay) != self.delay or not 0 <= int(self.delay) <= MAX_DELAY:
            raise ParameterError("delay", self.delay, f"an integer number of samples in [0, {MAX_DELAY}]")
        object.__setattr__(self, "delay", int(self.delay))
        if not self.supply_pressure > 0.0:
            raise ParameterError("supply_pressure", self.supply_pressure, "> 0 Pa")

    @classmethod
    def from_film_fit(cls, fit: FilmEstimate, **valves_delay_supply: Any) -> IdentifiedPlant:
        """From a film fit's ``theta`` and ``covariance`` (e.g. ``FilmFit``), the rest as keyword arguments."""
        return cls(theta=np.asarray(fit.theta, float), covariance=np.asarray(fit.covariance, float),
                   **valves_delay_supply)

    @classmethod
    def with_std(cls, theta: ArrayLike, std: ArrayLike, **valves_delay_supply: Any) -> IdentifiedPlant:
        """From the coefficients' standard errors alone (uncorrelated)."""
        return cls(theta=np.asarray(theta, float), covariance=np.diag(np.asarray(std, float) ** 2),
                   **valves_delay_supply)

    def film_parameters(self, theta: Array | None = None) -> dict[str, list[float]]:
        """``film_stiffness`` / ``film_damping`` of ``theta`` (default: the identified one)."""
        t = self.theta if theta is None else theta
        return {"film_stiffness": [float(v) for v in t[:4]], "film_damping": [float(v) for v in t[4:]]}

    def nominal(self) -> dict[str, Any]:
        """The identified plant itself, as sim plant parameters."""
        return {**self.film_parameters(), "valve_gain_scale": [float(g) for g in self.valve_gain_scale],
                "valve_pole_scale": [float(s) for s in self.valve_pole_scale], "command_delay": int(self.delay),
                "supply_pressure": float(self.supply_pressure)}


def _clipped_normal(rng: np.random.Generator, count: int, dim: int) -> Array:
    return np.clip(rng.standard_normal((count, dim)), -CLIP_SIGMA, CLIP_SIGMA)


def film_draws(plant: IdentifiedPlant, count: int, rng: np.random.Generator) -> Array:
    """(count, 8) film coefficients from the normal distribution of the estimate, each whitened component
    (along the eigenvectors of the coefficients' correlation matrix) clipped at ``CLIP_SIGMA``: the
    covariance's correlations kept (the soft axis is a small difference of
    large, strongly correlated coefficients; a box on each coefficient alone would lose it)."""
    std = np.sqrt(np.diag(plant.covariance))
    scale = np.where(std > 0.0, std, 1.0)
    vals, vecs = np.linalg.eigh(plant.covariance / np.outer(scale, scale))      # correlations: one scale
    root = vecs * np.sqrt(np.clip(vals, 0.0, None))
    draws: Array = plant.theta + (_clipped_normal(rng, count, 8) @ root.T) * scale
    return draws


def set_around(plant: IdentifiedPlant, samples: int = SET_SAMPLES, seed: int = SET_SEED) -> list[dict[str, Any]]:
    """The nominal identified plant, then ``samples`` members of the set around it, as sim plant parameters
    (film_stiffness, film_damping, valve_gain_scale, valve_pole_scale, command_delay, supply_pressure).

    Film: ``film_draws``. Valves: each gain and pole factor normal about its estimate with its standard
    error, clipped at ``CLIP_SIGMA`` (and kept >= 0.01, the plant's lowest factor). Delay: uniform over the
    measured one +-``DELAY_SPREAD`` within the documented set's 0..2 samples, the measured one always in (the
    loop's delay is a distribution, not a constant: a late answer now and then). Supply: uniform over the
    identified P_s times the documented set's factors (x0.9..x1.1). Seeded.

    Raises:
        ParameterError: ``samples`` < 0.
    """
    if samples < 0:
        raise ParameterError("samples", samples, ">= 0")
    rng = np.random.default_rng(seed)
    films = film_draws(plant, samples, rng)
    gains = plant.valve_gain_scale + _clipped_normal(rng, samples, N_VALVES) * plant.valve_gain_std
    poles = plant.valve_pole_scale + _clipped_normal(rng, samples, N_VALVES * VALVE_ORDER) * plant.valve_pole_std
    low = max(plant.delay - DELAY_SPREAD, BOUNDS.delay[0])
    high = min(plant.delay + DELAY_SPREAD, max(BOUNDS.delay[1], plant.delay))
    delays = rng.integers(low, high + 1, size=samples)
    supply = plant.supply_pressure * rng.uniform(*BOUNDS.supply_scale, size=samples)
    out = [plant.nominal()]
    for i in range(samples):
        out.append({**plant.film_parameters(films[i]),
                    "valve_gain_scale": [float(max(g, 1e-2)) for g in gains[i]],
                    "valve_pole_scale": [float(max(s, 1e-2)) for s in poles[i]],
                    "command_delay": int(delays[i]), "supply_pressure": float(supply[i])})
    return out


@dataclass(frozen=True)
class Candidate:
    """A design: overrides of the sfc_controller's parameters (on top of the parameter files)."""

    name: str
    controller: Mapping[str, Any]
    on_identified_film: bool


def candidates(plant: IdentifiedPlant, files: Sequence[Path] = (),
               displacement: Sequence[float] = DISPLACEMENT_FACTORS,
               pressure: Sequence[float] = PRESSURE_FACTORS) -> list[Candidate]:
    """The robust default, then LQR on the identified film for each pair of weight factors (on the
    controller's lqr_displacement_weight and lqr_pressure_weight as ``files`` give them)."""
    base = node_parameters(files, "sfc_controller", CONTROLLER_PARAMETERS)
    out = [Candidate(DEFAULT, {}, False)]
    for q in displacement:
        for r in pressure:
            out.append(Candidate(f"identified_q{q:g}_r{r:g}", {
                "design_film": FILM_FROM_PARAMETERS, **plant.film_parameters(),
                "lqr_displacement_weight": float(base["lqr_displacement_weight"] * q),
                "lqr_pressure_weight": float(base["lqr_pressure_weight"] * r)}, True))
    return out


@dataclass(frozen=True)
class CandidateFigures:
    """One candidate over the set (see the module docstring); failures name each criterion it missed."""

    name: str
    controller: Mapping[str, Any]
    worst_spectral_radius: float
    disk_margin: tuple[float, float, float]
    """(alpha, gain margin (dB), phase margin (deg)) on the nominal plant with the measured delay"""
    spec_share: float
    peak_median_um: float
    """the score"""
    peak_nominal_um: float
    tolerated_delay: int
    failures: tuple[str, ...]

    @property
    def passes(self) -> bool:
        return not self.failures

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "controller": dict(self.controller),
                "worst_spectral_radius": self.worst_spectral_radius,
                "disk_gain_margin_db": self.disk_margin[1], "disk_phase_margin_deg": self.disk_margin[2],
                "spec_share": self.spec_share, "peak_median_um": self.peak_median_um,
                "peak_nominal_um": self.peak_nominal_um, "tolerated_delay": self.tolerated_delay,
                "passes": self.passes, "failures": list(self.failures)}


@dataclass(frozen=True)
class RedesignResult:
    """The outcome of stage 5."""

    candidates: tuple[CandidateFigures, ...]
    chosen: str
    """the chosen candidate's name (``DEFAULT`` when the default is kept)"""
    controller: Mapping[str, Any]
    """its sfc_controller overrides"""
    tolerated_delay: int
    predicted: Mapping[str, float | None]
    """the paper's step on the nominal identified plant with the chosen design: ``peak_eccentricity_m``,
    ``settling_time_load_on_s``, ``settling_time_load_off_s`` (back within 1 um; ``step_metrics``' names)"""
    reason: str
    passed: bool
    """whether the chosen design meets the criteria over the set (the stage's check)"""
    members: int
    sign_agreement: float
    """share of the set with the nominal film's sign of det K"""
    elapsed_s: float

    def figures(self, name: str) -> CandidateFigures:
        return next(c for c in self.candidates if c.name == name)

    def controller_yaml(self) -> str:
        """The sfc_controller section of ``commissioned.yaml``: the chosen overrides and the delay it holds."""
        params = {**_plain(self.controller), "tolerated_delay": int(self.tolerated_delay)}
        return yaml.safe_dump({"sfc_controller": {"ros__parameters": params}}, sort_keys=False)

    def as_dict(self) -> dict[str, Any]:
        return {"chosen": self.chosen, "controller": _plain(self.controller), "tolerated_delay": self.tolerated_delay,
                "predicted": dict(self.predicted), "reason": self.reason, "passed": self.passed,
                "members": self.members, "sign_agreement": self.sign_agreement, "elapsed_s": self.elapsed_s,
                "candidates": [c.as_dict() for c in self.candidates]}


def _plain(d: Mapping[str, Any]) -> dict[str, Any]:
    """Plain Python values (YAML- and JSON-ready)."""
    def one(v: Any) -> Any:
        if isinstance(v, (list, tuple, np.ndarray)):
            return [one(x) for x in v]
        if isinstance(v, np.generic):
            return v.item()
        return v
    return {k: one(v) for k, v in d.items()}


def _sign_agreement(members: Sequence[Mapping[str, Any]]) -> float:
    det = np.array([np.linalg.det(np.reshape(m["film_stiffness"], (2, 2))) for m in members])
    return float(np.mean(np.sign(det) == np.sign(det[0])))


def evaluate(files: Sequence[Path], members: Sequence[Mapping[str, Any]], designs: Sequence[Candidate],
             valve_driver_overrides: Mapping[str, Any] | None = None, *, measured_delay: int,
             spec: StepSpec = SPEC, req: Requirement = REQUIREMENT,
             film_determined: bool = True) -> list[CandidateFigures]:
    """Each design's figures over ``members`` (sim plant parameters; the first is the nominal one, on which the
    margins are taken). ``film_determined`` False refuses the designs on the identified film."""
    plant = node_parameters(files, "sim_plant", PLANT_PARAMETERS)
    batch = PlantBatch.from_parameters(members, plant)
    nominal = PlantBatch.from_parameters(members[:1], plant)
    out = []
    for c in designs:
        failures: list[str] = []
        if c.on_identified_film and not film_determined:
            failures.append("the set around the identified film does not agree on whether it has an unstable "
                            "pole: not designed on")
        try:
            cores = cores_from_parameters(files, c.controller, valve_driver_overrides)
        except ParameterError as err:
            out.append(CandidateFigures(c.name, c.controller, float("inf"), NO_MARGIN, 0.0, float("inf"),
                                        float("inf"), -1, (*failures, f"design refused: {err}")))
            continue
        loop = BatchLoop(batch, cores)
        rho = float(loop.spectral_radius().max())
        margin = disk_margins_at_input(BatchLoop(nominal, cores), 0)
        ok, peak = spec.verdict(loop.run(spec.load_table(cores.law.gains.period)))
        tolerated = tolerated_delay(batch, cores)
        if rho >= req.spectral_radius:
            failures.append(f"unstable on part of the set (worst spectral radius {rho:.4f})")
        if margin == NO_MARGIN:
            failures.append("unstable on the nominal identified plant: no disk margin")
        elif margin[1] < req.gain_margin_db or margin[2] < req.phase_margin_deg:
            failures.append(f"disk margins {margin[1]:.2f} dB / {margin[2]:.1f} deg below "
                            f"{req.gain_margin_db:g} dB / {req.phase_margin_deg:g} deg")
        if ok.mean() < req.spec_share:
            failures.append(f"step specification met on {100 * ok.mean():.1f} % of the set "
                            f"(< {100 * req.spec_share:g} %)")
        if tolerated < measured_delay:
            failures.append(f"stable over the set only up to {tolerated} samples of delay (measured "
                            f"{measured_delay})")
        out.append(CandidateFigures(c.name, c.controller, rho, margin, float(ok.mean()),
                                    float(np.median(peak)) * UM, float(peak[0]) * UM, tolerated, tuple(failures)))
    return out


def choose(figures: Sequence[CandidateFigures], margin: float = KEEP_DEFAULT_MARGIN) -> tuple[CandidateFigures, str]:
    """The chosen candidate and why: the best passing one by score, the default unless beaten by ``margin``."""
    default = next((f for f in figures if f.name == DEFAULT), None)
    passing = sorted((f for f in figures if f.passes), key=lambda f: f.peak_median_um)
    if not passing:
        keep = default or figures[0]
        return keep, "no candidate meets the criteria over the set: " + "; ".join(
            f"{f.name}: {', '.join(f.failures)}" for f in figures)
    best = passing[0]
    if default is None or best is default:
        return best, (f"{best.name} has the lowest median step peak of the passing designs "
                      f"({best.peak_median_um:.3g} um)")
    if not default.passes:
        return best, (f"{best.name} (median step peak {best.peak_median_um:.3g} um); the default does not meet the "
                      f"criteria over the set: {'; '.join(default.failures)}")
    gain = 1.0 - best.peak_median_um / default.peak_median_um
    if gain >= margin:
        return best, (f"{best.name}: median step peak {best.peak_median_um:.3g} um against the default's "
                      f"{default.peak_median_um:.3g} um ({100 * gain:.0f} % lower, more than the {100 * margin:g} % "
                      "needed)")
    return default, (f"default kept: the best passing candidate, {best.name}, has a median step peak of "
                     f"{best.peak_median_um:.3g} um against the default's {default.peak_median_um:.3g} um, not "
                     f"{100 * margin:g} % lower")


def predicted_step(files: Sequence[Path], plant_parameters: Mapping[str, Any], controller: Mapping[str, Any],
                   valve_driver_overrides: Mapping[str, Any] | None = None,
                   spec: StepSpec = SPEC) -> dict[str, float | None]:
    """The paper's step on one plant with one design: the peak eccentricity (m) and the times back within
    1 um after each load edge (s; None if still outside at the next edge), ``step_metrics``' names."""
    plant = node_parameters(files, "sim_plant", PLANT_PARAMETERS)
    cores = cores_from_parameters(files, controller, valve_driver_overrides)
    rec = BatchLoop(PlantBatch.from_parameters([plant_parameters], plant), cores).run(
        spec.load_table(cores.law.gains.period))
    e = np.hypot(rec.displacement[0, :, 0], rec.displacement[0, :, 1])
    off = spec.start + spec.duration
    return {"peak_eccentricity_m": float(e.max()),
            "settling_time_load_on_s": settling_time(rec.time, e, spec.start, off, SETTLING_BAND),
            "settling_time_load_off_s": settling_time(rec.time, e, off, np.inf, SETTLING_BAND)}


def _result(files: Sequence[Path], members: Sequence[Mapping[str, Any]], figures: list[CandidateFigures],
            margin: float, valve_driver_overrides: Mapping[str, Any] | None, agreement: float, reason_prefix: str,
            started: float) -> RedesignResult:
    chosen, reason = choose(figures, margin)
    return RedesignResult(candidates=tuple(figures), chosen=chosen.name, controller=dict(chosen.controller),
                          tolerated_delay=max(chosen.tolerated_delay, 0),
                          predicted=predicted_step(files, members[0], chosen.controller, valve_driver_overrides),
                          reason=reason_prefix + reason, passed=chosen.passes, members=len(members),
                          sign_agreement=agreement, elapsed_s=time.monotonic() - started)


def redesign(files: Sequence[Path], plant: IdentifiedPlant, valve_driver_overrides: Mapping[str, Any] | None = None,
             *, designs: Sequence[Candidate] | None = None, samples: int = SET_SAMPLES, seed: int = SET_SEED,
             margin: float = KEEP_DEFAULT_MARGIN) -> RedesignResult:
    """Stage 5: the design for ``plant`` (see the module docstring).

    Args:
        files: the rig's parameter files (controller, valve driver and sim plant sections).
        plant: what stages 1 to 4 identified.
        valve_driver_overrides: the valve driver's per-valve models, ``{"valve_gain_scale": [...],
            "valve_pole_scale": [...]}`` (or {}), passed to every candidate's driver.
        designs: the candidates (default ``candidates(plant, files)``).
        samples, seed: of ``set_around``.
        margin: the share by which a candidate must beat the default's score.

    Raises:
        ParameterError: a member of the set the plant model refuses, or every design refused (the files'
            own controller or valve driver).
    """
    started = time.monotonic()
    members = set_around(plant, samples, seed)
    agreement = _sign_agreement(members)
    determined = agreement >= SIGN_AGREEMENT
    figures = evaluate(files, members, designs if designs is not None else candidates(plant, files),
                       valve_driver_overrides, measured_delay=plant.delay, film_determined=determined)
    prefix = "" if determined else (
        f"the identified film does not determine whether it has an unstable pole (only {100 * agreement:.0f} % of "
        f"the set around it has the estimate's sign of det K, < {100 * SIGN_AGREEMENT:g} %): ")
    return _result(files, members, figures, margin, valve_driver_overrides, agreement, prefix, started)


def best_on_truth(files: Sequence[Path], truth_plant_params: Mapping[str, Any], designs: Sequence[Candidate],
                  valve_driver_overrides: Mapping[str, Any] | None = None) -> RedesignResult:
    """The same selection on one known plant (sim plant parameters, with its command_delay): every criterion
    on that plant alone, the score its step peak, the best passing design chosen (no preference for the
    default)."""
    started = time.monotonic()
    members = [dict(truth_plant_params)]
    delay = int(node_parameters(files, "sim_plant", PLANT_PARAMETERS, **truth_plant_params)["command_delay"])
    figures = evaluate(files, members, designs, valve_driver_overrides, measured_delay=delay)
    return _result(files, members, figures, 0.0, valve_driver_overrides, 1.0, "", started)


__all__ = ["Candidate", "CandidateFigures", "FilmEstimate", "IdentifiedPlant", "RedesignResult", "best_on_truth",
           "candidates", "choose", "evaluate", "film_draws", "predicted_step", "redesign", "set_around"]
