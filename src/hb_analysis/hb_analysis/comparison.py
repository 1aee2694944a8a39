"""Every controller design against every disturbance case, in process (no ROS import).

    ros2 run hb_analysis compare_controllers --out docs      # or python -m hb_analysis.comparison

Runs the plant, controller and valve-driver cores (``reference.run_in_process``, the
loop the lockstep graph reproduces to 1e-9) for each design in ``DESIGNS`` and each
case in ``CASES``, and writes ``controller_comparison.md`` / ``.csv`` and one plot per
case into the output folder. Deterministic: the same code gives the same table, so the
docs' copy is kept generated (a test compares it with a fresh run).

Metrics are taken on the simulated shaft's true state (not the noisy measurement):

- peak and RMS eccentricity e = |(delta_x, delta_y)| over the run (um);
- 2 % settling after the load goes on and off: the time from the edge until e stays
  within 2 % of its largest deviation from its final value in that segment (final =
  mean over the segment's last 10 %); "-" for a case without that edge, "no" if it
  never settles before the next edge;
- steady offset: mean e over the last 10 % of the load window (um);
- peak |P_i - P_0| of the recess pressures (bar), and the time any pressure command
  or valve voltage sat on its limit (ms).
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from hb_core.param_files import node_parameters
from hb_plant.config import PLANT_PARAMETERS
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS
from numpy.typing import NDArray

from hb_analysis.cases import CASES, DESIGNS, Case, Design
from hb_analysis.reference import LoopRecord, run_in_process
from hb_analysis.robustness import Assessment, assess
from hb_analysis.step_metrics import settling_time

UM_PER_M, BAR_PER_PA = 1.0e6, 1.0e-5
SETTLING_BAND = 0.02
RESOLUTION = 1.0e-3
"""Table values below this (um, bar, ms) are shown as '<0.001'."""


COLUMNS = ("design", "case", "peak_um", "rms_um", "settle_on_ms", "settle_off_ms", "offset_um",
           "peak_dp_bar", "saturated_ms")
HEADERS = ("design", "case", "peak e (um)", "RMS e (um)", "2 % settling, load on (ms)",
           "2 % settling, load off (ms)", "steady offset (um)", "peak abs(P - P_0) (bar)", "saturated (ms)")


def _segment_settling(t: NDArray[np.float64], e: NDArray[np.float64], t0: float, t1: float) -> float | None:
    window = (t >= t0) & (t < t1)
    ew = e[window]
    tail = ew[-max(1, ew.size // 10):]
    final = float(tail.mean())
    deviation = np.abs(e - final)
    band = SETTLING_BAND * float(deviation[window].max())
    return settling_time(t, deviation, t0, t1, band)


def case_metrics(record: LoopRecord, plant: Mapping[str, Any], driver: Mapping[str, Any]) -> dict[str, Any]:
    """The comparison's metrics of one run (see the module docstring)."""
    t = record.time
    e = np.hypot(record.true_state[:, 0], record.true_state[:, 2])
    start, duration = plant["load_start"], plant["load_duration"]
    stop, t_end = start + duration, float(t[-1]) + 1e-12
    edges_off = plant["load_profile"] in ("step", "milling", "unbalance")
    on = _segment_settling(t, e, start, stop if edges_off else t_end) if plant["load_profile"] == "step" else None
    off = _segment_settling(t, e, stop, t_end) if edges_off and stop < t_end else None
    load_end = stop if edges_off else t_end
    in_load = (t >= start + 0.9 * (load_end - start)) & (t < load_end)
    p0, ps = plant["bias_pressure"], plant["supply_pressure"]
    cmd, v = record.pressure_command, record.voltage
    saturated = (np.any((cmd <= 0.0) | (cmd >= ps), axis=1)
                 | np.any((v <= driver["voltage_min"]) | (v >= driver["voltage_max"]), axis=1))
    return {"peak_um": float(e.max()) * UM_PER_M, "rms_um": float(np.sqrt(np.mean(e**2))) * UM_PER_M,
            "settle_on_ms": on, "settle_off_ms": off,
            "offset_um": float(e[in_load].mean()) * UM_PER_M,
            "peak_dp_bar": float(np.abs(record.recess_pressure - p0).max()) * BAR_PER_PA,
            "saturated_ms": float(np.count_nonzero(saturated)) * plant["control_period"] * 1e3,
            "_on_edge": plant["load_profile"] == "step", "_off_edge": edges_off}


