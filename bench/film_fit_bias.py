"""Film fit over seeds and films: is it unbiased, and is its stated uncertainty right?

    python bench/film_fit_bias.py [--seeds 20] [--seconds 20] [--instrument load valve_excitation] [--jobs 2]
                                  [--fit integrated|displacements|output_error]
    (after `source scripts/env.sh`)

``--fit displacements``: the fit that reads no velocity (``identify_film_displacements``, started from the
integrated fit), instead of the integrated equation with the velocity. ``--fit output_error``: the film and the
valves by output error on the held voltages (``hb_sysid.film_output_error``, started from the integrated fit and
the valve model; not in commissioning's stage 4 yet), on the whole record in segments of 250 samples.

For each of four films (the project's, ``PAPER_FILM``: principal axes at 45 degrees; it turned
by 10 and by 45 degrees; and the project's with every principal stiffness and damping x0.7,
the soft edge of the uncertainty set) and each instrument, ``--seeds`` closed-loop runs of
``--seconds`` in process (``hb_analysis.reference.run_in_process``: the nodes' cores, the
default controller, one sample of command delay, the film runs' sensor noise, a noise seed
of its own per run), each fitted as ``identify_film`` does (70 % estimation):

- ``load``: the film experiment's PRBS load, +-200 N per axis at 200 bits/s;
- ``valve_excitation``: no load; ``ValveForceExcitation`` (push-pull +-0.25 V, 50 bits/s) added
  to the valve commands, the fit's instruments taken from it.

Printed per film and instrument, and for all films together: the soft-axis stiffness
(mean error, its spread, mean standard error, mean error / standard error, share within 2
standard errors), the slow poles (share of runs whose 95 % intervals hold the truth), the
unstable-pole verdict (right / not determined / wrong; the median estimation record that
would determine it), the eight coefficients (the worst mean error / standard error, the
lowest share within 2 standard errors), the stiff poles (share within 2 standard errors) and
the soft-axis displacement the excitation causes. Targets, on all films of an instrument
together (80 runs at the defaults, so that chance alone misses rarely): share within 2 SE
>= 90 % (soft axis, every coefficient), |mean error / SE| <= 0.35 (the mean of 80 is itself
uncertain by 0.11), slow-pole intervals holding the truth in >= 90 %, at most 5 % wrong
verdicts. Exit status 1 when one misses.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, replace
from multiprocessing import Pool

import numpy as np
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import step_load_files
from hb_core.param_files import node_parameters
from hb_model.bearing import PAPER_FILM, BearingParameters, FilmCoefficients, bearing_model
from hb_model.uncertainty import NOMINAL_FILM_ANGLE, film
from hb_model.valve import ValveModel
from hb_plant.config import PLANT_PARAMETERS
from hb_sysid.excitation import ValveForceExcitation
from hb_sysid.film_fit import NAMES, acting_voltage
from hb_sysid.film_output_error import fit_film_output_error
from hb_sysid.film_report import RUN_NOISE, identify_film, identify_film_displacements, loop_film_data

FILMS = {"paper (45 deg)": PAPER_FILM, "turned 10 deg": film(NOMINAL_FILM_ANGLE + np.radians(10.0)),
         "turned 45 deg": film(NOMINAL_FILM_ANGLE + np.radians(45.0)),
         "x0.7 (45 deg)": film(NOMINAL_FILM_ANGLE, (0.7, 0.7), (0.7, 0.7))}
LOAD = {"load_profile": "prbs", "load_magnitude": 200.0, "load_frequency": 200.0, "load_start": 0.0,
        "load_duration": 1e6}
EXCITATION = ValveForceExcitation()
COVERAGE, MEAN_Z, WRONG = 0.90, 0.35, 0.05
BIAS = float(node_parameters(step_load_files(), "sim_plant", PLANT_PARAMETERS)["bias_pressure"])
OE_SEGMENT = 250
"""samples per segment of the output-error fit in process (every voltage known: 80 segments in 20 s)"""


def soft_truth(f: FilmCoefficients) -> float:
    """n' K n along the soft principal axis of the true film (N/m)."""
    _vals, vecs = np.linalg.eigh((f.stiffness + f.stiffness.T) / 2.0)
    n = vecs[:, 0]
    return float(n @ f.stiffness @ n)


