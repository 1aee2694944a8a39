"""The plots a bearing engineer looks at first: the shaft orbit and, under a periodic load,
the displacement spectrum with the excitation frequency marked (no ROS import).

The excitation frequency is found in the recorded load itself: the spectrum of the load's
force components while the load is on (a rotating or unbalance load turns the force at
the shaft speed; a milling load pulses at the tooth-passing frequency). A load is periodic
when one frequency holds most of the force's fluctuation (``PERIODIC_SHARE``); a step is not.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hb_bag.bag import LOAD, STATE, Series, unique_by_stamp
from hb_model.bearing import SETTLING_BAND

PERIODIC_SHARE = 0.3
"""Fraction of the load force's fluctuation (power, mean removed) one spectral line (with its two
neighbours) must hold for the load to count as periodic."""
MIN_FLUCTUATION = 0.05
"""... and the fluctuation's RMS must be at least this fraction of the mean load magnitude."""
MIN_PERIODS = 4
"""... and at least this many of its periods must fit the load's time on (a ramp's or a step's
trend piles up in the lowest lines, which a periodic load never uses)."""


def amplitude_spectrum(t: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                                                  NDArray[np.float64]]:
    """(f in Hz, single-sided amplitude) of ``y`` sampled at ``t`` (uniform; mean removed, Hann window)."""
    n = y.size
    dt = float(np.median(np.diff(t)))
    window = np.hanning(n)
    spectrum = np.fft.rfft((y - y.mean()) * window)
    amplitude: NDArray[np.float64] = 2.0 * np.abs(spectrum) / window.sum()
    frequency = np.fft.rfftfreq(n, dt).astype(np.float64)
    return frequency, amplitude


def _load_on(series: dict[str, Series]) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """(t, force [Fx, Fy]) from the first to the last sample the load is on (a pulsed load's gaps
    included), or None."""
    if LOAD not in series:
        return None
    load = unique_by_stamp(series[LOAD])
    on = np.flatnonzero(load.values[:, 0] > 0.0)
    if on.size < 16:
        return None
    span = slice(int(on[0]), int(on[-1]) + 1)
    w, theta = load.values[span, 0], load.values[span, 1]
    return load.stamp[span], np.column_stack([w * np.cos(theta), w * np.sin(theta)])


def excitation_frequency(series: dict[str, Series]) -> float | None:
    """The periodic load's frequency (Hz) from the recorded load, or None for a load that is not periodic."""
    found = _load_on(series)
    if found is None:
        return None
    t, force = found
    magnitude = float(np.hypot(force[:, 0], force[:, 1]).mean())
    spectra = [amplitude_spectrum(t, force[:, axis]) for axis in range(2)]
    f = spectra[0][0]
    power = spectra[0][1] ** 2 + spectra[1][1] ** 2
    fluctuation = float(np.var(force[:, 0]) + np.var(force[:, 1]))
    if magnitude <= 0.0 or np.sqrt(fluctuation) < MIN_FLUCTUATION * magnitude or power[1:].sum() <= 0.0:
        return None
    lowest = max(1, int(np.searchsorted(f, MIN_PERIODS / float(t[-1] - t[0]))))
    k = lowest + int(np.argmax(power[lowest:]))
    share = power[max(k - 1, 1):k + 2].sum() / power[1:].sum()
    return float(f[k]) if share >= PERIODIC_SHARE else None


def plot_orbit(series: dict[str, Series], path: Path, title: str = "", band: float = SETTLING_BAND) -> None:
    """delta_y against delta_x (um) over the whole run, with the settling band circle."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = unique_by_stamp(series[STATE])
    dx, dy = x.values[:, 0] * 1e6, x.values[:, 2] * 1e6
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(dx, dy, "b-", lw=0.8, label="shaft centre")
    ax.plot(dx[-1:], dy[-1:], "bo", label="end")
    phi = np.linspace(0.0, 2.0 * np.pi, 361)
    r = band * 1e6
    ax.plot(r * np.cos(phi), r * np.sin(phi), "r--", label=f"{r:g} um band")
    lim = max(1.2 * r, 1.1 * float(np.abs(np.concatenate([dx, dy])).max()))
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel(r"$\delta_x$ (um)")
    ax.set_ylabel(r"$\delta_y$ (um)")
    ax.set_title("shaft orbit" + (f" - {title}" if title else ""))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_spectrum(series: dict[str, Series], frequency: float, path: Path, title: str = "") -> dict[str, float]:
    """Amplitude spectra of delta_x, delta_y while the load is on, the excitation frequency marked.

    Returns the displacement amplitudes (m) at the excitation line.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    found = _load_on(series)
    assert found is not None
    t_on = found[0]
    x = unique_by_stamp(series[STATE])
    window = (x.stamp >= t_on[0]) & (x.stamp <= t_on[-1])
    t = x.stamp[window]
    fig, ax = plt.subplots(figsize=(8, 4))
    at: dict[str, float] = {}
    for col, name, style in ((0, "delta_x", "b-"), (2, "delta_y", "g-")):
        f, amp = amplitude_spectrum(t, x.values[window, col])
        ax.semilogy(f[1:], amp[1:] * 1e6, style, lw=0.8, label=rf"$\{name}$")
        k = int(np.argmin(np.abs(f - frequency)))
        at[f"{name}_amplitude_at_excitation_m"] = float(amp[max(k - 1, 0):k + 2].max())
    ax.axvline(frequency, color="r", ls="--", label=f"excitation {frequency:.1f} Hz")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("amplitude (um)")
    ax.set_title("displacement spectrum while the load is on" + (f" - {title}" if title else ""))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return at
