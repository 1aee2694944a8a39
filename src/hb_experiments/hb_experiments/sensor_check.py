"""Commissioning stage 1: the sensors of a lifted shaft at safe voltages, against documented limits (no ROS import).

Input: what the plant published while configured and not armed (the valves at their safe voltages, the
shaft lifted at the bias pressure), plus the loop's health as the hardware plant reports it. Output: a
``StageOutcome`` with each figure and whether it met its limit (docs/commissioning.md, stage 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hb_experiments.commissioning import Figure, StageOutcome

__all__ = ["LoopFigures", "SensorLimits", "SensorRecord", "check_sensors"]

UM, BAR = 1e-6, 1e5


@dataclass(frozen=True)
class SensorLimits:
    """What a lifted shaft's sensors must show before anything is armed (SI units)."""

    displacement_offset: float = 10e-6
    """m: |mean displacement| per axis; the controller holds the shaft at the sensors' zero, so a larger
    offset puts the operating point off the centre the model was linearised at"""
    displacement_noise: float = 1e-6
    """m: standard deviation per axis after the slow drift (a quadratic over the record) is taken out"""
    pressure_offset: float = 0.05
    """fraction of the bias pressure: |mean recess pressure - bias| per recess at the safe voltages"""
    pressure_noise: float = 0.1 * BAR
    """Pa: standard deviation per recess"""
    load_offset: float = 10.0
    """N: |mean load cell reading| per axis with no load applied"""
    min_duration: float = 1.0
    """s of record needed"""
    min_samples: int = 500
    """samples needed for the statistics (a loaded host may publish fewer than one a period: the control
    path goes first, ``hardware_plant`` supersedes DDS publishes it has no time for)"""


@dataclass(frozen=True)
class LoopFigures:
    """The hardware plant's loop-health figures (its /diagnostics): delay p99 in samples, the share of samples
    beyond the design's tolerated delay, why arming would be refused ("-": it would not be), and the median
    delay (the loop's typical one)."""

    delay_p99: float
    excess_share: float
    arming_refusal: str
    delay_p50: float = 1.0


@dataclass(frozen=True)
class SensorRecord:
    """Samples of the configured, unarmed rig: stamps (s, n), displacements (m, n x 2), recess pressures
    (Pa, n x 4), load cell (N, n x 2 in x, y), the bias pressure (Pa), the control period (s), and the
    loop's health as the hardware plant judges it."""

    time: NDArray[np.float64]
    displacement: NDArray[np.float64]
    pressure: NDArray[np.float64]
    load: NDArray[np.float64]
    bias_pressure: float
    period: float
    loop: LoopFigures


def _detrended_std(t: NDArray[np.float64], y: NDArray[np.float64]) -> float:
    """Standard deviation of ``y`` about a quadratic in ``t`` (an unstable film drifts the unarmed shaft)."""
    tc = t - t.mean()
    fit = np.polynomial.polynomial.polyfit(tc, y, 2)
    return float(np.std(y - np.polynomial.polynomial.polyval(tc, fit), ddof=3))


def _limited(value: float, unit: str, limit: float, words: str, uncertainty: float | None = None) -> Figure:
    met = bool(np.isfinite(value) and value <= limit)
    return Figure(value, unit, uncertainty, f"{words} <= {limit:.4g} {unit}", met)


def check_sensors(record: SensorRecord, limits: SensorLimits = SensorLimits()) -> StageOutcome:
    """Stage 1's figures, each against ``limits``; failed naming every figure that missed its limit."""
    t = np.asarray(record.time, float)
    n = len(t)
    duration = float(t[-1] - t[0]) if n > 1 else 0.0
    figures = {"record_duration": Figure(duration, "s", None, f">= {limits.min_duration:g} s",
                                         duration >= limits.min_duration)}
    if n < 10:
        return StageOutcome.judged("sensors", figures)
    figures["samples"] = Figure(float(n), "", None, f">= {limits.min_samples}", n >= limits.min_samples)
    for i, axis in enumerate("xy"):
        d = record.displacement[:, i]
        noise = _detrended_std(t, d)
        figures[f"displacement_offset_{axis}"] = _limited(abs(float(d.mean())), "m", limits.displacement_offset,
                                                          "|mean|", noise / np.sqrt(n))
        figures[f"displacement_noise_{axis}"] = _limited(noise, "m", limits.displacement_noise, "std")
        w = record.load[:, i]
        figures[f"load_offset_{axis}"] = _limited(abs(float(w.mean())), "N", limits.load_offset, "|mean|",
                                                  float(np.std(w)) / np.sqrt(n))
    for j in range(record.pressure.shape[1]):
        p = record.pressure[:, j]
        off = abs(float(p.mean()) - record.bias_pressure)
        figures[f"pressure_offset_{j + 1}"] = _limited(off, "Pa", limits.pressure_offset * record.bias_pressure,
                                                       "|mean - bias|", float(np.std(p)) / np.sqrt(n))
        figures[f"pressure_noise_{j + 1}"] = _limited(float(np.std(p, ddof=1)), "Pa", limits.pressure_noise, "std")
    loop = record.loop
    figures["loop_delay_p99"] = Figure(loop.delay_p99, "samples")
    figures["loop_delay_p50"] = Figure(loop.delay_p50, "samples")
    allowed = loop.arming_refusal == "-"
    figures["loop_in_time"] = Figure(loop.excess_share, "share beyond the tolerated delay", None,
                                     "the loop-health gate allows arming" + ("" if allowed else
                                                                              f" (it says: {loop.arming_refusal})"),
                                     allowed)
    return StageOutcome.judged("sensors", figures)
