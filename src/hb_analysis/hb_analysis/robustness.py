"""Robustness of a controller design over the uncertainty set (no ROS import).

    ros2 run hb_analysis robustness --params-file rig.yaml [--set design_method=pole_placement ...]
    ros2 run hb_analysis robustness --all --out docs      # every compared design: docs/robustness.md

For one design (the controller and valve driver the parameter files and ``--set`` give):

- the worst closed-loop spectral radius over the set (``hb_model.uncertainty``): a grid
  over the film family (every orientation of its principal axes, the corners of its
  stiffness and damping factors, every delay) plus ``--samples`` random members, each
  the exact linear loop of the sampled plant, the controller and the valve driver
  (``batch_simulation.BatchLoop.spectral_radius``);
- disk margins at the plant input (the four valve voltages, loop broken where they enter
  the rig, the delay on the rig's side) on the nominal plant, with the rig's one sample
  of delay and without (balanced disk margins, the multi-loop margin through slycot's mu
  bound, ``disk_margins_at_input``); 0 dB / 0 deg where the nominal loop itself is unstable;
- the step specification (``StepSpec``) by simulation of the paper's step on every
  sampled plant, with and without load feedforward, and on the worst plants found;
- the worst plant, as a sim-plant parameter YAML (``--worst-plant``).

Exit status 0 if the design holds the set (``Requirement``), 1 if it does not, 2 for a
parameter the design refuses.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml
from hb_core.param_files import node_parameters
from hb_controller.config import CONTROLLER_PARAMETERS, controller_from_parameters
from hb_controller.design_models import MAX_DELAY
from hb_model.bearing import load_components
from hb_model.errors import ParameterError
from hb_model.uncertainty import BOUNDS, NOMINAL, PlantVariation, film_grid, plant_parameters, sample, with_delay
from hb_plant.config import PLANT_PARAMETERS
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS, valve_bank_from_parameters
from numpy.typing import NDArray
from slycot import ab13md

from hb_analysis.batch_simulation import BatchLoop, BatchRecord, LoopCores, PlantBatch

UM = 1.0e6
SAMPLES, SEED, GRID_ANGLES, WORST_PLANTS = 1000, 1, 36, 5


@dataclass(frozen=True)
class StepSpec:
    """What the paper's step must look like on a plant of the set (hbrig's specification).

    Attributes:
        load: step magnitude (N) and angle (rad), on from ``start`` for ``duration`` (s); run ``length`` (s).
        peak: largest eccentricity allowed during the run (m). Not from the paper (which gives no
            clearance); 10 um is below the paper's own steady offset for this step (16 um).
        band: eccentricity the shaft must be back within (m) ...
        recover: ... this long after each load edge (s), until the next edge or the end.
    Pressure commands must stay inside [0, P_s] unclipped, voltages inside their range
    unclamped, the recess pressures off their physical limits.
    """

    load: tuple[float, float] = (100.0, float(np.radians(35.0)))
    start: float = 0.1
    duration: float = 0.5
    length: float = 1.0
    peak: float = 10.0e-6
    band: float = 1.0e-6
    recover: float = 0.1

    def load_table(self, period: float) -> NDArray[np.float64]:
        """w_k (K + 1, 2) (N) over the run."""
        t = np.arange(round(self.length / period) + 1) * period
        on = (t >= self.start - 1e-12) & (t < self.start + self.duration - 1e-12)
        return np.outer(on, load_components(*self.load))

    def verdict(self, rec: BatchRecord) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """(meets the specification (N,), peak eccentricity (N,) (m))."""
        e = np.hypot(rec.displacement[..., 0], rec.displacement[..., 1])
        t = rec.time
        ok = e.max(axis=1) <= self.peak
        edges = (self.start, self.start + self.duration, np.inf)
        for a, b in itertools.pairwise(edges):
            window = (t >= a + self.recover - 1e-12) & (t < b)
            if window.any():
                ok &= e[:, window].max(axis=1) <= self.band
        ok &= ~rec.command_saturated & ~rec.voltage_clamped & ~rec.pressure_limited
        return ok, e.max(axis=1)


SPEC = StepSpec()


@dataclass(frozen=True)
class Requirement:
    """What a design must reach to hold the set (the issue's margins)."""

    spectral_radius: float = 1.0
    gain_margin_db: float = 6.0
    phase_margin_deg: float = 35.0
    spec_share: float = 0.95


REQUIREMENT = Requirement()


@dataclass
class Assessment:
    """The figures of one design (see the module docstring). Margins at the nominal plant."""

    worst_spectral_radius: float
    worst_spectral_radius_no_delay: float
    worst_member: PlantVariation
    worst_members: list[PlantVariation]
    disk_margin: tuple[float, float, float]
    """(alpha, gain margin (dB), phase margin (deg)) with the rig's delay of 1 sample"""
    disk_margin_no_delay: tuple[float, float, float]
    spec_share: float
    spec_share_no_delay: float
    spec_share_no_feedforward: float
    worst_plants_meeting_spec: int
    peak_median_um: float
    peak_max_um: float
    samples: int
    grid: int
    tolerated_delay: int
    """the largest command delay (samples) at which the loop is stable on every member (``tolerated_delay``)"""
    declared_tolerated_delay: int
    """what the design declares (the controller's ``tolerated_delay``, which the hardware plant's gate trusts)"""

    def passes(self, req: Requirement = REQUIREMENT) -> bool:
        return not self.failures(req)

    def failures(self, req: Requirement = REQUIREMENT) -> list[str]:
        out = []
        if self.worst_spectral_radius >= req.spectral_radius:
            out.append(f"unstable on part of the set (worst spectral radius {self.worst_spectral_radius:.4f})")
        if self.disk_margin == NO_MARGIN:
            out.append("unstable on the nominal plant with the rig's delay: no disk margin")
        elif self.disk_margin[1] < req.gain_margin_db or self.disk_margin[2] < req.phase_margin_deg:
            out.append(f"disk margins {self.disk_margin[1]:.2f} dB / {self.disk_margin[2]:.1f} deg below "
                       f"{req.gain_margin_db:g} dB / {req.phase_margin_deg:g} deg")
        if self.spec_share < req.spec_share:
            out.append(f"step specification met on {100 * self.spec_share:.1f} % of the sample "
                       f"(< {100 * req.spec_share:g} %)")
        if self.declared_tolerated_delay > self.tolerated_delay:
            out.append(f"tolerated_delay {self.declared_tolerated_delay} declared, but the loop is stable over the "
                       f"set only up to {self.tolerated_delay} samples: set tolerated_delay: {self.tolerated_delay}")
        return out


NO_MARGIN = (0.0, 0.0, 0.0)
"""The disk margins of a loop that is unstable as it is (MATLAB's ``diskmargin`` convention): no perturbation
is needed to destabilise it."""
MARGINAL = 1e-9
"""A closed-loop eigenvalue this far outside the unit circle counts as unstable (an integrator's exact 1 does not)."""


def disk_margins_at_input(loop: BatchLoop, plant: int = 0, points: int = 600) -> tuple[float, float, float]:
    """(alpha, gain margin (dB), phase margin (deg)): balanced disk margins of L = -C (zI - A)^-1 B at the
    plant input of plant ``plant``, on ``points`` frequencies up to Nyquist.

    alpha = 1 / max over the frequencies of mu(S - I/2) (four complex scalar blocks, slycot's upper bound:
    the margin holds for independent perturbations of the four inputs at once), with the sensitivity
    evaluated on the closed loop, S = I + C (zI - A - B C)^-1 B. Not from ``L``'s own response: the broken
    loop has poles on the unit circle (the integrators), so its response near z = 1 and a realisation of
    (I + L)^-1 built from it are ill-conditioned, and margins computed that way (python-control's
    ``disk_margins``) come out wrong in either direction. The closed loop is stable here, and its
    response is well conditioned.

    ``NO_MARGIN`` if that plant's closed loop is unstable: margins of a loop that is unstable as it is
    mean nothing (no perturbation is needed to destabilise it)."""
    if loop.spectral_radius()[plant] > 1.0 + MARGINAL:
        return NO_MARGIN
    A, B, C = loop.loop_at_plant_input(plant)
    omega = np.logspace(-2, np.log10(np.pi / loop.T), points)[:-1]
    z = np.exp(1j * omega * loop.T)
    n, m = A.shape[0], B.shape[1]
    resolvent = z[:, None, None] * np.eye(n) - (A + B @ C)
    S = np.eye(m) + C @ np.linalg.solve(resolvent, np.broadcast_to(B, (z.size, n, m)))
    blocks, kinds = np.ones(m, dtype=np.int64), np.full(m, 2, dtype=np.int64)
    peak = max(float(ab13md(s - 0.5 * np.eye(m), blocks, kinds)[0]) for s in S)
    return disk_figures(1.0 / peak)


def disk_figures(alpha: float) -> tuple[float, float, float]:
    """(alpha, gain margin (dB), phase margin (deg)) of a balanced disk margin alpha: every gain in
    [(1 - alpha/2) / (1 + alpha/2), (1 + alpha/2) / (1 - alpha/2)] and every phase within the margin keeps
    the loop stable (inf dB / 90 deg from alpha = 2 on)."""
    if alpha >= 2.0:
        return alpha, float("inf"), 90.0
    high = (1.0 + alpha / 2.0) / (1.0 - alpha / 2.0)
    return alpha, float(20.0 * np.log10(high)), float(np.degrees(np.arccos(2.0 / (high + 1.0 / high))))


def tolerated_delay(batch: PlantBatch, cores: LoopCores, most: int = MAX_DELAY) -> int:
    """The largest command delay d (samples, up to ``most``) such that the loop is stable on every plant of
    ``batch`` with every delay 0..d (the plants' own delays are replaced); -1 if not even with delay 0."""
    for d in range(most + 1):
        rho = BatchLoop(replace(batch, delay=np.full(batch.size, d, dtype=np.int64)), cores).spectral_radius()
        if rho.max() > 1.0 + MARGINAL:
            return d - 1
    return most


def cores_from_parameters(files: Sequence[Path], controller: Mapping[str, Any] | None = None,
                          valve_driver: Mapping[str, Any] | None = None) -> LoopCores:
    """The controller and valve driver the parameter files and overrides give (ParameterError if refused)."""
    law = controller_from_parameters(node_parameters(files, "sfc_controller", CONTROLLER_PARAMETERS,
                                                     **(controller or {})))
    bank = valve_bank_from_parameters(node_parameters(files, "valve_driver", VALVE_DRIVER_PARAMETERS,
                                                      **(valve_driver or {})))
    return LoopCores(law, bank)


def assess(files: Sequence[Path], controller: Mapping[str, Any] | None = None,
           valve_driver: Mapping[str, Any] | None = None, *, samples: int = SAMPLES, seed: int = SEED,
           grid_angles: int = GRID_ANGLES, spec: StepSpec = SPEC) -> Assessment:
    """The robustness figures of one design over the set (see the module docstring).

    Raises:
        ParameterError: a design the parameters describe cannot be made.
    """
    controller = dict(controller or {})
    cores = cores_from_parameters(files, controller, valve_driver)
    no_ff = cores_from_parameters(files, {**controller, "load_feedforward": False}, valve_driver)
    plant = node_parameters(files, "sim_plant", PLANT_PARAMETERS)
    members = sample(samples, seed)
    grid = film_grid(grid_angles)
    everything = members + grid
    rho = BatchLoop(PlantBatch.from_members(everything, plant), cores).spectral_radius()
    order = np.argsort(rho)[::-1]
    undelayed = with_delay(everything, 0)
    rho0 = BatchLoop(PlantBatch.from_members(undelayed, plant), cores).spectral_radius()
    nominal = BatchLoop(PlantBatch.from_members([NOMINAL, replace(NOMINAL, delay=0)], plant), cores)
    load = spec.load_table(cores.law.gains.period)
    sampled = PlantBatch.from_members(members, plant)
    ok, peak = spec.verdict(BatchLoop(sampled, cores).run(load))
    ok0, _ = spec.verdict(BatchLoop(PlantBatch.from_members(with_delay(members, 0), plant), cores).run(load))
    ok_noff, _ = spec.verdict(BatchLoop(sampled, no_ff).run(load))
    worst = [everything[i] for i in order[:WORST_PLANTS]]
    ok_worst, _ = spec.verdict(BatchLoop(PlantBatch.from_members(worst, plant), cores).run(load))
    declared = node_parameters(files, "sfc_controller", CONTROLLER_PARAMETERS, **controller)["tolerated_delay"]
    tolerated = tolerated_delay(PlantBatch.from_members(everything, plant), cores)
    return Assessment(worst_spectral_radius=float(rho.max()), worst_spectral_radius_no_delay=float(rho0.max()),
                      worst_member=everything[int(order[0])], worst_members=worst,
                      disk_margin=disk_margins_at_input(nominal, 0), disk_margin_no_delay=disk_margins_at_input(
                          nominal, 1),
                      spec_share=float(ok.mean()), spec_share_no_delay=float(ok0.mean()),
                      spec_share_no_feedforward=float(ok_noff.mean()),
                      worst_plants_meeting_spec=int(ok_worst.sum()),
                      peak_median_um=float(np.median(peak)) * UM, peak_max_um=float(peak.max()) * UM,
                      samples=samples, grid=len(grid), tolerated_delay=tolerated,
                      declared_tolerated_delay=int(declared))


def worst_plant_yaml(a: Assessment, plant: Mapping[str, Any]) -> str:
    """The worst plant found, as a parameter file the sim plant accepts (after rig.yaml)."""
    params = plant_parameters(a.worst_member, plant["supply_pressure"])
    header = (f"# worst plant of the robustness study: {a.worst_member.describe()}\n"
              f"# closed-loop spectral radius {a.worst_spectral_radius:.6f} with the design studied\n")
    return header + yaml.safe_dump({"sim_plant": {"ros__parameters": params}}, sort_keys=False)


def report(a: Assessment, req: Requirement = REQUIREMENT) -> str:
    """The figures of one design as text."""
    lines = [
        f"uncertainty set: film family x{BOUNDS.film_scale}, valve gain x{BOUNDS.valve_gain_scale}, valve poles "
        f"x{BOUNDS.valve_pole_scale}, delay {BOUNDS.delay} samples, supply x{BOUNDS.supply_scale}; "
        f"{a.grid} grid members + {a.samples} random members",
        f"worst closed-loop spectral radius: {a.worst_spectral_radius:.6f} (plant delay 0 throughout: "
        f"{a.worst_spectral_radius_no_delay:.6f})",
        f"worst plant: {a.worst_member.describe()}",
        f"disk margins at the plant input, nominal plant, delay 1: alpha {a.disk_margin[0]:.3f}, "
        f"{a.disk_margin[1]:.2f} dB, {a.disk_margin[2]:.1f} deg; delay 0: alpha {a.disk_margin_no_delay[0]:.3f}, "
        f"{a.disk_margin_no_delay[1]:.2f} dB, {a.disk_margin_no_delay[2]:.1f} deg",
        f"step specification (peak <= {SPEC.peak * UM:g} um, back within {SPEC.band * UM:g} um {SPEC.recover:g} s "
        f"after each edge, nothing saturated): {100 * a.spec_share:.1f} % of the sample with load feedforward "
        f"({100 * a.spec_share_no_delay:.1f} % with delay 0; {100 * a.spec_share_no_feedforward:.1f} % without "
        f"feedforward); {a.worst_plants_meeting_spec} of the {len(a.worst_members)} worst plants",
        f"peak eccentricity over the sample: median {a.peak_median_um:.3g} um, largest {a.peak_max_um:.3g} um",
        f"tolerated delay: stable over the set up to {a.tolerated_delay} samples of command delay (the design "
        f"declares tolerated_delay: {a.declared_tolerated_delay}; the hardware plant's gate trusts that)",
        "verdict: " + ("holds the set" if a.passes(req) else "FAILS: " + "; ".join(a.failures(req))),
    ]
    return "\n".join(lines)


# -- the generated document ------------------------------------------------------------
CHECK_SAMPLES, CHECK_GRID_ANGLES = 10, 2
"""The document's check: every design on a small study, cheap enough for a test to recompute."""


def check_line(designs: Sequence[Any]) -> str:
    """Figures of every design (with its own design delay) on the small check study, as one line.

    The document carries it; a test recomputes it. A change of the code that changes any figure
    changes this line (and asks for the document to be regenerated); a refactor does not.
    """
    parts = []
    for d in designs:
        a = assess([], d.controller, d.valve_driver, samples=CHECK_SAMPLES, seed=SEED, grid_angles=CHECK_GRID_ANGLES)
        parts.append(f"{d.name} {a.worst_spectral_radius:.4f} {a.disk_margin[1]:.2f} {a.disk_margin[2]:.1f} "
                     f"{100 * a.spec_share:.0f}")
    return "; ".join(parts)


def document(rows: Sequence[tuple[Any, int, Assessment]], check: str) -> str:
    """docs/robustness.md from (design, design_delay, assessment) rows and the ``check_line`` of the designs."""
    out = ["# Robustness over the uncertainty set", "",
           "Generated by `ros2 run hb_analysis robustness --all --out docs` (hb_analysis.robustness); do not "
           "edit by hand. A test recomputes the check line at the end (every design on "
           f"{CHECK_SAMPLES} random + {4 * CHECK_GRID_ANGLES * 3} grid members) and compares.", "",
           "## The set", "", (sys.modules["hb_model.uncertainty"].__doc__ or "").split("\n\n", 1)[1].strip(), "",
           "## The specification", "", f"The paper's step, {SPEC.load[0]:g} N at {np.degrees(SPEC.load[1]):g} deg "
           f"from {SPEC.start:g} s for {SPEC.duration:g} s, run {SPEC.length:g} s: peak eccentricity <= "
           f"{SPEC.peak * UM:g} um, back within {SPEC.band * UM:g} um {SPEC.recover:g} s after each load edge, "
           "pressure commands inside [0, P_s] and voltages inside their range without clipping, recess pressures "
           f"off their limits. A design holds the set when it is stable on every member, has disk margins of at "
           f"least {REQUIREMENT.gain_margin_db:g} dB and {REQUIREMENT.phase_margin_deg:g} deg at the plant input "
           f"with the rig's delay, and meets the specification on at least {100 * REQUIREMENT.spec_share:g} % of "
           "the sample with load feedforward.", "",
           "## Results", "",
           "Design delay: the delay (samples) the design model carries (`design_delay`); 0 is the design made "
           "as if the loop had none. Spectral radius: worst over the set (delay 0..2), and over the set with the "
           "plant delay 0. Disk margins: nominal plant, gain (dB) / phase (deg), plant delay 1 and 0; 0.00 / 0.0 "
           "where the loop is unstable on the nominal plant itself (no margin to speak of). "
           "Share: sampled plants meeting the specification with load feedforward (plant delay as sampled; all 0; "
           "no feedforward).", "",
           "| design | design delay | worst spectral radius | ... plant delay 0 | disk margins, delay 1 | "
           "disk margins, delay 0 | meets spec | ... plant delay 0 | ... no feedforward | worst plants meeting "
           "spec | peak median / max (um) | holds the set |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for design, delay, a in rows:
        out.append(f"| `{design.name}` | {delay} | {a.worst_spectral_radius:.4f} | "
                   f"{a.worst_spectral_radius_no_delay:.4f} | {a.disk_margin[1]:.2f} / {a.disk_margin[2]:.1f} | "
                   f"{a.disk_margin_no_delay[1]:.2f} / {a.disk_margin_no_delay[2]:.1f} | "
                   f"{100 * a.spec_share:.1f} % | {100 * a.spec_share_no_delay:.1f} % | "
                   f"{100 * a.spec_share_no_feedforward:.1f} % | {a.worst_plants_meeting_spec} of "
                   f"{len(a.worst_members)} | {a.peak_median_um:.3g} / {a.peak_max_um:.3g} | "
                   f"{'yes' if a.passes() else 'no'} |")
    n = rows[0][2] if rows else None
    if n is not None:
        out += ["", f"{n.grid} grid members and {n.samples} random members (seed {SEED}); the designs are those of "
                "[the controller comparison](controller_comparison.md).", ""]
    out += [f"Check (design, worst spectral radius, disk margins dB / deg, % meeting the spec): `{check}`", ""]
    return "\n".join(out)


def _overrides(items: Sequence[str], parser: argparse.ArgumentParser) -> dict[str, Any]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            parser.error(f"--set {item!r}: expected NAME=VALUE")
        parsed = yaml.safe_load(value)
        if isinstance(parsed, str):         # YAML 1.1 reads 1e-8 (no dot) as text
            try:
                parsed = float(parsed)
            except ValueError:
                pass
        out[name] = parsed
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="robustness", description=__doc__.split("\n\n")[0])
    parser.add_argument("--params-file", type=Path, action="append", default=[],
                        help="parameter YAML the nodes would get (repeatable; default: the nodes' defaults)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override a controller parameter (YAML value), e.g. design_method=pole_placement")
    parser.add_argument("--driver-set", action="append", default=[], metavar="NAME=VALUE",
                        help="override a valve driver parameter, e.g. inverse_model=static")
    parser.add_argument("--samples", type=int, default=SAMPLES, help=f"random members (default {SAMPLES})")
    parser.add_argument("--seed", type=int, default=SEED, help=f"seed of the sample (default {SEED})")
    parser.add_argument("--grid-angles", type=int, default=GRID_ANGLES,
                        help=f"film orientations of the grid in [0, 180) deg (default {GRID_ANGLES})")
    parser.add_argument("--worst-plant", type=Path, help="write the worst plant found as a sim-plant YAML here")
    parser.add_argument("--all", action="store_true",
                        help="every design of the controller comparison, each with design_delay 1 and 0; "
                             "writes robustness.md into --out")
    parser.add_argument("--out", type=Path, default=Path("docs"), help="folder of robustness.md (with --all)")
    args = parser.parse_args(argv)
    if args.samples < 1 or args.grid_angles < 1:
        parser.error("--samples and --grid-angles must be >= 1")
    kw = {"samples": args.samples, "seed": args.seed, "grid_angles": args.grid_angles}
    try:
        if args.all:
            from hb_analysis.cases import DESIGNS
            rows = []
            for d in DESIGNS:
                for delay in (1, 0):
                    a = assess(args.params_file, {**d.controller, "design_delay": delay}, d.valve_driver, **kw)
                    rows.append((d, delay, a))
                    print(f"{d.name}, design delay {delay}: spectral radius {a.worst_spectral_radius:.4f}, "
                          f"{a.disk_margin[1]:.2f} dB / {a.disk_margin[2]:.1f} deg, spec {100 * a.spec_share:.1f} %",
                          flush=True)
            args.out.mkdir(parents=True, exist_ok=True)
            path = args.out / "robustness.md"
            path.write_text(document(rows, check_line(DESIGNS)))
            print(path)
            return 0
        a = assess(args.params_file, _overrides(args.set, parser), _overrides(args.driver_set, parser), **kw)
    except ParameterError as err:
        print(f"robustness: {err}", file=sys.stderr)
        return 2
    print(report(a))
    if args.worst_plant:
        args.worst_plant.write_text(worst_plant_yaml(a, node_parameters(args.params_file, "sim_plant",
                                                                        PLANT_PARAMETERS)))
        print(f"wrote {args.worst_plant}")
    return 0 if a.passes() else 1


if __name__ == "__main__":
    raise SystemExit(main())
