"""Metrics and the Figure-7 plot of a step-load run, from the bag's arrays (no ROS import)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hb_bag.bag import COMMAND, LOAD, PRESSURE, STATE, VOLTAGE, Series, unique_by_stamp
from hb_model.bearing import SETTLING_BAND


def settling_time(t: NDArray[np.float64], error: NDArray[np.float64], t_event: float, t_end: float,
                  band: float) -> float | None:
    """Time after ``t_event`` from which ``error`` stays within ``band`` until ``t_end`` (s).

    Returns 0.0 if it never left the band, None if it is still outside at ``t_end``.
    """
    window = (t >= t_event) & (t < t_end)
    tw, ew = t[window], error[window]
    outside = np.flatnonzero(ew > band)
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last + 1 >= tw.size:
        return None
    return float(tw[last + 1] - t_event)


def step_metrics(series: dict[str, Series], *, load_start: float, load_duration: float,
                 band: float = SETTLING_BAND, supply_pressure: float | None = None) -> dict[str, Any]:
    """Peak displacement, settling times, peak pressures and voltages of a step-load run.

    Args:
        series: the bag's arrays (``bag.read_series``).
        load_start, load_duration: when the step was applied (s).
        band: settling band on |delta| (m).
        supply_pressure: P_s (Pa), to report whether commands stayed inside [0, P_s].
    """
    x = unique_by_stamp(series[STATE])
    t = x.stamp
    ecc = np.hypot(x.values[:, 0], x.values[:, 2])
    t_off = load_start + load_duration
    i_peak = int(np.argmax(ecc))
    m: dict[str, Any] = {
        "samples": int(t.size),
        "duration_s": float(t[-1] - t[0]) if t.size else 0.0,
        "peak_eccentricity_m": float(ecc[i_peak]),
        "peak_eccentricity_time_s": float(t[i_peak]),
        "peak_abs_delta_x_m": float(np.abs(x.values[:, 0]).max()),
        "peak_abs_delta_y_m": float(np.abs(x.values[:, 2]).max()),
        "settling_band_m": band,
        "settling_time_load_on_s": settling_time(t, ecc, load_start, t_off, band),
        "settling_time_load_off_s": settling_time(t, ecc, t_off, np.inf, band),
        "eccentricity_at_load_off_m": float(ecc[np.searchsorted(t, t_off) - 1]) if t.size else None,
        "final_eccentricity_m": float(ecc[-1]),
    }
    for key, topic, unit in (("pressure_command", COMMAND, "pa"), ("recess_pressure", PRESSURE, "pa"),
                             ("voltage", VOLTAGE, "v")):
        if topic in series:
            v = series[topic].values
            m[f"{key}_min_{unit}"] = float(v.min())
            m[f"{key}_max_{unit}"] = float(v.max())
    if supply_pressure is not None and COMMAND in series:
        v = series[COMMAND].values
        m["pressure_command_inside_limits"] = bool(v.min() >= 0.0 and v.max() <= supply_pressure)
    m["message_counts"] = {topic: int(s.stamp.size) for topic, s in series.items()}
    return m


def write_metrics(metrics: dict[str, Any], path: Path) -> None:
    path.write_text(json.dumps(metrics, indent=2) + "\n")


def plot_step_run(series: dict[str, Series], path: Path, title: str = "") -> None:
    """Figure 7 of the paper (a: load W, b: delta_x, delta_y) plus recess pressures and voltages."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    load = unique_by_stamp(series[LOAD])
    axes[0].plot(load.stamp, load.values[:, 0], "k-")
    axes[0].set_ylabel("W (N)")
    axes[0].set_title("(a) external load" + (f" - {title}" if title else ""))
    x = unique_by_stamp(series[STATE])
    axes[1].plot(x.stamp, x.values[:, 0] * 1e6, "b:", label=r"$\delta_x$")
    axes[1].plot(x.stamp, x.values[:, 2] * 1e6, "g-", label=r"$\delta_y$")
    axes[1].set_ylabel("displacement (um)")
    axes[1].set_title("(b) shaft centre")
    axes[1].legend()
    if COMMAND in series:
        p = unique_by_stamp(series[COMMAND])
        for i in range(p.values.shape[1]):
            axes[2].plot(p.stamp, p.values[:, i] / 1e5, label=f"$P_{{s{i + 1}}}$ command")
        axes[2].set_ylabel("pressure (bar)")
        axes[2].set_title("(c) recess pressure commands")
        axes[2].legend(ncol=4, fontsize="small")
    if VOLTAGE in series:
        v = unique_by_stamp(series[VOLTAGE])
        for i in range(v.values.shape[1]):
            axes[3].plot(v.stamp, v.values[:, i], label=f"valve {i + 1}")
        axes[3].set_ylabel("voltage (V)")
        axes[3].set_title("(d) valve voltages")
        axes[3].legend(ncol=4, fontsize="small")
    axes[3].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
