"""Commissioning stage 1 on the hardware path: the emulated I/O target free-running, the hardware plant
configured and never armed, the sensors judged from the stage's own bag."""

from __future__ import annotations

import pytest
from hb_experiments.commission_stages import sensor_stage
from hb_experiments.commissioning import Verdict

from test_hardware_plant import hardware_files

pytestmark = pytest.mark.graph     # starts node processes over DDS

NOISE = {"noise_displacement_std": 5e-8, "noise_pressure_std": 2000.0}
"""the emulated sensors' noise, the rig's order"""


def test_a_sound_rig_passes_with_its_figures_and_keeps_the_bag(tmp_path):
    files, _, _ = hardware_files(tmp_path)
    outcome = sensor_stage(tmp_path, files, target_parameters=NOISE)
    assert outcome.passed, outcome.reason
    f = outcome.figures
    assert f["displacement_noise_x"].value == pytest.approx(5e-8, rel=0.3)
    assert f["pressure_noise_2"].value == pytest.approx(2000.0, rel=0.3)
    assert f["record_duration"].value >= 1.5 and f["loop_in_time"].passed
    assert (tmp_path / outcome.files[0] / "metadata.yaml").exists()


def test_a_displacement_offset_the_host_does_not_know_fails_the_stage_naming_it(tmp_path):
    """The target's sensor sits 30 um off where the host's calibration says (a wrong displacement_offset)."""
    files, _, _ = hardware_files(tmp_path)
    outcome = sensor_stage(tmp_path, files, target_parameters={**NOISE, "displacement_offset": [30e-6, 0.0]})
    assert outcome.verdict == Verdict.FAILED
    assert [k for k, v in outcome.figures.items() if v.passed is False] == ["displacement_offset_x"], outcome.reason
    assert outcome.figures["displacement_offset_x"].value == pytest.approx(30e-6, rel=0.05)
