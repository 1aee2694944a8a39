"""Commissioning's pieces that need no graph: the records on the target's grid, the command's arguments."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hb_bag.bag import HELD, LOAD, PRESSURE, STATE, Series
from hb_core.param_spec import defaults
from hb_core.param_files import node_parameters
from hb_experiments.commission import main, shipped_files
from hb_experiments.commission_loop import film_record, film_signal
from hb_experiments.commission_redesign import FILM_FIT_FILE, identified_plant
from hb_experiments.commission_stages import longest_stall, stalled_step_failed
from hb_experiments.commissioning import CommissioningRecord, Figure, StageOutcome, Verdict
from hb_experiments.commission_valves import MASK_AFTER, valve_record, valves_yaml
from hb_experiments.target_grid import AMBIGUOUS, NOT_HELD_RUN
from hb_sysid.valve_factors import FactorFit
from hb_model.valve import ValveModel
from hb_plant.config import PLANT_PARAMETERS
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS

T = 1e-3


def _series(n: int = 40, superseded: tuple[int, ...] = (10, 11), ambiguous: tuple[int, ...] = (20,)):
    """n samples from counter 1000: held voltage 3 + k/100 on valve 1 for every sample; the host published the
    pressure of every sample but the superseded ones, whose held voltages carry the next published stamp."""
    counters = np.arange(1000, 1000 + n)
    published = [k for k in range(n) if k not in superseded]
    stamp_of = {}
    for k in range(n):
        nxt = next(j for j in published if j >= k)            # superseded: published with the next sample
        stamp_of[k] = 5.0 + nxt * T + 2e-4 * np.sin(nxt)      # the host's jittery stamps
    margin = np.array([AMBIGUOUS / 4 if k in ambiguous else 5e-4 for k in range(n)])
    held = np.column_stack([3.0 + np.arange(n) / 100.0, np.zeros((n, 3)), counters, margin])
    stamps = np.array([stamp_of[k] for k in range(n)])
    pressure = np.column_stack([1.5e6 + 1e3 * np.arange(n), np.zeros((n, 3))])[published]
    return {HELD: Series(stamps, held), PRESSURE: Series(np.array([stamp_of[k] for k in published]), pressure)}, n


def test_the_valve_record_places_every_sample_by_the_target_s_counter():
    series, n = _series()
    data, left_out = valve_record(series, 1, 4.0, 6.0, T)
    assert data.t.size == n
    assert np.allclose(data.u, 3.0 + np.arange(n) / 100.0)           # every held voltage, superseded ones too
    assert np.allclose(data.y, 15.0 + 0.01 * np.arange(n))           # bar; the two missing ones interpolated
    assert not data.measured[10] and not data.measured[11]
    assert not data.measured[21:21 + MASK_AFTER].any() and data.measured[21 + MASK_AFTER]
    assert data.measured[20]                                          # the sample itself was measured
    assert left_out == 2 + MASK_AFTER


def test_the_film_record_has_every_target_sample_and_marks_the_superseded_ones():
    series, n = _series()
    published = series[PRESSURE].stamp
    k = np.arange(n)[[i not in (10, 11) for i in range(n)]]
    series[STATE] = Series(published, np.column_stack([1e-6 * k, np.zeros(k.size), -1e-6 * k, np.zeros(k.size)]))
    series[LOAD] = Series(published, np.column_stack([np.full(k.size, 100.0), np.zeros(k.size)]))
    p = defaults(VALVE_DRIVER_PARAMETERS, **film_signal(0.6, 5.0, 1.0))
    data, certain = film_record(series, 4.0, 6.0, p)
    assert data.t.size == n and np.allclose(np.diff(data.t), p["control_period"])
    assert np.allclose(data.voltage[:, 0], 3.0 + np.arange(n) / 100.0)           # held at every sample
    assert np.allclose(data.state[:, 0], 1e-6 * np.arange(n))                    # the two missing interpolated
    assert not data.measured[10] and not data.measured[11] and data.measured.sum() == n - 2
    assert not data.intervals()[9] and not data.intervals()[11] and data.intervals()[12]
    assert np.allclose(data.load[:, 0], 100.0) and data.excitation.shape == (n, 4)
    assert not certain[20] and certain.sum() == n - 1                # the ambiguous margin is not certain


def test_a_sample_the_target_did_not_apply_is_left_out_and_a_trip_in_the_window_is_named():
    series, n = _series(200)
    series[HELD].values[30, :4] = np.nan        # flag bit 1 clear there: the target's own safe voltages
    data, left_out = valve_record(series, 1, 4.0, 6.0, T)
    assert data.t.size == n and np.isclose(data.u[30], data.u[29])      # a placeholder, left out below
    assert data.measured[30] and not data.measured[31:31 + MASK_AFTER].any() and data.measured[31 + MASK_AFTER]
    assert left_out == 2 + 2 * MASK_AFTER
    film, _certain = film_record({**series, STATE: Series(series[PRESSURE].stamp, np.zeros((n - 2, 4))),
                                  LOAD: Series(series[PRESSURE].stamp, np.zeros((n - 2, 2)))}, 4.0, 6.0,
                                 defaults(VALVE_DRIVER_PARAMETERS, **film_signal(0.6, 5.0, 1.0)))
    assert not film.measured[30] and film.measured[29] and film.measured[31]
    series[HELD].values[40:40 + NOT_HELD_RUN + 1, :4] = np.nan          # longer than the host's command_timeout
    with pytest.raises(ValueError, match=f"for {NOT_HELD_RUN + 1} samples in the window \\(a trip\\?\\)"):
        valve_record(series, 1, 4.0, 6.0, T)


def test_the_valve_driver_section_holds_the_factors_valve_by_valve():
    fits = [FactorFit((g, 1.1, 0.9), (0.01, 0.01, 0.01), 0, ValveModel(), 95.0, 0.02, {0: 1.0})
            for g in (0.8, 0.9, 1.1, 1.2)]
    section = valves_yaml(fits)["valve_driver"]["ros__parameters"]
    assert section["valve_gain_scale"] == [0.8, 0.9, 1.1, 1.2]
    assert section["valve_pole_scale"] == [1.1, 0.9] * 4


def test_a_missing_parameter_file_is_refused_with_status_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--folder", str(tmp_path / "run"), "--ros-args", "--params-file", str(tmp_path / "none.yaml")])
    assert exit_.value.code == 2 and "none.yaml: no such file" in capsys.readouterr().err


def test_an_untrusted_film_s_fit_is_no_input_to_the_redesign(tmp_path):
    """Regression (CI): stage 5 built the identified plant from stage 4's covariance before asking whether the
    film was trusted, and one record's ill-conditioned covariance stopped the run. Untrusted, the film is the
    rig's nominal one with no covariance, whatever ``film_fit.json`` holds."""
    (tmp_path / "4_film").mkdir()
    broken = -np.eye(8) * 1e12
    (tmp_path / FILM_FIT_FILE).write_text(json.dumps({"theta": [1.0] * 8, "covariance": broken.tolist()}))
    valves = {f"valve_{k}.gain_factor": Figure(1.0 + k / 100, "", 0.01) for k in range(1, 5)}
    valves |= {f"valve_{k}.pole_{i}_factor": Figure(1.0, "", 0.01) for k in range(1, 5) for i in (1, 2)}
    record = CommissioningRecord(tmp_path, [
        StageOutcome("sensors", Verdict.PASSED, figures={"loop_delay_p50": Figure(1.2, "samples")}),
        StageOutcome("valves", Verdict.PASSED, figures=valves)])
    files = shipped_files()
    plant = identified_plant(tmp_path, files, record, film_trusted=False)
    nominal = node_parameters(files, "sim_plant", PLANT_PARAMETERS)
    assert np.allclose(plant.theta, [*nominal["film_stiffness"], *nominal["film_damping"]])
    assert np.all(plant.covariance == 0.0) and plant.delay == 1
    assert np.allclose(plant.valve_gain_scale, [1.01, 1.02, 1.03, 1.04])
    with pytest.raises(ValueError, match="covariance"):             # trusted, the same file is refused by name
        identified_plant(tmp_path, files, record)