@dataclass
class Result:
    design: Design
    case: Case
    record: LoopRecord
    metrics: dict[str, Any]


def run_comparison(files: Sequence[Path], designs: Sequence[Design] = DESIGNS,
                   cases: Sequence[Case] = CASES) -> list[Result]:
    """Run every design against every case, in process."""
    results = []
    for case in cases:
        plant = node_parameters(files, "sim_plant", PLANT_PARAMETERS, **case.plant)
        for d in designs:
            driver = node_parameters(files, "valve_driver", VALVE_DRIVER_PARAMETERS, **d.valve_driver)
            record = run_in_process(files, case.steps, controller=d.controller, valve_driver=d.valve_driver,
                                    **case.plant)
            results.append(Result(d, case, record, case_metrics(record, plant, driver)))
    return results


def _cell(m: dict[str, Any], key: str) -> str:
    value = m[key]
    if key in ("settle_on_ms", "settle_off_ms"):
        if not m["_on_edge" if key == "settle_on_ms" else "_off_edge"]:
            return "-"
        return "no" if value is None else f"{value * 1e3:.1f}"
    if math.isfinite(value) and abs(value) < RESOLUTION:
        # below what the loop resolves: rounding residue that differs between machines' BLAS
        return f"<{RESOLUTION:g}"
    return f"{value:.3g}" if math.isfinite(value) and abs(value) < 1e4 else f"{value:.3e}"


def rows(results: Sequence[Result]) -> list[list[str]]:
    return [[r.design.name, r.case.name, *(_cell(r.metrics, k) for k in COLUMNS[2:])] for r in results]


ROBUSTNESS_SAMPLES, ROBUSTNESS_GRID_ANGLES = 200, 12
"""The comparison's robustness columns come from a smaller study than docs/robustness.md (1,000 + 432)."""


def robustness_of(files: Sequence[Path], designs: Sequence[Design]) -> dict[str, Assessment]:
    """The robustness figures of every design over a sample of the uncertainty set (``robustness.assess``)."""
    return {d.name: assess(files, d.controller, d.valve_driver, samples=ROBUSTNESS_SAMPLES,
                           grid_angles=ROBUSTNESS_GRID_ANGLES) for d in designs}


def robustness_table(robust: Mapping[str, Assessment]) -> list[str]:
    """The robustness columns, one row per design."""
    a0 = next(iter(robust.values()))
    out = ["", "## Robustness", "",
           f"Over the uncertainty set ({a0.grid} film-grid members + {a0.samples} random members, seed "
           "1; the full study with 1,000 is [robustness.md](robustness.md)): the worst closed-loop spectral radius, "
           "the disk margins at the plant input on the nominal plant with one sample of delay (0 where that loop is "
           "unstable), and the share of sampled plants meeting the step specification.", "",
           "| design | worst spectral radius | disk gain margin (dB) | disk phase margin (deg) | meets the step "
           "spec | holds the set |", "|---|---|---|---|---|---|"]
    out += [f"| `{name}` | {a.worst_spectral_radius:.4f} | {a.disk_margin[1]:.2f} | {a.disk_margin[2]:.1f} | "
            f"{100 * a.spec_share:.1f} % | {'yes' if a.passes() else 'no'} |" for name, a in robust.items()]
    return out


