"""Identification: fit time for 60 s at 1 kHz, and what each excitation recovers.

    python bench/identification_fit.py [--seconds 60] [--noise 2000]   (after `source scripts/env.sh`)

Simulates the valve channel of the plant (``reference.valve_run_in_process``: its own
simulator, all four valves excited, pressure sensor noise ``--noise`` Pa) under the
paper's sine, a chirp and a PRBS, fits the default 2-pole/1-zero output-error model,
and prints per signal: the fit time (target <= 2 s for 60 s at 1 kHz), the fit (MATLAB
compare, %), the coefficients with their relative errors against Eq. 12 and the
identified poles.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from hb_sysid.excitation import ChirpExcitation, PrbsExcitation, SineExcitation
from hb_sysid.valve_fit import fit_output_error
from hb_analysis.reference import valve_run_in_process
from hb_model.valve import PAPER_DENOMINATOR, PAPER_NUMERATOR_BAR_PER_V

T = 1e-3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--noise", type=float, default=2000.0, help="pressure noise std (Pa)")
    args = parser.parse_args()
    want = np.array([*PAPER_NUMERATOR_BAR_PER_V, *PAPER_DENOMINATOR[1:]])
    print(f"{args.seconds:g} s at 1 kHz ({round(args.seconds / T) + 1} samples), pressure noise {args.noise:g} Pa")
    for name, ex in (("sine 0.25 Hz", SineExcitation()), ("chirp 0.05-200 Hz", ChirpExcitation(duration=args.seconds)),
                     ("prbs 2 ms bits", PrbsExcitation())):
        u, y = valve_run_in_process(ex, args.seconds, pressure_noise=args.noise, seed=7)
        began = time.perf_counter()
        fit = fit_output_error(u, y, T)
        elapsed = time.perf_counter() - began
        got = np.array([*fit.numerator_bar_per_v, *fit.denominator[1:]])
        rel = (got - want) / want
        print(f"{name:18s} fit time {elapsed:.2f} s ({fit.evaluations} evaluations), fit {fit.fit_percent:.2f} %, "
              f"b1 b0 a1 a0 = {np.array2string(got, precision=1)}, rel. error {np.array2string(rel, precision=4)}, "
              f"poles {np.array2string(np.real(fit.poles), precision=2)} rad/s")


if __name__ == "__main__":
    main()
