"""Commissioning's stages on the hardware path: the emulated I/O target free-running at 1 kHz, the hardware
plant composed at real-time priority (the default deployment), each stage judged from its own bag."""

from __future__ import annotations

import pytest
from hb_experiments.commission_stages import acceptance_stage, arm_stage, sensor_stage
from hb_experiments.commissioning import CommissioningRecord, PlantTripped, Verdict, run_stage
from hb_experiments.run_result import ArmingRefused
from hb_plant.loop_health import LATE
from host_late import skip_if_host_late

from test_hardware_plant import hardware_files

pytestmark = pytest.mark.graph     # starts node processes over DDS

NOISE = {"noise_displacement_std": 5e-8, "noise_pressure_std": 2000.0}
"""the emulated sensors' noise, the rig's order. The arming and step tests run without it, as the default
deployment's test does: with it, a host stall of a few samples (the target holding a command that carries the
noise) kicks the shaft by microns on this shared 2-core machine (docs/commissioning.md)."""


def _unless_host_late(outcome, watch, failing=()):
    """``outcome``, unless the figures failing in it are not ``failing`` because the host was late for the loop:
    the test is then skipped (``host_late.skip_if_host_late``)."""
    if [k for k, v in outcome.figures.items() if v.passed is False] != list(failing) or (
            not failing and not outcome.passed):
        skip_if_host_late(" ".join([outcome.reason, *map(repr, outcome.figures.values())]), watch)
    return outcome


def test_a_sound_rig_passes_with_its_figures_and_keeps_the_bag(tmp_path, host_watch):
    files, _, _ = hardware_files(tmp_path)
    outcome = _unless_host_late(sensor_stage(tmp_path, files, target_parameters=NOISE), host_watch)
    assert outcome.passed, outcome.reason
    f = outcome.figures
    assert f["displacement_noise_x"].value == pytest.approx(5e-8, rel=0.3)
    assert f["pressure_noise_2"].value == pytest.approx(2000.0, rel=0.3)
    assert f["record_duration"].value >= 1.5 and f["loop_in_time"].passed
    assert (tmp_path / outcome.files[0] / "metadata.yaml").exists()


def test_a_displacement_offset_the_host_does_not_know_fails_the_stage_naming_it(tmp_path, host_watch):
    """The target's sensor sits 30 um off where the host's calibration says (a wrong displacement_offset)."""
    files, _, _ = hardware_files(tmp_path)
    outcome = _unless_host_late(
        sensor_stage(tmp_path, files, target_parameters={**NOISE, "displacement_offset": [30e-6, 0.0]}), host_watch,
        ["displacement_offset_x"])
    assert outcome.verdict == Verdict.FAILED
    assert [k for k, v in outcome.figures.items() if v.passed is False] == ["displacement_offset_x"], outcome.reason
    assert outcome.figures["displacement_offset_x"].value == pytest.approx(30e-6, rel=0.05)


def _as_commissioning_runs_it(tmp_path, key, stage, watch):
    """``stage()``'s outcome as commissioning runs it (``run_stage``): a trip or an arming the loop-health gate
    refused, on a host late for a while, runs it again; the tests below are of the stage, not of this host (one
    late every time skips them: ``_unless_host_late``)."""
    outcome, interrupted = run_stage(key, lambda record: stage(), CommissioningRecord(tmp_path), lambda: None,
                                     print)
    assert not interrupted
    return _unless_host_late(outcome, watch)


def test_the_robust_default_arms_and_holds_the_shaft(tmp_path, host_watch):
    files, _, _ = hardware_files(tmp_path)
    outcome = _as_commissioning_runs_it(tmp_path, "arm_default", lambda: arm_stage(tmp_path, files), host_watch)
    assert outcome.passed, outcome.reason
    assert outcome.figures["held_eccentricity"].value < 1e-6 and outcome.figures["trips"].value == 0


def test_an_arming_the_loop_health_gate_refuses_is_a_trip_the_run_retries_with_the_gates_figures(tmp_path):
    """A design claiming to tolerate no delay (``tolerated_delay: 0``) is one the rig's loop, one sample at best,
    never meets: the gate refuses it as it refuses a late host, after ARM_PATIENCE, and the stage raises
    PlantTripped (which ``run_stages`` runs again, up to TRIP_RETRIES), not a failed verdict of the rig."""
    files, _, _ = hardware_files(tmp_path)
    late = tmp_path / "late.yaml"
    late.write_text("sfc_controller:\n  ros__parameters:\n    tolerated_delay: 0\n")
    with pytest.raises(PlantTripped) as refused:
        arm_stage(tmp_path, [*files, late])
    assert str(refused.value).startswith(f"arming refused: {LATE} (tolerated delay 0 samples): delay p50 ")
    assert isinstance(refused.value.__cause__, ArmingRefused)


def test_acceptance_measures_the_papers_step_for_each_design(tmp_path, host_watch):
    """The default and a second design (the LQR with another integral weight) each run the paper's step in a
    graph of their own; the figures say how each did."""
    files, _, _ = hardware_files(tmp_path)
    other = tmp_path / "pole_placement.yaml"
    other.write_text("sfc_controller:\n  ros__parameters:\n    lqr_integral_weight: 1.0e13\n")
    outcome = _as_commissioning_runs_it(
        tmp_path, "acceptance", lambda: acceptance_stage(tmp_path, files, {"default": [], "other": [other]}),
        host_watch)
    f = outcome.figures
    assert f["default.back_within_band_after_load_on"].passed, outcome.reason
    assert f["default.back_within_band_after_load_off"].passed, outcome.reason
    assert 1e-8 < f["default.peak_eccentricity"].value < 5e-6
    assert f["other.peak_eccentricity"].value != f["default.peak_eccentricity"].value    # its own run
    assert outcome.files == ["7_acceptance_step.png", "7_acceptance_default/bag", "7_acceptance_other/bag"]
    assert (tmp_path / "7_acceptance_step.png").stat().st_size > 0