def one_run(args: tuple[str, str, int, float, str]) -> dict[str, object]:
    """Simulate and fit one run; the figures the table needs."""
    name, instrument, seed, seconds, method = args
    truth = FILMS[name]
    plant = {**RUN_NOISE, "noise_seed": seed, **truth.as_lists()}
    if instrument == "load":
        rec = run_in_process(step_load_files(), round(seconds * 1000), **LOAD, **plant)
        data = loop_film_data(rec)
    else:
        rec = run_in_process(step_load_files(), round(seconds * 1000), load_profile="none",
                             voltage_excitation=EXCITATION.at, **plant)
        data = loop_film_data(rec, np.array([EXCITATION.at(t) for t in rec.time]))
    fit = identify_film(data).fit
    if method == "displacements":
        fit = identify_film_displacements(data, fit.film, instrument=instrument).fit
    elif method == "output_error":          # the valves held each voltage one sample after it was commanded
        held = replace(data, voltage=acting_voltage(data.voltage, 1))
        fit = fit_film_output_error(held, fit.film, [ValveModel()] * 4, certain=np.arange(data.t.size) > 0,
                                    noise=(RUN_NOISE["noise_displacement_std"], RUN_NOISE["noise_pressure_std"]),
                                    bias_pressure=BIAS, segment=OE_SEGMENT).film
    soft = fit.soft_axis()
    true_poles = bearing_model(BearingParameters(film=truth)).open_loop_poles
    poles, p_re, _ = fit.open_loop_poles()
    verdict = fit.unstable_pole()
    right = "unstable" if np.max(true_poles.real) > 0 else "no unstable pole"
    n_soft = np.array([np.cos(np.radians(soft["angle_deg"])), np.sin(np.radians(soft["angle_deg"]))])
    x_soft = data.state[:, [0, 2]] @ n_soft
    return {"k_err": soft["stiffness_N_per_m"] - soft_truth(truth), "k_se": soft["stiffness_std"],
            "slow_in": list(fit.slow_poles().holds(true_poles)),
            "stiff_z": [(poles[i].real - true_poles[i].real) / p_re[i] for i in (0, 1)],
            "verdict": "right" if verdict.verdict == right else "undetermined" if not verdict.determined else "wrong",
            "needed_s": np.nan if verdict.needed is None else verdict.needed.duration_s,
            "z": (fit.theta - np.concatenate([truth.stiffness.ravel(), truth.damping.ravel()])) / fit.std,
            "coef_err": fit.theta - np.concatenate([truth.stiffness.ravel(), truth.damping.ravel()]),
            "coef_se": fit.std, "x_soft_rms": float(np.std(x_soft)), "x_soft_peak": float(np.max(np.abs(x_soft))),
            "fit_s": fit.fit_time_s}


