"""Stage 4's two film fits against the truth, on commissioning runs of the emulated target.

    python bench/film_displacements.py RUN [RUN ...]     (after `source scripts/env.sh`)

RUN: a commissioning run folder (``<folder>/run`` of ``tests/test_commission_graph.py``: ``4_film/bag`` and
``2_valves/valves.yaml`` in it, the rig's truth in ``../my_rig.yaml``). For each, stage 4's record is rebuilt
(the film window found from the held voltages: the first push-pull switch), fitted as stage 4 fits it
(``hb_sysid.film_report.identify_film_displacements`` from the integrated fit, with stage 2's valves), and
printed: each coefficient's error in its standard errors, the soft-axis stiffness against the truth on that
axis, the fit's unstable-pole verdict, and the integrated fit's largest error for comparison. Then the film by
output error from there (``hb_sysid.film_output_error``, not in stage 4 yet; weighted by the emulated sensors'
noise of ``my_rig.yaml``): the same figures, its residual per output in noise units and the segments it kept and
left out. The figures of docs/film_identification.md, "Displacements only" and "Output error", come from it.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from hb_bag.bag import HELD, read_series
from hb_core.param_files import node_parameters
from hb_core.rig_parameters import valve_from_parameters, valves_from_parameters
from hb_experiments.commission_loop import FILM_AMPLITUDE, FILM_WINDOW, film_record, film_signal
from hb_sysid.film_fit import FilmData
from hb_sysid.film_fit_result import FilmFit
from hb_sysid.film_output_error import fit_film_output_error
from hb_sysid.film_report import identify_film, identify_film_displacements
from hb_sysid.valve_fit import IdentificationError
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS

RIG = Path(__file__).resolve().parents[1] / "src" / "hb_bringup" / "config" / "rig.yaml"


def soft_against_truth(fit: FilmFit, truth: np.ndarray) -> tuple[dict[str, float], float, float]:
    """The fit's soft axis, the true stiffness along that axis, and the fit's error in its standard errors."""
    soft = fit.soft_axis()
    n = fit._soft_direction()
    true_soft = float(np.outer(n, n).ravel() @ truth[:4])
    return soft, true_soft, (soft["stiffness_N_per_m"] - true_soft) / soft["stiffness_std"]


def one(run: Path) -> str:
    rig = yaml.safe_load((run.parent / "my_rig.yaml").read_text())["rig_emulator"]["ros__parameters"]
    truth = np.array(rig["film_stiffness"] + rig["film_damping"])
    series = read_series(run / "4_film" / "bag")
    held = series[HELD]
    order = np.argsort(held.stamp)
    switched = held.stamp[order][1:][np.abs(np.diff(held.values[order, 0])) > 0.5]
    start = float(switched[0]) - 0.01                  # the signal starts on a bit boundary just before
    files = [RIG, run / "2_valves" / "valves.yaml"]
    p = node_parameters(files, "valve_driver", VALVE_DRIVER_PARAMETERS,
                        **film_signal(FILM_AMPLITUDE, start, FILM_WINDOW))
    data, certain = film_record(series, start, start + FILM_WINDOW, p)
    integrated = identify_film(data, valve=valve_from_parameters(p), instrument="valve_excitation", command_delay=0)
    began = time.perf_counter()
    ident = identify_film_displacements(data, integrated.fit.film, valves=valves_from_parameters(p))
    fit = ident.fit
    z = (fit.theta - truth) / fit.std
    soft, true_soft, z_soft = soft_against_truth(fit, truth)
    z_old = np.abs((integrated.fit.theta - truth) / integrated.fit.std).max()
    return (f"{run}: measured {np.mean(data.measured):.3f}; coefficients z {np.array2string(z, precision=1)} "
            f"(integrated fit: largest |z| {z_old:.0f}); soft axis {soft['stiffness_N_per_m']:.0f} +- "
            f"{soft['stiffness_std']:.0f} N/m, truth on it {true_soft:.0f}, z {z_soft:+.1f}; "
            f"verdict: {fit.unstable_pole().verdict}; validation {np.round(ident.validation_fit, 1)} %; "
            f"fit {time.perf_counter() - began:.1f} s\n" + output_error(rig, truth, data, certain, fit, p))


def output_error(rig: dict, truth: np.ndarray, data: FilmData, certain: np.ndarray, start_fit: FilmFit,
                 p: dict) -> str:
    """Stage 4's output-error fit of the record, against the truth."""
    began = time.perf_counter()
    noise = (float(rig.get("noise_displacement_std", 5e-9)), float(rig.get("noise_pressure_std", 2000.0)) or 1.0)
    try:
        oe = fit_film_output_error(data, start_fit.film, valves_from_parameters(p),
                                   certain=certain,
                                   noise=noise, bias_pressure=float(p["bias_pressure"]),
                                   base_valve=valve_from_parameters(p))
    except IdentificationError as err:
        return f"  output error: no fit: {err}"
    fit = oe.film
    soft, true_soft, z_soft = soft_against_truth(fit, truth)
    return (f"  output error: coefficients z {np.array2string((fit.theta - truth) / fit.std, precision=1)}, "
            f"relative error {np.array2string((fit.theta - truth) / np.abs(truth), precision=1)}; soft axis "
            f"{soft['stiffness_N_per_m']:.0f} +- {soft['stiffness_std']:.1f} N/m, truth on it {true_soft:.0f}, z "
            f"{z_soft:+.1f}; verdict: "
            f"{fit.unstable_pole().verdict}; residual rms {np.array2string(oe.residual_rms, precision=3)}; "
            f"segments {oe.segments} ({oe.segments_left_out} left out); fit {time.perf_counter() - began:.0f} s")


def main() -> int:
    if len(sys.argv) < 2:
        print(__doc__)
        return 2
    print(f"load average {os.getloadavg()[0]:.2f}")
    for run in sys.argv[1:]:
        print(one(Path(run)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
