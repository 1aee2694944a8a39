"""Stage 2 of commissioning: identify each valve, one at a time, while the robust default holds the shaft.

One graph (the hardware path, ``commission_stages.stage_graph``): the robust default armed on the rig's valve
model, then for valve k = 1..4 in turn the valve driver's identification signal on that valve alone (a
PRBS of ``VALVE_AMPLITUDE`` V at ``VALVE_BIT_RATE``, ``VALVE_WINDOW`` s; ``hb_valve_driver.command_excitation``).
Each window's voltage and pressure of valve k go through ``identify_valve``'s pipeline
(``hb_sysid.valve_report.identify``: two poles, one zero, the delay estimated, the last 30 % validating),
as deviations from the safe point and on the sample grid (``ValveData.about``, ``on_sample_grid``). The
voltage is the one the valve held at each sample (``/rig/held_voltage``, which the hardware plant publishes
for this stage), not the command: on a host that is late now and then, a command acts one sample later at
some samples than at others, and a fit on the commands finds a valve that is not there (docs/commissioning.md).
The fit is then put as the documented set puts a valve: DC gain and each pole as factors on the rig's
valve model (``hb_model.uncertainty.BOUNDS``), which is what the valve driver's ``valve_gain_scale`` /
``valve_pole_scale`` take. A valve passes when its model is accepted and its factors are inside the set.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml
from hb_bag.bag import HELD, PRESSURE, Series, read_series, unique_by_stamp
from hb_common import topics
from hb_core.param_files import node_parameters
from hb_core.rig_parameters import safe_voltage, valve_from_parameters
from hb_model.uncertainty import BOUNDS
from hb_model.units import PA_PER_BAR
from hb_model.valve import ValveModel
from hb_sysid.valve_fit import IdentificationError
from hb_sysid.valve_report import Settings, ValveData, ValveIdentification, identify, plot_bode
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS

from hb_experiments.commission_stages import stage_graph
from hb_experiments.commissioning import Figure, StageOutcome, Verdict
from hb_experiments.run_result import RunFailed

__all__ = ["VALVE_AMPLITUDE", "VALVE_BIT_RATE", "VALVE_WINDOW", "ValveFactors", "valve_factors", "valve_record",
           "valve_stage", "valves_yaml"]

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
MAX_DELAY = 5
"""samples beyond the hold searched for each valve's delay"""
MAX_FILLED = 0.05
"""largest share of a window's samples the host may have superseded (filled in by ``on_sample_grid``)"""


@dataclass(frozen=True)
class ValveFactors:
    """One identified valve as the documented set puts it: factors on the rig's valve model, with SEs."""

    gain: float
    gain_std: float
    poles: tuple[float, ...]
    """fastest first"""
    poles_std: tuple[float, ...]
    zero: float
    """the fitted zero over the model's (the set keeps the zero; reported, not judged)"""
    delay: int
    """samples beyond the hold"""


def valve_factors(ident: ValveIdentification, model: ValveModel) -> ValveFactors:
    """The factors of ``ident``'s fit on ``model``.

    Raises:
        IdentificationError: the fit's poles are not real (no factor per pole: outside the set).
    """
    fit = ident.fit
    poles, re_std, _ = fit.poles_with_std()
    if np.any(np.abs(poles.imag) > 0.0):
        raise IdentificationError(f"poles {np.round(poles, 3).tolist()} rad/s are not real")
    order = np.argsort(poles.real)
    ref = np.sort(np.roots(model.denominator).real)
    ref_zero = np.roots(model.numerator_bar_per_v).real
    zeros = fit.zeros_with_std()[0].real
    dc_model = model.dc_gain / PA_PER_BAR
    return ValveFactors(gain=fit.dc_gain_bar_per_v / dc_model, gain_std=fit.dc_gain_std / dc_model,
                        poles=tuple(float(v) for v in poles.real[order] / ref),
                        poles_std=tuple(float(v) for v in re_std[order] / np.abs(ref)),
                        zero=float(zeros[0] / ref_zero[0]) if zeros.size and ref_zero.size else 1.0,
                        delay=fit.delay.samples)


def valves_yaml(factors: Sequence[ValveFactors]) -> dict[str, Any]:
    """The valve driver's section of commissioned.yaml: its model of each valve."""
    return {"valve_driver": {"ros__parameters": {
        "valve_gain_scale": [round(f.gain, 6) for f in factors],
        "valve_pole_scale": [round(p, 6) for f in factors for p in f.poles]}}}