def test_the_longest_host_stall_counts_the_samples_skipped_in_a_row_from_the_stamp_on():
    stamps = np.arange(0.0, 1.0, T)
    kept = np.ones(stamps.size, bool)
    kept[100:104] = False        # 4 skipped before the load
    kept[500:512] = False        # 12 after it
    kept[700:703] = False
    state = Series(stamps[kept], np.zeros((kept.sum(), 4)))
    assert longest_stall(state, 0.3) == 12.0
    assert longest_stall(state, 0.6) == 3.0
    assert longest_stall(state, 0.0) == 12.0
    assert longest_stall(Series(stamps, np.zeros((stamps.size, 4))), 0.0) == 0.0


def test_a_failed_step_runs_again_only_when_the_host_stalled_beyond_the_tolerated_delay():
    failed = {"back_within_band_after_load_off": Figure(0.3, "s", None, "<= 0.1 s", False),
              "peak_eccentricity": Figure(3e-6, "m")}
    passed = {**failed, "back_within_band_after_load_off": Figure(0.05, "s", None, "<= 0.1 s", True)}
    assert stalled_step_failed(failed, 12.0, 2)
    assert not stalled_step_failed(failed, 2.0, 2)       # late within what the design holds: the design's own
    assert not stalled_step_failed(passed, 12.0, 2)      # it held despite the stall: no reason to repeat it
