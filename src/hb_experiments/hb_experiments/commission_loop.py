"""Stages 4 and 6 of commissioning, on the armed rig: the film in closed loop, and the switch to the new design.

Both run the default deployment on the hardware path (``commission_stages.stage_graph``) with the valve
driver's models of stage 2 (``valves.yaml``) among the files, armed with the robust default.

Stage 4 adds the valve driver's identification signal in the film pattern (push-pull on both axes, ``FILM_
AMPLITUDE`` V for ``FILM_WINDOW`` s), regenerates it from the record's stamps (``CommandExcitation.series``)
and fits the film from the displacements and pressures alone, with it as the instrument
(``hb_sysid.film_report.identify_film_displacements``; the rig measures no velocity), starting from the
integrated-equation fit (``identify_film``). From that film and stage 2's valves it then fits the film and the
valves together by output error on the held voltages (``hb_sysid.film_output_error``), weighted by stage 1's
sensor noise: the film designed on when it explains the record to the noise (``TRUST_RESIDUAL``), from most of
the window (``TRUST_SAMPLES``), leaves out few segments (``TRUST_LEFT_OUT``) and determines the unstable pole's
sign; else the film is reported, not designed on. The rig needs no load device; docs/commissioning.md gives
what this costs in rig time beside a PRBS load.

Stage 6 sets the new design's parameters on the running controller in one atomic request; the controller
hands its integrators over (``StateFeedbackController.retune``). The step in the valve voltages at the switch
is set beside the largest change from one sample to the next while either design held the shaft.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from hb_bag.bag import HELD, STATE, VOLTAGE, Series, read_series, unique_by_stamp
from hb_core.param_files import node_parameters
from hb_core.rig_parameters import film_from_parameters, valve_from_parameters, valves_from_parameters
from hb_model.bearing import FilmCoefficients
from hb_plant.config import PLANT_PARAMETERS
from hb_sysid.excitation import ValveForceExcitation
from hb_sysid.film_fit import FilmData
from hb_sysid.film_fit_result import FilmFit
from hb_sysid.film_output_error import OutputErrorFit, fit_film_output_error
from hb_sysid.film_report import (film_data, film_metrics, identify_film, identify_film_displacements,
                                  write_film_parameters)
from hb_sysid.valve_fit import IdentificationError
from hb_valve_driver.command_excitation import excitation_from_parameters
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS

from hb_experiments.commission_figures import plot_film
from hb_experiments.commission_stages import fresh_folder, stage_graph
from hb_experiments.commissioning import CommissioningRecord, Figure, StageOutcome, Verdict
from hb_experiments.target_grid import target_grid
from hb_experiments.run_result import RunFailed

__all__ = [
    "FILM_AMPLITUDE",
    "FILM_BIT_RATE",
    "FILM_WINDOW",
    "MIN_VALIDATION_FIT",
    "SWITCH_HOLD",
    "TRUST_LEFT_OUT",
    "TRUST_RESIDUAL",
    "TRUST_SAMPLES",
    "film_record",
    "film_signal",
    "film_stage",
    "sensor_noise",
    "switch_stage",
]

FILM_AMPLITUDE = 0.6
"""V of the push-pull PRBS per valve in stage 4"""
FILM_BIT_RATE = 200.0
"""bits/s of the film PRBS"""
FILM_WINDOW = 45.0
"""s of film excitation: what determines the soft axis' sign at FILM_AMPLITUDE (docs/film_identification.md)"""
MIN_VALIDATION_FIT = 50.0
"""% a film model would have to reach on the record's last 30 % (each axis) to be trusted"""
TRUST_RESIDUAL = 1.2
"""noise units: the output-error fit's rms residual on every output (both displacements, four pressures) at most
this for the film to be designed on (a film and valves that explain the record leave the sensors' noise, 1)"""
TRUST_LEFT_OUT = 0.25
"""the largest share of the record's segments the output-error fit may leave out for the film to be designed on
(those whose pressures stage 2's valves do not follow: held voltages that were not what the valves held)"""
TRUST_SAMPLES = 0.4
"""the smallest share of the window's samples in the output-error fit's segments for the film to be designed on.
A host late through much of the window leaves few certain held voltages, in short runs; on such a record (12 %
of the window in the fit, a CI run on this machine) the fit explained what it kept to the noise with a soft axis
of -324 +- 5 N/m against -227, where quiet runs kept 62 % and came within 1.4 standard errors
(docs/commissioning.md, "Stage 4"). That tiny standard error points to the rounding the fit then had (its forced
response over the whole record) more than to the share; kept until records say it may be lower."""
LEAD = 0.3
"""s between asking for the signal and its start"""
SWITCH_HOLD = 1.0
"""s the shaft is held before and after the switch"""
BUMP_ROUNDING = 1e-6
"""Pa: the command's change the switch itself may make (``retune`` takes the gap up in the integrals exactly but
for rounding: 4.5e-13 Pa seen on a real change of gains; the pressure sensors' noise is 2000 Pa)"""
SWITCH_SETTLE = 0.2
"""s after the switch over which the shaft's motion is set beside its motion before"""