@dataclass
class Row:
    film: str
    instrument: str
    runs: list[dict[str, object]]

    def column(self, key: str) -> np.ndarray:
        return np.array([r[key] for r in self.runs], dtype=float)

    def misses(self) -> list[str]:
        """The targets (module docstring) this row misses."""
        out = []
        k_err, k_se = self.column("k_err"), self.column("k_se")
        if np.mean(np.abs(k_err) <= 2 * k_se) < COVERAGE:
            out.append("soft-axis stiffness: share within 2 SE")
        if abs(np.mean(k_err / k_se)) > MEAN_Z:
            out.append("soft-axis stiffness: mean error / SE")
        if np.min(np.mean(self.column("slow_in"), axis=0)) < COVERAGE:
            out.append("slow poles: share of intervals holding the truth")
        if np.mean([r["verdict"] == "wrong" for r in self.runs]) > WRONG:
            out.append("unstable pole: wrong verdicts")
        z = self.column("z")
        if np.min(np.mean(np.abs(z) <= 2, axis=0)) < COVERAGE:
            out.append("coefficients: share within 2 SE")
        if np.max(np.abs(z.mean(axis=0))) > MEAN_Z:
            out.append("coefficients: mean error / SE")
        return out

    def line(self) -> str:
        k_err, k_se = self.column("k_err"), self.column("k_se")
        slow = np.mean(self.column("slow_in"), axis=0)
        verdicts = [r["verdict"] for r in self.runs]
        z = self.column("z")
        worst = int(np.argmax(np.abs(z.mean(axis=0))))
        stiff = np.mean(np.abs(self.column("stiff_z")) <= 2, axis=0)
        return (f"{self.film:15s} {self.instrument:16s} {k_err.mean():7.0f} {k_err.std():6.0f} {k_se.mean():6.0f} "
                f"{np.mean(k_err / k_se):+5.2f} {np.mean(np.abs(k_err) <= 2 * k_se):5.2f} | "
                f"{slow[0]:4.2f} {slow[1]:4.2f} | "
                f"{verdicts.count('right'):3d}/{verdicts.count('undetermined'):3d}/{verdicts.count('wrong'):3d} "
                f"{np.nanmedian(self.column('needed_s')):6.0f} | {NAMES[worst]} {z.mean(axis=0)[worst]:+5.2f} "
                f"{np.min(np.mean(np.abs(z) <= 2, axis=0)):4.2f} | {stiff.min():4.2f} | "
                f"{np.mean(self.column('x_soft_rms')) * 1e6:5.1f} {np.max(self.column('x_soft_peak')) * 1e6:5.1f}")


HEADER = (f"{'film':15s} {'instrument':16s} {'soft k: mean':>12s} {'sd':>6s} {'SE':>6s} {'err/SE':>5s} {'in2SE':>5s} | "
          "slow in 95% | right/undet/wrong need_s | coefficients: worst err/SE, min in2SE | stiff poles in2SE | "
          "x_soft rms, peak (um)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--instrument", nargs="+", default=["load", "valve_excitation"],
                        choices=["load", "valve_excitation"])
    parser.add_argument("--films", nargs="+", default=list(FILMS), choices=list(FILMS))
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--fit", choices=["integrated", "displacements", "output_error"], default="integrated")
    args = parser.parse_args()
    began = time.perf_counter()
    cases = [(f, i) for f in args.films for i in args.instrument]
    # a seed of its own for every run: the films' errors are then independent
    work = [(f, i, 1000 * c + s, args.seconds, args.fit) for c, (f, i) in enumerate(cases) for s in range(args.seeds)]
    if args.jobs > 1:
        with Pool(args.jobs) as pool:
            results = pool.map(one_run, work)
    else:
        results = [one_run(w) for w in work]
    rows = [Row(f, i, results[c * args.seeds:(c + 1) * args.seeds]) for c, (f, i) in enumerate(cases)]
    pooled = [Row("all films", i, [r for row in rows if row.instrument == i for r in row.runs])
              for i in args.instrument]
    print(f"{args.fit} fit; {args.seeds} seeds x {args.seconds:g} s per film and instrument (fit on the first 70 %); "
          f"wall time {time.perf_counter() - began:.0f} s, mean fit time "
          f"{np.mean([r['fit_s'] for r in results]):.2f} s")
    print(HEADER)
    for row in rows:
        print(row.line())
    misses = []
    for row in pooled:
        print(row.line())
        misses += [f"{row.instrument}: {m}" for m in row.misses()]
    for m in misses:
        print(f"MISSED: {m}")
    print("all targets met" if not misses else f"{len(misses)} target(s) missed")
    return 1 if misses else 0


if __name__ == "__main__":
    sys.exit(main())
