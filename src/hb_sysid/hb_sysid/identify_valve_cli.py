"""``ros2 run hb_sysid identify_valve <bag>``: fit the valve model G(s) and its delay to a recorded experiment.

Reads the input (voltage) and output (pressure) channel from the bag, fits a
continuous-time output-error model (default 2 poles, 1 zero, as Eq. 12) with its
input delay (estimated unless ``--delay``) and initial conditions on the first 70 % of
the record, validates it on the rest (or on ``--validation-bag``), prints zeros, poles,
DC gain and delay with their standard errors, the fits and the residual analysis, and
writes into ``--out`` (default: beside the bag): ``figure11.png`` (whole record and a
zoomed window), ``bode.png`` (H1 estimate against the model with its confidence band),
``residuals.png``, ``identification.json`` and, only for an accepted model (or with
``--accept``), ``identified_valve.yaml`` (the rig's parameter format: give it after
rig.yaml to sim_plant and valve_driver).

Exit status: 0 accepted, 1 unusable bag or data, 3 model not accepted (reasons printed;
no YAML written).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from hb_bag.bag import PRESSURE, VOLTAGE, BagError, read_series
from hb_sysid.valve_fit import IdentificationError
from hb_sysid.valve_report import (DEFAULT_VALIDATION_FRACTION, Settings, ValveIdentification,
                                   identification_metrics, identify, plot_bode, plot_figure11, plot_residuals,
                                   valve_data, write_parameters)
from hb_sysid.valve_validation import Thresholds

NOT_ACCEPTED = 3


def add_channel_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--input-topic", default=VOLTAGE, help=f"input topic (default {VOLTAGE})")
    parser.add_argument("--input-channel", type=int, default=3, help="input channel, 1..4 (default 3)")
    parser.add_argument("--output-topic", default=PRESSURE, help=f"output topic (default {PRESSURE})")
    parser.add_argument("--output-channel", type=int, default=3, help="output channel, 1..4 (default 3, as the paper)")
    parser.add_argument("--poles", type=int, default=2, help="number of poles (default 2)")
    parser.add_argument("--zeros", type=int, default=1, help="number of zeros (default 1)")
    parser.add_argument("--delay", type=int, help="input delay in samples beyond the hold (default: estimated)")
    parser.add_argument("--max-delay", type=int, default=20, help="largest delay searched (samples, default 20)")
    parser.add_argument("--validation-fraction", type=float, default=DEFAULT_VALIDATION_FRACTION,
                        help="last part of the record kept for validation (default 0.3; 0: none)")
    parser.add_argument("--validation-bag", type=Path,
                        help="validate on this bag instead (the whole first bag estimates)")
    parser.add_argument("--min-fit", type=float, default=Thresholds.min_fit,
                        help=f"smallest validation fit accepted (%%, default {Thresholds.min_fit:g})")
    parser.add_argument("--max-relative-std", type=float, default=Thresholds.max_relative_std,
                        help=f"largest relative standard error accepted (default {Thresholds.max_relative_std:g})")
    parser.add_argument("--band-factor", type=float, default=Thresholds.band_factor,
                        help="poles further than this factor outside the excited band are not accepted "
                             f"(default {Thresholds.band_factor:g})")
    parser.add_argument("--accept", action="store_true", help="write the YAML even for a model not accepted")
    parser.add_argument("--order-table", action="store_true",
                        help="also fit 1-3 poles, 0-2 zeros and tabulate fit and AIC")
    parser.add_argument("--eq12", action="store_true", help="compare with the paper's Eq. 12 (plot and json)")


def settings_of(args: argparse.Namespace) -> Settings:
    return Settings(n_poles=args.poles, n_zeros=args.zeros, delay=args.delay, max_delay=args.max_delay,
                    validation_fraction=args.validation_fraction,
                    thresholds=Thresholds(args.min_fit, args.max_relative_std, args.band_factor),
                    order_table=args.order_table)


def identify_bag(bag: Path, out: Path, args: argparse.Namespace, title: str = "") -> ValveIdentification:
    """Fit and validate, then write the plots, the metrics and (if accepted or ``--accept``) the YAML into ``out``.

    Raises:
        BagError, IdentificationError: the bag or its data cannot be used; the message says why.
    """
    def read(path: Path):
        return valve_data(read_series(path), input_topic=args.input_topic, input_channel=args.input_channel,
                          output_topic=args.output_topic, output_channel=args.output_channel)
    data = read(bag)
    validation = read(args.validation_bag) if args.validation_bag else None
    ident = identify(data, settings_of(args), validation)
    out.mkdir(parents=True, exist_ok=True)
    yaml_path = out / "identified_valve.yaml"
    if yaml_path.exists():
        yaml_path.unlink()          # never leave an earlier run's model beside this run's report
    if ident.accepted or args.accept:
        write_parameters(ident.fit, yaml_path)
    plot_figure11(ident, out / "figure11.png", title)
    plot_bode(ident, out / "bode.png", eq12=args.eq12)
    plot_residuals(ident, out / "residuals.png")
    (out / "identification.json").write_text(json.dumps(identification_metrics(ident, args.eq12), indent=2) + "\n")
    return ident


def _roots(values: np.ndarray, re_std: np.ndarray, im_std: np.ndarray) -> str:
    if values.size == 0:
        return "none"
    parts = []
    for v, sr, si in zip(values, re_std, im_std, strict=True):
        if abs(v.imag) > 0:
            parts.append(f"({v.real:.6g} +- {sr:.2g}) + ({v.imag:.6g} +- {si:.2g})j")
        else:
            parts.append(f"{v.real:.6g} +- {sr:.2g}")
    return ", ".join(parts)


def describe(ident: ValveIdentification) -> str:
    fit = ident.fit
    num = " ".join(f"{v:.6g} +- {s:.2g}" for v, s in zip(fit.numerator_bar_per_v, fit.numerator_std, strict=True))
    den = " ".join(f"{v:.6g} +- {s:.2g}" for v, s in zip(fit.denominator, fit.denominator_std, strict=True))
    d = fit.delay
    delay = (f"{d.samples} samples ({d.seconds * 1e3:.3g} ms) beyond the hold, given" if d.given else
             f"{d.samples} samples ({d.seconds * 1e3:.3g} ms) beyond the hold; 95 % confidence set "
             f"{list(d.confidence_set)}; likelihood ratio vs the best "
             + ", ".join(f"d={k}: {v:.3g}" for k, v in d.statistic.items()))
    r = ident.residuals
    lines = [f"numerator (bar/V): {num}", f"denominator: {den}",
             f"zeros (rad/s): {_roots(*fit.zeros_with_std())}", f"poles (rad/s): {_roots(*fit.poles_with_std())}",
             f"DC gain: {fit.dc_gain_bar_per_v:.6g} +- {fit.dc_gain_std:.2g} bar/V", f"delay: {delay}",
             f"fit: {fit.fit_percent:.3f} % on the estimation data ({ident.estimation.t.size} samples), "
             f"{ident.validation_fit:.3f} % on {ident.validation_source}",
             f"residuals on the validation data: autocorrelation max {np.max(np.abs(r.autocorrelation[1:])):.3g} "
             f"(bound {r.auto_bound:.3g}, {r.auto_outside} of {r.lags[-1]} lags outside), cross-correlation with "
             f"the input max {np.max(np.abs(r.cross_correlation)):.3g} (bound {r.cross_bound:.3g}, "
             f"{r.cross_outside} of {r.cross_lags.size} lags outside)",
             f"excited band: {ident.band_hz[0]:.3g}-{ident.band_hz[1]:.3g} Hz; fit time {fit.fit_time_s:.2f} s "
             f"({fit.evaluations} model evaluations, start: {fit.start})"]
    if ident.orders:
        lines.append("order selection (own delay each):  poles zeros delay  fit est %  fit val %        AIC  "
                     "max rel. std")
        for o in ident.orders:
            lines.append(f"{'':34s}{o.n_poles:5d} {o.n_zeros:5d} {o.delay:5d} {o.fit_estimation:10.3f} "
                         f"{o.fit_validation:10.3f} {o.aic:10.1f}  {o.max_relative_std:.2g}")
    return "\n".join(lines)


def verdict(ident: ValveIdentification, accept: bool, out: Path) -> int:
    """Print the acceptance; the exit status (0, or ``NOT_ACCEPTED``)."""
    if ident.accepted:
        print(f"model accepted: wrote {out / 'identified_valve.yaml'}")
        return 0
    print("WARNING: model NOT accepted:\n" + "\n".join(f"  - {r}" for r in ident.reasons), file=sys.stderr)
    if accept:
        print(f"--accept given: wrote {out / 'identified_valve.yaml'} anyway", file=sys.stderr)
        return 0
    print("no identified_valve.yaml written (pass --accept to write it anyway)", file=sys.stderr)
    return NOT_ACCEPTED


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path, help="bag directory")
    parser.add_argument("--out", type=Path, help="output directory (default: the bag's parent)")
    add_channel_arguments(parser)
    args = parser.parse_args(argv)
    out = args.out or args.bag.resolve().parent
    try:
        ident = identify_bag(args.bag, out, args)
    except (BagError, IdentificationError) as err:
        print(f"identify_valve: {err}", file=sys.stderr)
        return 1
    print(describe(ident))
    print(f"wrote {out / 'figure11.png'}, bode.png, residuals.png, identification.json")
    return verdict(ident, args.accept, out)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
