"""Stage 2 of commissioning: identify each valve, one at a time, while the robust default holds the shaft.

One graph (the hardware path, ``commission_stages.stage_graph``): the robust default armed on the rig's valve
model, then for valve k = 1..4 in turn the valve driver's identification signal on that valve alone (a
PRBS of ``VALVE_AMPLITUDE`` V at ``VALVE_BIT_RATE``, ``VALVE_WINDOW`` s; ``hb_valve_driver.command_excitation``).
Each window's voltage and pressure of valve k, as deviations from the safe point on the target's sample grid
(``valve_record``, ``ValveData.about``), give the valve as the documented set describes it: its DC gain and
each pole as factors on the rig's valve model (``hb_sysid.valve_factors.fit_factors``: output error, the delay
searched, the first 70 % fitting and the last 30 % validating). The
voltage is the one the valve held at each sample (``/rig/held_voltage``, which the hardware plant publishes
for this stage), not the command: on a host that is late now and then, a command acts one sample later at
some samples than at others, and a fit on the commands finds a valve that is not there (docs/commissioning.md).
The factors are what the valve driver's ``valve_gain_scale`` / ``valve_pole_scale`` take. A valve passes when
its model validates (at least identify_valve's 70 % on the last 30 %) and its factors are inside the set
(``hb_model.uncertainty.BOUNDS``).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml
from hb_bag.bag import HELD, PRESSURE, Series, read_series, unique_by_stamp
from hb_core.param_files import node_parameters
from hb_core.rig_parameters import safe_voltage, valve_from_parameters
from hb_model.uncertainty import BOUNDS
from hb_model.units import PA_PER_BAR
from hb_sysid.valve_fit import IdentificationError
from hb_sysid.valve_factors import FactorFit, fit_factors
from hb_sysid.valve_report import DEFAULT_VALIDATION_FRACTION, ValveData, split
from hb_sysid.valve_structure import response
from hb_sysid.valve_validation import Thresholds
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS

from hb_experiments.commission_figures import plot_valve, plot_valve_residuals
from hb_experiments.commission_stages import fresh_folder, stage_graph
from hb_experiments.commissioning import Figure, StageOutcome, Verdict
from hb_experiments.target_grid import AMBIGUOUS, target_grid
from hb_experiments.run_result import RunFailed

__all__ = ["VALVE_AMPLITUDE", "VALVE_BIT_RATE", "VALVE_WINDOW", "valve_record", "valve_stage",
           "valves_yaml"]

VALVE_AMPLITUDE = 0.3
"""V of the PRBS on the valve under test (about 1.7 bar at Eq. 12's gain: far above the 0.02 bar noise)"""
VALVE_BIT_RATE = 200.0
"""bits/s: the excited band reaches the fast pole (about 150 Hz)"""
VALVE_WINDOW = 12.0
"""s of excitation per valve (the slow pole, about 0.2 Hz, needs several of its time constants)"""
LEAD = 0.3
"""s between asking for a window and its start (the parameter reaches the driver first)"""
GAP = 0.5
"""s after a window before the next one: the valve's fast response has settled"""
MASK_AFTER = 5
"""samples after an ambiguous one whose pressures count in no loss: the fast pole (about 1 ms) has forgotten
a one-sample error of the input by then"""
DELAYS = (0, 1, 2)
"""samples beyond the hold searched for each valve's delay (the held voltage carries the loop's own)"""
MAX_LEFT_OUT = 0.8
"""largest share of a window's pressures that may count in no loss (``valve_record``); what is left still
holds thousands of samples of a 12 s window"""


def valves_yaml(factors: Sequence[FactorFit]) -> dict[str, Any]:
    """The valve driver's section of commissioned.yaml: its model of each valve."""
    return {"valve_driver": {"ros__parameters": {
        "valve_gain_scale": [round(f.gain, 6) for f in factors],
        "valve_pole_scale": [round(p, 6) for f in factors for p in f.poles]}}}


def valve_record(series: Mapping[str, Series], k: int, begin: float, end: float,
                 period: float) -> tuple[ValveData, int]:
    """Valve ``k``'s (1..4) record of the samples stamped in [begin, end) s on the target's sample grid, and how
    many pressures count in no loss: those a late host superseded (interpolated), and the MASK_AFTER after a
    held voltage that may be a sample off (its command sent within AMBIGUOUS of the sample's arrival) or that
    the target did not apply (the sample's flag: a stale command, its watchdog). The
    voltage is the held one (``/rig/held_voltage``), which the hardware plant publishes for every sample,
    superseded ones included; each sample is placed by the target's sample counter.

    Raises:
        IdentificationError: no held voltages in the window, or a long run of NaN (``target_grid``).
    """
    grid = target_grid(series[HELD], begin, end)
    pressure = unique_by_stamp(series[PRESSURE])
    y, measured = grid.place(pressure.stamp, pressure.values[:, k - 1] / PA_PER_BAR)
    # a held voltage that may be a sample off, or one the target did not apply (its own safe ones there)
    for at in np.flatnonzero(((grid.margin >= 0.0) & (grid.margin < AMBIGUOUS)) | ~grid.host_held):
        measured[at + 1:at + 1 + MASK_AFTER] = False
    data = ValveData(begin + np.arange(grid.n) * period, grid.held[:, k - 1], y[:, 0], measured)
    return data, int(grid.n - np.count_nonzero(measured))


def _judge(k: int, fit: FactorFit | None, validation_fit: float, error: str, filled: float) -> dict[str, Figure]:
    name = f"valve_{k}"
    gaps = {f"{name}.samples_left_out": Figure(filled, "", None, f"<= {MAX_LEFT_OUT:g}", filled <= MAX_LEFT_OUT)}
    if fit is None:
        return {**gaps, f"{name}.model": Figure(0.0, "", None, f"a model ({error})", False)}
    lo, hi = BOUNDS.valve_gain_scale
    plo, phi = BOUNDS.valve_pole_scale
    figures = {f"{name}.validation_fit": Figure(validation_fit, "%", None, f">= {Thresholds.min_fit:g} %",
                                                validation_fit >= Thresholds.min_fit),
               f"{name}.gain_factor": Figure(fit.gain, "", fit.std[0], f"in [{lo:g}, {hi:g}]",
                                             lo <= fit.gain <= hi)}
    for i, (p, s) in enumerate(zip(fit.poles, fit.std[1:], strict=True)):
        figures[f"{name}.pole_{i + 1}_factor"] = Figure(p, "", s, f"in [{plo:g}, {phi:g}]", plo <= p <= phi)
    figures[f"{name}.delay"] = Figure(float(fit.delay), "samples beyond the hold")
    figures[f"{name}.residual_std"] = Figure(fit.residual_std_bar * PA_PER_BAR, "Pa")
    return {**gaps, **figures}


def valve_stage(folder: Path, files: Sequence[Path], *, window: float = VALVE_WINDOW,
                amplitude: float = VALVE_AMPLITUDE, target_parameters: Mapping[str, object] | None = None,
                timeout: float = 180.0) -> StageOutcome:
    """Stage 2 (module docstring). Writes ``2_valves/valves.yaml`` (the driver's per-valve models, only when
    every valve passed), ``valve_<k>_bode.png``, ``valve_<k>_residuals.png`` and ``valves.json``; figures per
    valve ("valve_<k>.<figure>"), and each valve's gain beside the median of the four
    ("valve_<k>.gain_vs_others")."""
    out = fresh_folder(folder / "2_valves")
    total = 4 * (LEAD + window + GAP) + 2.0
    target = {**(target_parameters or {}), "load_profile": "none", "duration": total + 30.0}
    windows: list[tuple[float, float]] = []
    try:
        with stage_graph(out, files, target, timeout, "valves", held_voltage=True) as graph:
            graph.start()
            for k in range(4):
                start = time.time() + LEAD      # the sample stamps are the host's wall time on the rig
                volts = [0.0] * 4
                volts[k] = amplitude
                graph.set_parameters("/valve_driver", {
                    "excitation_voltage_x": volts, "excitation_voltage_y": [0.0] * 4,
                    "excitation_bit_rate": VALVE_BIT_RATE, "excitation_start": start,
                    "excitation_duration": window}, f"exciting valve {k + 1}")
                windows.append((start, start + window))
                over = start + window + GAP
                graph.spin_until(lambda over=over: time.time() > over, f"valve {k + 1}'s window")
            graph.set_parameters("/valve_driver", {"excitation_duration": 0.0}, "ending the excitation")
    except RunFailed as err:
        return StageOutcome("valves", Verdict.FAILED, f"the valve runs did not complete: {err}", files=["2_valves"])
    series = read_series(out / "bag")
    p = node_parameters(files, "valve_driver", VALVE_DRIVER_PARAMETERS)
    model, v_safe, bias_bar = valve_from_parameters(p), safe_voltage(p), p["bias_pressure"] / PA_PER_BAR
    figures: dict[str, Figure] = {}
    factors: list[FactorFit | None] = []
    report: dict[str, Any] = {}
    kept = ["2_valves/bag"]
    period = p["control_period"]
    for k, (begin, end) in enumerate(windows, start=1):
        f, error, filled, validation = None, "", 0.0, 0.0
        try:
            data, missing = valve_record(series, k, begin, end, period)
            data = data.about(v_safe, bias_bar)
            filled = missing / data.t.size
            est, val, _ = split(data, DEFAULT_VALIDATION_FRACTION)
            f = fit_factors(est.u, est.y, period, model, measured=est.measured, delays=DELAYS)
            checked = response(np.array(f.model.numerator_bar_per_v), np.array(f.model.denominator), val.u,
                               val.y, period, f.delay, val.measured)
            validation = checked.fit_percent
            plot_valve(out / f"valve_{k}_bode.png", k, f, model, data)
            plot_valve_residuals(out / f"valve_{k}_residuals.png", k, checked, period)
            kept += [f"2_valves/valve_{k}_bode.png", f"2_valves/valve_{k}_residuals.png"]
        except IdentificationError as err:
            error = str(err)
        figures.update(_judge(k, f, validation, error, filled))
        factors.append(f)
        report[f"valve_{k}"] = {"window_s": [begin, end], "error": error, "validation_fit_percent": validation,
                                "factors": None if f is None else {"values": f.factors, "std": f.std,
                                                                   "delay": f.delay, "losses": f.losses}}
    gains = [f.gain for f in factors if f is not None]
    for k, f in enumerate(factors, start=1):
        if f is not None:
            figures[f"valve_{k}.gain_vs_others"] = Figure(f.gain / float(np.median(gains)), "")
    (out / "valves.json").write_text(json.dumps(report, indent=1, default=float))
    kept.append("2_valves/valves.json")
    outcome = StageOutcome.judged("valves", figures, kept)
    if outcome.passed:
        (out / "valves.yaml").write_text(
            "# the valve driver's model of each valve, identified by commissioning stage 2\n"
            + yaml.safe_dump(valves_yaml([f for f in factors if f is not None]), sort_keys=False))
        outcome.files.append("2_valves/valves.yaml")
    return outcome
