"""Valve identification from a bag: the data, the fit, Figure 11 and the Bode plot (no ROS import)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from hb_model.units import PA_PER_BAR
from hb_model.valve import PAPER_DENOMINATOR, PAPER_NUMERATOR_BAR_PER_V, ValveModel
from numpy.typing import NDArray

from hb_bag.bag import PRESSURE, VOLTAGE, Series, unique_by_stamp
from hb_sysid.valve_fit import (IdentificationError, ValveFit, fit_output_error, h1_estimate,
                                           model_response, simulate)


@dataclass(frozen=True)
class ValveData:
    """Paired samples of one valve channel: t (s), u (V), y (bar)."""

    t: NDArray[np.float64]
    u: NDArray[np.float64]
    y: NDArray[np.float64]

    @property
    def period(self) -> float:
        return float(np.median(np.diff(self.t)))


def valve_data(series: dict[str, Series], *, input_topic: str = VOLTAGE, input_channel: int = 3,
               output_topic: str = PRESSURE, output_channel: int = 3) -> ValveData:
    """Input and output samples with equal stamps; channels count from 1 (paper: valve/sensor 3).

    Raises:
        IdentificationError: a topic is missing, a channel does not exist, or the stamps do not pair.
    """
    for topic in (input_topic, output_topic):
        if topic not in series:
            raise IdentificationError(f"the bag has no topic {topic} (it has {sorted(series)})")
    u_s, y_s = unique_by_stamp(series[input_topic]), unique_by_stamp(series[output_topic])
    for topic, s, ch in ((input_topic, u_s, input_channel), (output_topic, y_s, output_channel)):
        if not 1 <= ch <= s.values.shape[1]:
            raise IdentificationError(f"{topic} has channels 1..{s.values.shape[1]}, not {ch}")
    stamps, iu, iy = np.intersect1d(u_s.stamp, y_s.stamp, return_indices=True)
    if stamps.size < 2:
        raise IdentificationError(f"{input_topic} and {output_topic} share {stamps.size} stamps: nothing to pair")
    y = y_s.values[iy, output_channel - 1]
    if output_topic == PRESSURE or "pressure" in output_topic:
        y = y / PA_PER_BAR
    return ValveData(stamps, u_s.values[iu, input_channel - 1], y)


def identify(data: ValveData, n_poles: int = 2, n_zeros: int = 1) -> ValveFit:
    return fit_output_error(data.u, data.y, data.period, n_poles=n_poles, n_zeros=n_zeros)


def relative_errors(fit: ValveFit, reference: ValveModel = ValveModel()) -> dict[str, list[float]] | None:
    """Coefficient-wise (fit - reference) / reference, when the orders agree."""
    ref_num, ref_den = np.asarray(reference.numerator_bar_per_v), np.asarray(reference.denominator)
    if len(fit.numerator_bar_per_v) != ref_num.size or len(fit.denominator) != ref_den.size:
        return None
    return {"valve_numerator": list(map(float, (np.asarray(fit.numerator_bar_per_v) - ref_num) / ref_num)),
            "valve_denominator": list(map(float, (np.asarray(fit.denominator[1:]) - ref_den[1:]) / ref_den[1:]))}


def identification_metrics(data: ValveData, fit: ValveFit) -> dict[str, Any]:
    m: dict[str, Any] = {"fit": fit.as_dict(), "eq12_reference": {"valve_numerator": list(PAPER_NUMERATOR_BAR_PER_V),
                                                                  "valve_denominator": list(PAPER_DENOMINATOR)}}
    rel = relative_errors(fit)
    if rel is not None:
        m["relative_error_vs_eq12"] = rel
        m["max_abs_relative_error_vs_eq12"] = float(max(abs(v) for vs in rel.values() for v in vs))
    m["input_v"] = {"min": float(data.u.min()), "max": float(data.u.max())}
    m["output_bar"] = {"min": float(data.y.min()), "max": float(data.y.max())}
    m["duration_s"] = float(data.t[-1] - data.t[0])
    return m


def write_parameters(fit: ValveFit, path: Path) -> None:
    """The rig's parameter YAML (give it after rig.yaml to the plant and the valve driver)."""
    fit.valve_model()   # refuses a fit the nodes would refuse
    path.write_text("# identified valve model G(s) (bar/V), hb_sysid identify_valve\n"
                    + yaml.safe_dump(fit.parameters_yaml(), sort_keys=False))


def plot_figure11(data: ValveData, fit: ValveFit, path: Path, title: str = "") -> None:
    """The paper's Figure 11: input voltage, measured and simulated output pressure."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    y_model = simulate(np.asarray(fit.numerator_bar_per_v), np.asarray(fit.denominator), data.u, data.period,
                       data.y[0])
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax[0].plot(data.t, data.u, "g-", label="u: valve voltage")
    ax[0].set_ylabel("voltage (V)")
    ax[0].legend()
    ax[0].set_title("Figure 11: identification" + (f" - {title}" if title else ""))
    ax[1].plot(data.t, data.y, "b-", label="y: measured pressure")
    ax[1].plot(data.t, y_model, "r--", label=f"model, fit {fit.fit_percent:.2f} %")
    ax[1].set_ylabel("pressure (bar)")
    ax[1].set_xlabel("time (s)")
    ax[1].legend()
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_bode(data: ValveData, fit: ValveFit, path: Path, min_coherence: float = 0.8) -> None:
    """H1 estimate of the data (where coherent) against the fitted model and Eq. 12."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    h1 = h1_estimate(data.u - data.u.mean(), data.y - data.y.mean(), data.period)
    good = h1.coherence >= min_coherence
    f = np.logspace(np.log10(max(h1.frequency_hz[0], 1e-3)), np.log10(0.5 / data.period), 400)
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for h, style, label in ((model_response(fit, f, data.period), "r-", "fitted model, ZOH-sampled"),
                            (model_response(ValveModel(), f, data.period), "k:", "Eq. 12, ZOH-sampled"),
                            (model_response(fit, f), "m--", "fitted model, continuous")):
        ax[0].semilogx(f, 20 * np.log10(np.abs(h)), style, label=label)
        ax[1].semilogx(f, np.degrees(np.angle(h)), style, label=label)
    ax[0].semilogx(h1.frequency_hz[good], 20 * np.log10(np.abs(h1.response[good])), "b.", ms=3,
                   label=f"H1 from data (coherence >= {min_coherence:g})")
    ax[1].semilogx(h1.frequency_hz[good], np.degrees(np.angle(h1.response[good])), "b.", ms=3)
    ax[0].set_ylabel("|G| (dB, bar/V)")
    ax[1].set_ylabel("phase (deg)")
    ax[1].set_xlabel("frequency (Hz)")
    ax[0].legend(fontsize="small")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