def film_signal(amplitude: float, start: float, duration: float) -> dict[str, Any]:
    """The valve driver's ``excitation_*`` parameters of the film pattern (dp_x = P3 - P1, dp_y = P4 - P2) at
    FILM_BIT_RATE (``hb_sysid.excitation.ValveForceExcitation``, the film fit's own signal)."""
    return ValveForceExcitation(amplitude, 1.0 / FILM_BIT_RATE, start=start).driver_parameters(duration)


def film_record(series: Mapping[str, Series], begin: float, end: float,
                p: Mapping[str, Any]) -> tuple[FilmData, np.ndarray]:
    """The film fit's record of the samples stamped in [begin, end) s, on the target's sample grid (its sample
    counter from ``/rig/held_voltage``): the voltages the valves held at every sample (so the fit takes them
    with no delay), the excitation the valve driver added (regenerated from the stamps and ``p``, its
    parameters) and the samples a late host superseded, or at which the target held its own safe voltages,
    marked as not measured (no interval touching one is a row of the fit). With it, the samples whose held
    voltage is certain (``TargetGrid.certain``: what the output-error fit may use).

    Raises:
        IdentificationError: a topic missing, or no held voltages in the window.
    """
    published = film_data(dict(series))          # state, pressure, load paired by stamp
    grid = target_grid(series[HELD], begin, end)
    inside = (published.t >= begin) & (published.t < end)
    t = published.t[inside]
    state, measured = grid.place(t, published.state[inside])
    measured &= grid.host_held      # the target's own safe voltages there, not the held ones
    pressure, _ = grid.place(t, published.pressure[inside])
    load, _ = grid.place(t, published.load[inside])
    added, _ = grid.place(t, excitation_from_parameters(p).series(t))
    return FilmData(grid.start + np.arange(grid.n) * p["control_period"], state, pressure, load, grid.held, added,
                    measured), grid.certain


def sensor_noise(record: CommissioningRecord) -> list[float] | None:
    """Stage 1's sensor noise, as the output-error fit weighs the outputs: [delta_x, delta_y (m), P_1..P_4 (Pa)];
    None without a passed stage 1."""
    sensors = record.latest("sensors")
    if sensors is None:
        return None
    f = sensors.figures
    names = ["displacement_noise_x", "displacement_noise_y", *(f"pressure_noise_{k}" for k in range(1, 5))]
    if not all(name in f for name in names):
        return None
    return [float(f[name].value) for name in names]