def markdown(results: Sequence[Result], robust: Mapping[str, Assessment] | None = None) -> str:
    """The comparison as Markdown: the designs, the cases, the table, then the robustness columns."""
    designs = {r.design.name: r.design for r in results}
    cases = {r.case.name: r.case for r in results}
    out = ["# Controller comparison", "",
           "Generated by `ros2 run hb_analysis compare_controllers --out docs` (hb_analysis.comparison); "
           "do not edit by hand. Every run is the in-process loop of plant, controller and valve driver cores, "
           "which the lockstep DDS graph reproduces to 1e-9. Metrics are on the true shaft state; see the module "
           "docstring for their definitions.", "", "## Designs", "",
           "| design | what |", "|---|---|"]
    out += [f"| `{d.name}` | {d.description} |" for d in designs.values()]
    out += ["", "## Cases", "", "| case | what |", "|---|---|"]
    out += [f"| `{c.name}` | {c.description} |" for c in cases.values()]
    out += ["", "## Results", "", "| " + " | ".join(HEADERS) + " |", "|" + "---|" * len(HEADERS)]
    out += ["| " + " | ".join(row) + " |" for row in rows(results)]
    if robust:
        out += robustness_table(robust)
    out += ["", "Plots: `comparison_<case>.png` beside this file.", ""]
    return "\n".join(out)


def csv_text(results: Sequence[Result]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    w.writerows(rows(results))
    return buf.getvalue()


def plot_cases(results: Sequence[Result], out_dir: Path) -> list[Path]:
    """One PNG per case: eccentricity of every design against time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    paths = []
    for case in dict.fromkeys(r.case.name for r in results):
        fig, ax = plt.subplots(figsize=(9, 4.5))
        for r in (r for r in results if r.case.name == case):
            e = np.hypot(r.record.true_state[:, 0], r.record.true_state[:, 2]) * UM_PER_M
            ax.plot(r.record.time, e, label=r.design.name, lw=1)
        description = next(r.case.description for r in results if r.case.name == case)
        ax.set(xlabel="t (s)", ylabel="eccentricity (um)", yscale="log", ylim=(1e-4, None))
        ax.set_title(textwrap.fill(f"case {case}: {description}", 100), fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=3)
        fig.tight_layout()
        path = out_dir / f"comparison_{case}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def write_outputs(results: Sequence[Result], out_dir: Path, *, plots: bool = True,
                  robust: Mapping[str, Assessment] | None = None) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    md, table = out_dir / "controller_comparison.md", out_dir / "controller_comparison.csv"
    md.write_text(markdown(results, robust))
    table.write_text(csv_text(results))
    return [md, table, *(plot_cases(results, out_dir) if plots else [])]


def select(items: Sequence[Any], names: Sequence[str] | None, what: str) -> list[Any]:
    if not names:
        return list(items)
    by_name = {i.name: i for i in items}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise SystemExit(f"compare_controllers: unknown {what} {unknown}; known: {sorted(by_name)}")
    return [by_name[n] for n in names]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="compare_controllers", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("comparison"), help="output folder (default: comparison)")
    parser.add_argument("--params-file", type=Path, action="append", default=[],
                        help="parameter YAML the nodes would get (default: the nodes' defaults)")
    parser.add_argument("--design", action="append", help="run only these designs (repeatable)")
    parser.add_argument("--case", action="append", help="run only these cases (repeatable)")
    parser.add_argument("--no-plots", action="store_true", help="write the tables only")
    parser.add_argument("--no-robustness", action="store_true", help="leave out the robustness columns")
    args = parser.parse_args(argv)
    results = run_comparison(args.params_file, select(DESIGNS, args.design, "design"),
                             select(CASES, args.case, "case"))
    designs = select(DESIGNS, args.design, "design")
    robust = None if args.no_robustness else robustness_of(args.params_file, designs)
    for path in write_outputs(results, args.out, plots=not args.no_plots, robust=robust):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
