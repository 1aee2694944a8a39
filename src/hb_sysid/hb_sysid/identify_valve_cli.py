"""``ros2 run hb_sysid identify_valve <bag>``: fit the valve model G(s) to a recorded experiment.

Reads the input (voltage) and output (pressure) channel from the bag, fits a
continuous-time output-error model (default 2 poles, 1 zero, as Eq. 12), prints the
coefficients with standard errors and the fit (MATLAB ``compare``: 100 (1 - NRMSE)),
and writes into ``--out`` (default: beside the bag): ``identified_valve.yaml`` (the
rig's parameter format: give it after rig.yaml to sim_plant and valve_driver),
``figure11.png``, ``bode.png`` (H1 estimate against the model) and ``identification.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hb_bag.bag import PRESSURE, VOLTAGE, BagError, read_series
from hb_sysid.valve_fit import IdentificationError, ValveFit
from hb_sysid.valve_report import (ValveData, identification_metrics, identify, plot_bode, plot_figure11,
                                         valve_data, write_parameters)


def add_channel_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--input-topic", default=VOLTAGE, help=f"input topic (default {VOLTAGE})")
    parser.add_argument("--input-channel", type=int, default=3, help="input channel, 1..4 (default 3)")
    parser.add_argument("--output-topic", default=PRESSURE, help=f"output topic (default {PRESSURE})")
    parser.add_argument("--output-channel", type=int, default=3, help="output channel, 1..4 (default 3, as the paper)")
    parser.add_argument("--poles", type=int, default=2, help="number of poles (default 2)")
    parser.add_argument("--zeros", type=int, default=1, help="number of zeros (default 1)")


def identify_bag(bag: Path, out: Path, args: argparse.Namespace, title: str = "") -> tuple[ValveData, ValveFit]:
    """Fit, then write the YAML, the two plots and the metrics into ``out``.

    Raises:
        BagError, IdentificationError: the bag or its data cannot be used; the message says why.
    """
    data = valve_data(read_series(bag), input_topic=args.input_topic, input_channel=args.input_channel,
                      output_topic=args.output_topic, output_channel=args.output_channel)
    fit = identify(data, args.poles, args.zeros)
    out.mkdir(parents=True, exist_ok=True)
    write_parameters(fit, out / "identified_valve.yaml")
    plot_figure11(data, fit, out / "figure11.png", title)
    plot_bode(data, fit, out / "bode.png")
    (out / "identification.json").write_text(json.dumps(identification_metrics(data, fit), indent=2) + "\n")
    return data, fit


def describe(fit: ValveFit) -> str:
    num = " ".join(f"{v:.6g} +- {s:.2g}" for v, s in zip(fit.numerator_bar_per_v, fit.numerator_std, strict=True))
    den = " ".join(f"{v:.6g} +- {s:.2g}" for v, s in zip(fit.denominator, fit.denominator_std, strict=True))
    poles = ", ".join(f"{p:.6g}" for p in fit.poles)
    return (f"numerator (bar/V): {num}\ndenominator: {den}\npoles (rad/s): {poles}\n"
            f"fit {fit.fit_percent:.3f} % ({fit.samples} samples, {fit.fit_time_s:.2f} s, "
            f"{fit.evaluations} model evaluations)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path, help="bag directory")
    parser.add_argument("--out", type=Path, help="output directory (default: the bag's parent)")
    add_channel_arguments(parser)
    args = parser.parse_args(argv)
    out = args.out or args.bag.resolve().parent
    try:
        _, fit = identify_bag(args.bag, out, args)
    except (BagError, IdentificationError) as err:
        print(f"identify_valve: {err}", file=sys.stderr)
        return 1
    print(describe(fit))
    print(f"wrote {out / 'identified_valve.yaml'}, figure11.png, bode.png, identification.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