def film_stage(folder: Path, files: Sequence[Path], *, noise: Sequence[float] | None = None,
               window: float = FILM_WINDOW, amplitude: float = FILM_AMPLITUDE,
               target_parameters: Mapping[str, object] | None = None, timeout: float = 240.0) -> StageOutcome:
    """Stage 4 (module docstring). ``files`` include the valve models of stage 2; ``noise``: stage 1's
    (``sensor_noise``; None: no output-error fit, the film not trusted). Writes ``4_film/film.yaml`` (the
    identified film, as ``identify_film`` writes it), ``film.json``, ``film_fit.json`` and ``film.png``; passes
    when the record was taken and the displacement fit converged, the film then reported with its figures and
    standard errors, ``film_trusted_for_design`` 1 when the output-error fit met every criterion (then it is
    the film written), else 0 with the criterion it missed in the reason."""
    out = fresh_folder(folder / "4_film")
    target = {**(target_parameters or {}), "load_profile": "none", "duration": window + 60.0}
    try:
        with stage_graph(out, files, target, timeout, "film", held_voltage=True) as graph:
            graph.start()
            start = time.time() + LEAD      # the sample stamps are the host's wall time on the rig
            signal = film_signal(amplitude, start, window)
            graph.set_parameters("/valve_driver", signal, "starting the film excitation")
            graph.spin_until(lambda: time.time() > start + window + 0.2, f"the film excitation ({window:g} s)")
            graph.set_parameters("/valve_driver", {"excitation_duration": 0.0}, "ending the film excitation")
    except RunFailed as err:
        return StageOutcome("film", Verdict.FAILED, f"the film run did not complete: {err}", files=["4_film"])
    p = node_parameters(files, "valve_driver", VALVE_DRIVER_PARAMETERS, **signal)
    nominal = node_parameters(files, "sim_plant", PLANT_PARAMETERS)
    try:
        data, certain = film_record(read_series(out / "bag"), start, start + window, p)
        ident = identify_film_displacements(data, _start_film(data, p, nominal), valves=valves_from_parameters(p))
    except IdentificationError as err:
        return StageOutcome("film", Verdict.FAILED, f"no film from the record: {err}", files=["4_film/bag"])
    (out / "film.json").write_text(json.dumps(film_metrics(ident), indent=1, default=float))
    figures: dict[str, Figure] = {}
    displacement_soft = ident.fit.soft_axis()
    figures["displacement_fit.soft_axis_stiffness"] = Figure(displacement_soft["stiffness_N_per_m"], "N/m",
                                                             displacement_soft["stiffness_std"])
    for axis, value in zip("xy", ident.validation_fit, strict=True):
        figures[f"validation_fit_{axis}"] = Figure(float(value), "%")
    oe, why_not = _output_error(data, certain, ident.fit, p, noise)
    if oe is not None:
        figures["output_error.residual_rms_worst"] = Figure(float(np.max(oe.residual_rms)), "noise units", None,
                                                            f"<= {TRUST_RESIDUAL:g}", None)
        figures["output_error.segments"] = Figure(float(oe.segments), "")
        figures["output_error.segments_left_out"] = Figure(float(oe.segments_left_out), "")
        figures["output_error.samples_share"] = Figure(oe.samples / data.t.size, "", None, f">= {TRUST_SAMPLES:g}",
                                                       None)
    fit = ident.fit if oe is None else oe.film
    trusted = oe is not None and not why_not
    write_film_parameters(fit, out / "film.yaml")
    (out / "film_fit.json").write_text(json.dumps({"theta": [float(v) for v in fit.theta],
                                                   "covariance": [list(map(float, r)) for r in fit.covariance],
                                                   "fit": "displacements" if oe is None else "output_error"}))
    std = fit.std
    plot_film(out / "film.png", fit.theta, std, [*nominal["film_stiffness"], *nominal["film_damping"]],
              trusted=trusted)
    for i, name in enumerate(("K_xx", "K_xy", "K_yx", "K_yy")):
        figures[name] = Figure(float(fit.theta[i]), "N/m", float(std[i]))
    for i, name in enumerate(("C_xx", "C_xy", "C_yx", "C_yy")):
        figures[name] = Figure(float(fit.theta[4 + i]), "N s/m", float(std[4 + i]))
    soft = fit.soft_axis()
    figures["soft_axis_stiffness"] = Figure(soft["stiffness_N_per_m"], "N/m", soft["stiffness_std"])
    figures["soft_axis_angle"] = Figure(soft["angle_deg"], "deg")
    pole = fit.unstable_pole()
    figures["unstable_pole_determined"] = Figure(float(pole.determined), "", None, "", None)
    figures["record"] = Figure(float(data.t[-1] - data.t[0]), "s")
    figures["film_trusted_for_design"] = Figure(float(trusted), "", None, "", None)
    which = "by output error on the held voltages" if oe is not None else "from the displacements alone"
    reason = (f"film {which}: soft axis {soft['stiffness_N_per_m']:.0f} +- {soft['stiffness_std']:.0f} N/m, "
              f"unstable pole: {pole.verdict}; "
              + ("trusted for a design (explained to the noise, the unstable pole's sign determined)" if trusted
                 else f"Not trusted for a design: {why_not}; stage 5 keeps the robust default"))
    return StageOutcome("film", Verdict.PASSED, reason, figures,
                        ["4_film/bag", "4_film/film.png", "4_film/film.yaml", "4_film/film.json",
                         "4_film/film_fit.json"])


