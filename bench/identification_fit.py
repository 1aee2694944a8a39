"""Identification: fit time for 60 s at 1 kHz with the delay search, and what each excitation recovers.

    python bench/identification_fit.py [--seconds 60] [--noise 2000] [--delay 1] [--report DIR]
    (after `source scripts/env.sh`)

Simulates the valve channel of the plant (``reference.valve_run_in_process``: its own
simulator, all four valves excited, ``--delay`` samples of transport delay between the
commanded voltage and the valves, pressure sensor noise ``--noise`` Pa) under the
paper's sine, a chirp and a PRBS, fits the default 2-pole/1-zero output-error model
with its delay searched over 0..20 samples and its initial conditions estimated
(``fit_output_error``, the whole record), and prints per signal: the fit time, wall and
CPU (target <= 2 s for 60 s at 1 kHz), the estimated delay with its confidence set,
the fit (MATLAB compare, %), the coefficients with their standard errors and their
errors against Eq. 12, and the identified poles. The load average is printed first and
last: on a shared 2-core machine the wall time follows it. ``--report DIR``: the whole
``identify_valve`` report of the PRBS record (70 % estimation, 30 % validation, order
table) printed, and its figures written into DIR (``docs/`` holds them as
``valve_id_*.png``).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from hb_analysis.reference import valve_run_in_process
from hb_model.valve import PAPER_DENOMINATOR, PAPER_NUMERATOR_BAR_PER_V
from hb_sysid.excitation import ChirpExcitation, PrbsExcitation, SineExcitation
from hb_sysid.identify_valve_cli import describe
from hb_sysid.valve_fit import fit_output_error
from hb_sysid.valve_report import Settings, ValveData, identify, plot_bode, plot_figure11, plot_residuals

T = 1e-3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--noise", type=float, default=2000.0, help="pressure noise std (Pa)")
    parser.add_argument("--delay", type=int, default=1, help="transport delay of the simulated valve (samples)")
    parser.add_argument("--report", type=Path, help="write the PRBS record's report figures here")
    args = parser.parse_args()
    want = np.array([*PAPER_NUMERATOR_BAR_PER_V, *PAPER_DENOMINATOR[1:]])
    print(f"{args.seconds:g} s at 1 kHz ({round(args.seconds / T) + 1} samples), pressure noise {args.noise:g} Pa, "
          f"true delay {args.delay} samples; load average {os.getloadavg()[0]:.2f}")
    for name, ex in (("sine 0.25 Hz", SineExcitation()), ("chirp 0.05-200 Hz", ChirpExcitation(duration=args.seconds)),
                     ("prbs 2 ms bits", PrbsExcitation())):
        u, y = valve_run_in_process(ex, args.seconds, pressure_noise=args.noise, seed=7, input_delay=args.delay)
        began, cpu = time.perf_counter(), time.process_time()
        fit = fit_output_error(u, y, T)
        elapsed, cpu = time.perf_counter() - began, time.process_time() - cpu
        rel = (fit.theta - want) / want
        print(f"{name:18s} fit time {elapsed:.2f} s wall, {cpu:.2f} s CPU ({fit.evaluations} evaluations), "
              f"delay {fit.delay.samples} (95 % set {list(fit.delay.confidence_set)}), fit {fit.fit_percent:.2f} %\n"
              f"{'':18s} b1 b0 a1 a0 = {np.array2string(fit.theta, precision=1)} "
              f"+- {np.array2string(fit.theta_std, precision=2)}, rel. error {np.array2string(rel, precision=4)}, "
              f"poles {np.array2string(np.real(fit.poles), precision=2)} rad/s")
    print(f"load average {os.getloadavg()[0]:.2f}")
    if args.report:
        args.report.mkdir(parents=True, exist_ok=True)
        ident = identify(ValveData(np.arange(u.size) * T, u, y), Settings(order_table=True))
        print(describe(ident), "\naccepted" if ident.accepted else f"\nnot accepted: {ident.reasons}")
        plot_figure11(ident, args.report / "valve_id_figure11.png", f"PRBS, {args.delay} sample(s) of delay")
        plot_bode(ident, args.report / "valve_id_bode.png")
        plot_residuals(ident, args.report / "valve_id_residuals.png")


if __name__ == "__main__":
    main()