def valve_record(series: Mapping[str, Series], k: int, begin: float, end: float,
                 period: float) -> tuple[ValveData, int]:
    """Valve ``k``'s (1..4) record of the samples stamped in [begin, end) s on the target's sample grid, and how
    many samples had no pressure (superseded by a late host: interpolated). The voltage is the held one
    (``/rig/held_voltage``), which the hardware plant publishes for every sample, superseded ones included;
    each sample is placed by the target's sample counter.

    Raises:
        IdentificationError: no held voltages in the window, or some NaN (the target held its safe ones).
    """
    held = series[HELD]
    counter = held.values[:, 4].astype(np.int64)
    order = np.argsort(counter, kind="stable")
    counter, values, stamps = counter[order], held.values[order, k - 1], held.stamp[order]
    keep = np.concatenate([[True], np.diff(counter) > 0])
    counter, values, stamps = counter[keep], values[keep], stamps[keep]
    inside = (stamps >= begin) & (stamps < end)
    if not inside.any():
        raise IdentificationError(f"no held voltages stamped in [{begin:.3f}, {end:.3f}) s")
    first, last = int(counter[inside][0]), int(counter[inside][-1])
    n = last - first + 1
    u = np.full(n, np.nan)
    u[counter[inside] - first] = values[inside]
    known = ~np.isnan(u)
    if not known.all():         # a sample lost on the link: the target held the command before
        u = u[np.maximum.accumulate(np.where(known, np.arange(n), 0))]
    if np.any(np.isnan(u)):
        raise IdentificationError("the valves were not all held at the host's voltages (a trip?)")
    # each published pressure belongs to the newest sample of its stamp
    pressure = unique_by_stamp(series[PRESSURE])
    newest = dict(zip(stamps, counter, strict=True))
    pairs = [(newest[t] - first, v) for t, v in zip(pressure.stamp, pressure.values[:, k - 1], strict=True)
             if t in newest and first <= newest[t] <= last]
    index = np.array([i for i, _ in pairs])
    y = np.interp(np.arange(n), index, np.array([v for _, v in pairs]) / PA_PER_BAR)
    measured = np.zeros(n, dtype=bool)
    measured[index] = True
    return ValveData(begin + np.arange(n) * period, u, y, measured), n - index.size


def _judge(k: int, ident: ValveIdentification | None, factors: ValveFactors | None, error: str,
           filled: float) -> dict[str, Figure]:
    name = f"valve_{k}"
    gaps = {f"{name}.samples_filled": Figure(filled, "", None, f"<= {MAX_FILLED:g}", filled <= MAX_FILLED)}
    if ident is None or factors is None:
        return {**gaps, f"{name}.model": Figure(0.0, "", None, f"accepted ({error})", False)}
    lo, hi = BOUNDS.valve_gain_scale
    plo, phi = BOUNDS.valve_pole_scale
    figures = {f"{name}.accepted": Figure(float(ident.accepted), "", None,
                                          "accepted by identify_valve" + (f" ({'; '.join(ident.reasons)})"
                                                                          if ident.reasons else ""),
                                          ident.accepted),
               f"{name}.gain_factor": Figure(factors.gain, "", factors.gain_std, f"in [{lo:g}, {hi:g}]",
                                             lo <= factors.gain <= hi)}
    for i, (p, s) in enumerate(zip(factors.poles, factors.poles_std, strict=True)):
        figures[f"{name}.pole_{i + 1}_factor"] = Figure(p, "", s, f"in [{plo:g}, {phi:g}]", plo <= p <= phi)
    figures[f"{name}.zero_factor"] = Figure(factors.zero, "")
    figures[f"{name}.delay"] = Figure(float(factors.delay), "samples")
    figures[f"{name}.validation_fit"] = Figure(ident.validation_fit, "%")
    return {**gaps, **figures}


def valve_stage(folder: Path, files: Sequence[Path], *, window: float = VALVE_WINDOW,
                amplitude: float = VALVE_AMPLITUDE, target_parameters: Mapping[str, object] | None = None,
                timeout: float = 180.0) -> StageOutcome:
    """Stage 2 (module docstring). Writes ``2_valves/valves.yaml`` (the driver's per-valve models, only when
    every valve passed), ``valve_<k>_bode.png`` and ``valves.json``; figures per valve ("valve_<k>.<figure>"),
    and each valve's gain beside the median of the four ("valve_<k>.gain_vs_others")."""
    out = folder / "2_valves"
    total = 4 * (LEAD + window + GAP) + 2.0
    target = {**(target_parameters or {}), "load_profile": "none", "duration": total + 30.0}
    windows: list[tuple[float, float]] = []
    out.mkdir(parents=True, exist_ok=True)
    held = out / "held_voltage.yaml"
    held.write_text(yaml.safe_dump({"hardware_plant": {"ros__parameters": {"publish_held_voltage": True}}}))
    try:
        with stage_graph(out, [*files, held], target, timeout, "valves",
                         record_topics=(*topics.RIG_TOPICS, topics.HELD_VOLTAGE, topics.DIAGNOSTICS)) as graph:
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
    factors: list[ValveFactors | None] = []
    report: dict[str, Any] = {}
    kept = ["2_valves/bag"]
    for k, (begin, end) in enumerate(windows, start=1):
        ident, f, error, filled = None, None, "", 0.0
        try:
            data, missing = valve_record(series, k, begin, end, p["control_period"])
            data = data.about(v_safe, bias_bar)
            filled = missing / data.t.size
            ident = identify(data, Settings(max_delay=MAX_DELAY, reference=model))
            f = valve_factors(ident, model)
            plot_bode(ident, out / f"valve_{k}_bode.png")
            kept.append(f"2_valves/valve_{k}_bode.png")
        except IdentificationError as err:
            error = str(err)
        figures.update(_judge(k, ident, f, error, filled))
        factors.append(f)
        report[f"valve_{k}"] = {"window_s": [begin, end], "error": error,
                                "fit": None if ident is None else ident.fit.as_dict(),
                                "factors": None if f is None else f.__dict__}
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