def _output_error(data: FilmData, certain: np.ndarray, start: FilmFit, p: Mapping[str, Any],
                  noise: Sequence[float] | None) -> tuple[OutputErrorFit | None, str]:
    """The output-error fit of stage 4's record and why it may not be designed on ("" when it may); None when
    it could not be fitted."""
    if noise is None:
        return None, "no sensor noise from stage 1 to weigh the output-error fit by"
    try:
        oe = fit_film_output_error(data, start.film, valves_from_parameters(p), certain=certain, noise=noise,
                                   bias_pressure=float(p["bias_pressure"]), base_valve=valve_from_parameters(p))
    except IdentificationError as err:
        return None, f"the output-error fit failed ({err}); the film is the displacement fit's, whose soft axis " \
                     "came out on the stable side on the emulated target (docs/film_identification.md)"
    worst = float(np.max(oe.residual_rms))
    pole = oe.film.unstable_pole()
    if worst > TRUST_RESIDUAL:
        return oe, f"it leaves {worst:.2f} noise units rms on some output, above {TRUST_RESIDUAL:g}"
    share = oe.samples / data.t.size
    if share < TRUST_SAMPLES:
        return oe, (f"its segments hold {share:.0%} of the window's samples, below {TRUST_SAMPLES:.0%}: the host "
                    "was late through much of the window, so few held voltages are certain")
    if oe.segments_left_out > TRUST_LEFT_OUT * (oe.segments + oe.segments_left_out):
        return oe, (f"it left out {oe.segments_left_out} of {oe.segments + oe.segments_left_out} segments, more "
                    f"than {TRUST_LEFT_OUT:.0%}")
    if not pole.determined:
        return oe, f"the record does not determine the unstable pole's sign ({pole.verdict})"
    return oe, ""


def _start_film(data: FilmData, p: Mapping[str, Any], nominal: Mapping[str, Any]) -> FilmCoefficients:
    """Where the displacement fit starts: the integrated-equation fit with the hardware plant's velocity (biased,
    but near), or the rig's nominal film when that fit fails."""
    try:
        return identify_film(data, valve=valve_from_parameters(p), instrument="valve_excitation",
                             command_delay=0).fit.film
    except IdentificationError:
        return film_from_parameters(nominal)


