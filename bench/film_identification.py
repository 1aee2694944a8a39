"""Film identification: fit time for 60 s at 1 kHz, truth vs identified, and the redesign it allows.

    python bench/film_identification.py [--seconds 60] [--figure docs/film_redesign_step.png]
    (after `source scripts/env.sh`)

Runs the closed loop in process (``reference.run_in_process``: the nodes' cores, the
default controller) on a plant whose film is not the default (not symmetric, one
unstable open-loop pole: the film of ``tests/test_film_identification_graph.py``), with
a PRBS load of +-200 N per axis at 200 bits/s and sensor noise (5 nm, 1 um/s, 500 Pa);
fits K and C (``hb_sysid.film_report.identify_film``: 70 % estimation, 30 % validation)
and prints the fit time (target <= 2 s for 60 s at 1 kHz) with the load average, the
eight coefficients against the truth, the implied open-loop poles, the soft axis, the slow
poles' intervals and the unstable-pole verdict.
Then the lab's loop: the controller redesigned on the identified film (what
``design_tool --params-file identified_film.yaml`` writes) against the default design,
both on the true plant under the demo's step load (step_load.yaml), with the design on
the true film as reference: peak eccentricity and the largest difference from the
reference; ``--figure`` plots the three responses.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import step_load_files
from hb_core.param_files import node_parameters
from hb_controller.config import CONTROLLER_PARAMETERS, FILM_FROM_PARAMETERS, design_from_parameters
from hb_model.bearing import BearingParameters, FilmCoefficients, bearing_model
from hb_plant.config import PLANT_PARAMETERS
from hb_sysid.film_fit import NAMES
from hb_sysid.film_report import identify_film, loop_film_data
from hb_sysid.identify_film_cli import unstable_pole_line

TRUE = FilmCoefficients.of([77.499e6, 77.601e6, 77.401e6, 77.499e6], [525.4e3, 524.6e3, 524.6e3, 525.4e3])
NOISE = {"noise_displacement_std": 5e-9, "noise_velocity_std": 1e-6, "noise_pressure_std": 500.0, "noise_seed": 7}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--figure", type=Path, help="write the default-vs-redesigned step plot here")
    args = parser.parse_args()
    rec = run_in_process(step_load_files(), round(args.seconds * 1000), load_profile="prbs", load_magnitude=200.0,
                         load_frequency=200.0, load_start=0.0, load_duration=1e6, **NOISE, **TRUE.as_lists())
    data = loop_film_data(rec)
    load_before = os.getloadavg()[0]
    began, cpu = time.perf_counter(), time.process_time()
    ident = identify_film(data)
    elapsed, cpu = time.perf_counter() - began, time.process_time() - cpu
    fit = ident.fit
    truth = np.concatenate([TRUE.stiffness.ravel(), TRUE.damping.ravel()])
    print(f"{args.seconds:g} s at 1 kHz ({data.t.size} samples; {ident.estimation_samples} estimate): fit time "
          f"{elapsed:.3f} s wall, {cpu:.3f} s CPU, load average {load_before:.2f}")
    print(f"{'':6s} {'truth':>12s} {'identified':>12s} {'std':>9s} {'error %':>8s} {'error/std':>9s}")
    for n, t, v, s in zip(NAMES, truth, fit.theta, fit.std, strict=True):
        print(f"{n:6s} {t:12.6g} {v:12.6g} {s:9.2g} {100 * (v - t) / t:8.3f} {(v - t) / s:9.2f}")
    poles, p_re, p_im = fit.open_loop_poles()
    print("open-loop poles, truth:     ", np.round(bearing_model(BearingParameters(film=TRUE)).open_loop_poles, 3))
    print("open-loop poles, identified:", np.round(poles, 3), "std real", np.round(p_re, 3), "imag", np.round(p_im, 3))
    print("soft axis:", {k: round(v, 2) for k, v in fit.soft_axis().items()}, "(truth: 135 deg, -2000 N/m, 800 N s/m)")
    slow = fit.slow_poles()
    print(f"slow poles, 95 % intervals of the real parts: {np.round(slow.lower_real_interval, 2)}, "
          f"{np.round(slow.upper_real_interval, 2)}")
    print(unstable_pole_line(fit.unstable_pole()))
    print(f"fit of the integrated equation, validation: x {ident.validation_fit[0]:.2f} %, "
          f"y {ident.validation_fit[1]:.2f} %")
    print(f"command delay: {fit.command_delay} samples (estimated; equation error rms per delay "
          f"{ {d: round(e, 5) for d, e in fit.command_delay_search} }); fixed-point passes {fit.passes}")
    began = time.perf_counter()
    baseline = np.linalg.lstsq(np.column_stack([data.state, np.ones(data.t.size)]), data.pressure, rcond=None)
    print(f"baseline in the same run: one least-squares solve of the record's pressures on its states "
          f"({baseline[0].shape[0]} regressors) {time.perf_counter() - began:.3f} s; load average "
          f"{os.getloadavg()[0]:.2f}")

    files = step_load_files()
    steps = round(node_parameters(files, "sim_plant", PLANT_PARAMETERS)["duration"] / 1e-3)
    runs = {}
    for label, film in (("designed on the true film", TRUE), ("default design", None),
                        ("redesigned on the identified film", fit.film)):
        # what identified_film.yaml gives the controller: the film, and design_film: parameters
        controller = {**film.as_lists(), "design_film": FILM_FROM_PARAMETERS} if film is not None else {}
        design = design_from_parameters(node_parameters(files, "sfc_controller", CONTROLLER_PARAMETERS, **controller))
        r = run_in_process(files, steps, controller=controller, **TRUE.as_lists())
        ecc = np.hypot(r.true_state[:, 0], r.true_state[:, 2])
        runs[label] = (r.time, ecc)
        cl = design.gains.closed_loop_poles_continuous
        ref = runs["designed on the true film"][1]
        print(f"{label:34s}: peak eccentricity {ecc.max() * 1e6:.4f} um, largest difference from the design on "
              f"the true film {np.abs(ecc - ref).max() * 1e9:.2f} nm; slowest design pole {np.max(cl.real):.1f} rad/s")
    if args.figure:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(8, 4))
        for (label, (t, ecc)), style in zip(runs.items(), ("k-", "r--", "b:"), strict=True):
            ax.plot(t, ecc * 1e6, style, label=label)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("eccentricity (um)")
        ax.set_title("step load on the true plant (film not the default)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
        fig.tight_layout()
        fig.savefig(args.figure, dpi=120)
        plt.close(fig)
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
