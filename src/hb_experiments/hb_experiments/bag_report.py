"""``ros2 run hb_experiments bag_report <bag>``: plots and metrics of any experiment bag.

The kind of experiment comes from the bag's metadata (``custom_data["hbrig.experiment"]``,
written by the experiment runners) or, for a bag recorded otherwise, from its topics:
a closed-loop bag (pressure commands present) gets the paper's Figure 7
(``figure7.png``) and step metrics, the shaft orbit (``orbit.png``) and, when the recorded
load is periodic (rotating, unbalance, milling), the displacement spectrum with the
excitation frequency marked (``spectrum.png``); an open-loop valve bag (voltages and pressures, no
commands) gets the identification: Figure 11, the Bode plot, the fitted model. Both
write ``metrics.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hb_analysis.orbit import excitation_frequency, plot_orbit, plot_spectrum
from hb_analysis.step_metrics import plot_step_run, step_metrics, write_metrics
from hb_bag.bag import COMMAND, LOAD, PRESSURE, VOLTAGE, BagError, Series, read_series, unique_by_stamp
from hb_sysid.valve_fit import IdentificationError
from hb_sysid.valve_report import (identification_metrics, identify, plot_bode, plot_figure11, plot_residuals,
                                   valve_data,
                                         write_parameters)


def experiment_of(bag: Path) -> dict[str, Any]:
    """The experiment description stored in the bag's metadata ({} if none)."""
    meta = yaml.safe_load((bag / "metadata.yaml").read_text()) if (bag / "metadata.yaml").is_file() else None
    custom = ((meta or {}).get("rosbag2_bagfile_information", {}).get("custom_data") or {})
    text = custom.get("hbrig.experiment")
    return yaml.safe_load(text) if text else {}


def kind_of(series: dict[str, Series], experiment: dict[str, Any]) -> str:
    if experiment.get("kind"):
        return str(experiment["kind"])
    if COMMAND in series:
        return "closed_loop"
    if VOLTAGE in series and PRESSURE in series:
        return "valve_identification"
    raise BagError(f"cannot tell the experiment from the topics {sorted(series)}")


def load_window(series: dict[str, Series]) -> tuple[float, float]:
    """(start, duration) of the load being on, from the recorded load (0, 0 if never on)."""
    load = unique_by_stamp(series[LOAD]) if LOAD in series else None
    if load is None or not np.any(load.values[:, 0] > 0.0):
        return 0.0, 0.0
    on = load.stamp[load.values[:, 0] > 0.0]
    return float(on[0]), float(on[-1] - on[0] + np.median(np.diff(load.stamp)))


def report(bag: Path, out: Path) -> dict[str, Any]:
    """Write the plots and ``metrics.json`` of ``bag`` into ``out``; return the metrics.

    Raises:
        BagError, IdentificationError: the bag cannot be reported on; the message says why.
    """
    series = read_series(bag)
    experiment = experiment_of(bag)
    kind = kind_of(series, experiment)
    out.mkdir(parents=True, exist_ok=True)
    if kind == "valve_identification":
        ident = identify(valve_data(series))
        plot_figure11(ident, out / "figure11.png")
        plot_bode(ident, out / "bode.png")
        plot_residuals(ident, out / "residuals.png")
        if ident.accepted:
            write_parameters(ident.fit, out / "identified_valve.yaml")
        metrics = identification_metrics(ident)
        plots = ["figure11.png", "bode.png", "residuals.png"]
    else:
        start, duration = load_window(series)
        metrics = step_metrics(series, load_start=start, load_duration=duration)
        plot_step_run(series, out / "figure7.png", title=kind)
        plot_orbit(series, out / "orbit.png", title=kind)
        plots = ["figure7.png", "orbit.png"]
        frequency = excitation_frequency(series)
        metrics["excitation_frequency_hz"] = frequency
        if frequency is not None:
            metrics.update(plot_spectrum(series, frequency, out / "spectrum.png", title=kind))
            plots.append("spectrum.png")
    metrics = {"kind": kind, "bag": str(bag), "plots": plots, "experiment": experiment, **metrics}
    write_metrics(metrics, out / "metrics.json")
    return metrics


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path)
    parser.add_argument("--out", type=Path, help="output directory (default: <bag>-report)")
    args = parser.parse_args(argv)
    out = args.out or args.bag.with_name(args.bag.name + "-report")
    try:
        metrics = report(args.bag, out)
    except (BagError, IdentificationError) as err:
        print(f"report: {err}", file=sys.stderr)
        return 1
    print(f"report: {metrics['kind']}: {', '.join(str(out / p) for p in metrics['plots'])}, {out / 'metrics.json'}")
    print(json.dumps({k: v for k, v in metrics.items() if not isinstance(v, (dict, list))}, indent=None))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