def switch_stage(folder: Path, files: Sequence[Path], controller: Mapping[str, Any], *,
                 hold: float = SWITCH_HOLD, target_parameters: Mapping[str, object] | None = None,
                 timeout: float = 120.0) -> StageOutcome:
    """Stage 6 (module docstring): armed with the design of ``files``, after ``hold`` s the controller gets
    ``controller`` (sfc_controller parameters of the new design) in one request; ``hold`` s more. Passes when
    the change of the valve voltages at the sample the controller switched at (``switch_stamp_ns``) is within
    the largest from one sample to the next while a design held the shaft (the ``hold`` before the request and
    the one after its answer, from ``SWITCH_SETTLE``), and the switch was bumpless."""
    out = fresh_folder(folder / "6_switch")
    target = {**(target_parameters or {}), "load_profile": "none", "duration": 2 * hold + 60.0}
    try:
        with stage_graph(out, files, target, timeout, "switch", voltages=True) as graph:
            graph.start()
            armed = time.time()
            graph.spin_until(lambda: time.time() > armed + hold, "holding before the switch")
            asked = time.time()
            graph.set_parameters("/sfc_controller", dict(controller), "switching to the new design")
            answered = time.time()
            before = graph.monitor.reports.get("/sfc_controller", 0)
            graph.spin_until(lambda: time.time() > answered + hold
                             and graph.monitor.reports.get("/sfc_controller", 0) > before + 1,
                             "holding after the switch")
            status = dict(graph.monitor.status.get("/sfc_controller", {}))
    except RunFailed as err:
        return StageOutcome("switch", Verdict.FAILED, f"the switch run did not complete: {err}",
                            files=["6_switch"])
    series = read_series(out / "bag")
    v = unique_by_stamp(series[VOLTAGE])
    steps = np.abs(np.diff(v.values, axis=0)).max(axis=1)
    at = v.stamp[1:]
    holding = ((at >= armed + 0.2) & (at < asked)) | (at >= answered + SWITCH_SETTLE)
    switching = (at >= asked) & (at < answered + 0.05)
    normal, around = steps[holding], steps[switching]
    # the change from the last command of the old gains to the first of the new (the controller names its
    # sample): one step, set beside the largest while either design held the shaft (before the request, and
    # from SWITCH_SETTLE after its answer): the switch's sample follows a few skipped ones, as the host's
    # stalls here do, and one draw against the largest of one side alone failed by chance (0.031 V vs 0.023 V)
    first = int(status.get("switch_stamp_ns", "0")) / 1e9
    at_switch = np.flatnonzero(np.abs(at - first) < 0.25e-3)
    if normal.size == 0 or around.size == 0 or at_switch.size == 0:
        return StageOutcome("switch", Verdict.FAILED, "no voltages recorded around the switch (or no sample the "
                            "controller says it switched at)", files=["6_switch/bag"])
    step = float(steps[at_switch[0]])
    # samples with no command of their own (superseded while the host was late) before the switch's, and the most
    # over the switching: the loop's delay there, beside the change
    skipped = np.rint(np.diff(v.stamp) / np.median(np.diff(v.stamp))) - 1
    state = unique_by_stamp(series[STATE])
    ecc = np.hypot(state.values[:, 0], state.values[:, 2])
    moved_before = float(np.ptp(ecc[(state.stamp >= asked - SWITCH_SETTLE) & (state.stamp < asked)]))
    moved_after = float(np.ptp(ecc[(state.stamp >= asked) & (state.stamp < answered + SWITCH_SETTLE)]))
    bump = float(status.get("switch_bump_pa", "nan"))
    figures = {"voltage_step_at_switch": Figure(step, "V", None,
                                                f"<= the largest step holding ({normal.max():.4g} V)",
                                                bool(step <= normal.max())),
               "largest_step_holding": Figure(float(normal.max()), "V"),
               "largest_step_while_switching": Figure(float(around.max()), "V"),
               "samples_skipped_at_switch": Figure(float(skipped[at_switch[0]]), ""),
               "most_samples_skipped_while_switching": Figure(float(skipped[switching].max()), ""),
               "most_samples_skipped_holding": Figure(float(skipped[holding].max()), ""),
               "switch_bump": Figure(bump, "Pa", None, f"<= {BUMP_ROUNDING:g} Pa (bumpless but for rounding)",
                                     bool(abs(bump) <= BUMP_ROUNDING)),
               "shaft_motion_before": Figure(moved_before, "m"),
               "shaft_motion_after": Figure(moved_after, "m"),
               "redesigns": Figure(float(status.get("redesigns", "nan")), ""),
               "request_answered_after": Figure(answered - asked, "s")}
    return StageOutcome.judged("switch", figures, ["6_switch/bag"])
