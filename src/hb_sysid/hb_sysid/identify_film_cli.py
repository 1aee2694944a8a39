"""``ros2 run hb_sysid identify_film <bag>``: the bearing's film K, C from a closed-loop record.

The record needs the state (displacement and velocity), the recess pressures and the
load, which must vary along both axes (``load_profile: prbs``: the film experiment);
recorded voltages let the fit correct the pressures' bend inside a sample with the valve
model (``--valve-params``: the rig's YAML, e.g. identify_valve's). Fits on the first
70 % (two-stage least squares with load instruments, ``hb_sysid.film_fit``), validates
on the rest, prints the eight coefficients with standard errors, the open-loop poles
they imply (the slow pair with 95 % intervals), whether the record determines the unstable
pole (and if not, the record that would: docs/film_identification.md) and the command
delay (estimated unless ``--command-delay``), and writes into
``--out`` (default: beside the bag) ``identified_film.yaml`` (``film_stiffness``,
``film_damping`` under ``/**``: give it after rig.yaml to sim_plant, sfc_controller and
design_tool) and ``film_identification.json``.
Exit status: 0 done, 1 unusable bag or data.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import yaml
from hb_model.valve import ValveModel

from hb_bag.bag import BagError, read_series
from hb_sysid.film_fit import INSTRUMENTS, NAMES
from hb_sysid.film_fit_result import UnstablePole
from hb_sysid.film_report import (DEFAULT_VALIDATION_FRACTION, FilmIdentification, film_data, film_metrics,
                                  identify_film, write_film_parameters)
from hb_sysid.valve_fit import IdentificationError


def valve_of(path: Path | None) -> ValveModel:
    if path is None:
        return ValveModel()
    p = (yaml.safe_load(path.read_text()) or {}).get("/**", {}).get("ros__parameters", {})
    return ValveModel(numerator_bar_per_v=tuple(p.get("valve_numerator", ValveModel().numerator_bar_per_v)),
                      denominator=tuple(p.get("valve_denominator", ValveModel().denominator)))


def describe(ident: FilmIdentification) -> str:
    fit = ident.fit
    lines = ["film coefficients (K: N/m, C: N s/m):"]
    lines += [f"  {n} = {v:.6g} +- {s:.2g} ({abs(s / v) * 100 if v else float('inf'):.2f} %)"
              for n, v, s in zip(NAMES, fit.theta, fit.std, strict=True)]
    poles, p_re, _ = fit.open_loop_poles()
    slow = fit.slow_poles()
    (a, b), (c, d) = slow.lower_real_interval, slow.upper_real_interval
    lines.append(f"open-loop poles (rad/s): stiff {poles[0].real:.5g} +- {p_re[0]:.2g}, {poles[1].real:.5g} +- "
                 f"{p_re[1]:.2g}; slow " + ", ".join(f"{p:.4g}" if p.imag else f"{p.real:.4g}" for p in slow.poles)
                 + f", 95 % intervals of their real parts [{a:.3g}, {b:.3g}] and [{c:.3g}, {d:.3g}] "
                 f"(a complex pair in {100 * slow.complex_share:.0f} % of the coefficients' draws)")
    soft = fit.soft_axis()
    lines.append(f"soft principal axis at {soft['angle_deg']:.2f} deg: stiffness {soft['stiffness_N_per_m']:.4g} +- "
                 f"{soft['stiffness_std']:.2g} N/m, damping {soft['damping_N_s_per_m']:.4g} +- "
                 f"{soft['damping_std']:.2g} N s/m (sets the unstable pole)")
    lines.append(unstable_pole_line(fit.unstable_pole()))
    lines.append(f"fit of the integrated equation: x {fit.fit_percent_estimation[0]:.2f} %, "
                 f"y {fit.fit_percent_estimation[1]:.2f} % (estimation, {ident.estimation_samples} samples); "
                 f"x {ident.validation_fit[0]:.2f} %, y {ident.validation_fit[1]:.2f} % on {ident.validation_source}")
    search = ", ".join(f"d={d}: {e:.3g}" for d, e in fit.command_delay_search)
    lines.append(f"command delay: {fit.command_delay} samples (voltage to the interval it acts over), "
                 + (f"estimated; equation error rms {search}" if search else "given"))
    lines.append(f"instruments: the {fit.instrument.replace('_', ' ')}; fit time {fit.fit_time_s:.2f} s")
    return "\n".join(lines)


def unstable_pole_line(u: UnstablePole) -> str:
    """``FilmFit.unstable_pole`` in words, with the record that would determine it."""
    line = (f"unstable open-loop pole: {u.verdict} (det K / stiff principal stiffness {u.stiffness:.4g} +- "
            f"{u.stiffness_std:.2g} N/m, z = {u.z:.2f})")
    if u.needed is not None:
        n = u.needed
        line += (f"; to resolve {n.resolve:.0f} N/m at 2 standard errors: a record {n.duration_factor:.3g} x as long "
                 f"({n.duration_s:.0f} s of estimation data) at this excitation, or {n.amplitude_factor:.3g} x its "
                 f"amplitude along the soft axis ({u.soft_axis_angle_deg:.0f} deg)")
    return line


def write_outputs(ident: FilmIdentification, out: Path) -> None:
    """``identified_film.yaml`` and ``film_identification.json`` into ``out``, and the description printed."""
    out.mkdir(parents=True, exist_ok=True)
    write_film_parameters(ident.fit, out / "identified_film.yaml")
    (out / "film_identification.json").write_text(json.dumps(film_metrics(ident), indent=2) + "\n")
    print(describe(ident))
    print(f"wrote {out / 'identified_film.yaml'}, film_identification.json")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path)
    parser.add_argument("--out", type=Path, help="output directory (default: the bag's parent)")
    parser.add_argument("--valve-params", type=Path,
                        help="YAML with valve_numerator/valve_denominator under /** (default Eq. 12)")
    parser.add_argument("--validation-fraction", type=float, default=DEFAULT_VALIDATION_FRACTION)
    parser.add_argument("--lags", type=int, default=20, help="instrument lags of each load component (default 20)")
    parser.add_argument("--command-delay", type=int,
                        help="samples from a recorded voltage to the interval it acts over (default: estimated, 0..3)")
    parser.add_argument("--instrument", choices=INSTRUMENTS,
                        help="the external signal the instruments come from (default: the valve excitation if the "
                             "record has one, else the load)")
    args = parser.parse_args(argv)
    out = args.out or args.bag.resolve().parent
    try:
        ident = identify_film(film_data(read_series(args.bag)), valve=valve_of(args.valve_params),
                              validation_fraction=args.validation_fraction, lags=args.lags,
                              command_delay=args.command_delay, instrument=args.instrument)
    except (BagError, IdentificationError, OSError) as err:
        print(f"identify_film: {err}", file=sys.stderr)
        return 1
    write_outputs(ident, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
