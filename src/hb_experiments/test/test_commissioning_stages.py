"""Commissioning's stage runner and its first stage's criteria (pure: no node process)."""

from __future__ import annotations

import json
from html.parser import HTMLParser

import numpy as np
import pytest
from hb_model.bearing import load_xy
from hb_plant.simulator import BearingSimulator, SensorNoise

from hb_experiments.graph_hardware import plant_fault
from hb_experiments.commissioning import (RECORD_FILE, STAGES, TRIP_RETRIES, CommissioningRecord, Figure,
                                          PlantTripped, StageOutcome, Verdict, run_stages)
from hb_experiments.commissioning_report import REPORT_FILE, write_report
from hb_experiments.sensor_check import LoopFigures, SensorRecord, check_sensors

T, P0 = 1e-3, 1.5e6


class Rig:
    """Stands in for the rig's stage implementations: records the calls, and which stage fails or is interrupted."""

    def __init__(self, fail: str = "", interrupt: str = "", raise_in: str = "", trips: dict[str, int] | None = None
                 ) -> None:
        self.calls: list[str] = []
        self.safe = 0
        self.fail, self.interrupt, self.raise_in = fail, interrupt, raise_in
        self.trips = dict(trips or {})
        """stage -> how many of its attempts trip the plant"""

    def runs(self):
        def run(key):
            def stage(record):
                self.calls.append(key)
                if key == self.interrupt:
                    raise KeyboardInterrupt
                if key == self.raise_in:
                    raise RuntimeError("valve 3 did not answer")
                if self.trips.get(key, 0) > 0:
                    self.trips[key] -= 1
                    raise PlantTripped("loop late: 26 of the last 50 samples had a delay beyond the 2 samples")
                passed = key != self.fail
                return StageOutcome.judged(key, {"x": Figure(1.0 if passed else 3.0, "m", 0.1, "<= 2 m", passed)})
            return stage
        return {s.key: run(s.key) for s in STAGES}

    def make_safe(self) -> None:
        self.safe += 1


def test_every_stage_runs_in_order_and_the_record_says_so(tmp_path):
    rig, lines = Rig(), []
    assert run_stages(CommissioningRecord(tmp_path), rig.runs(), rig.make_safe, progress=lines.append) is None
    assert rig.calls == [s.key for s in STAGES] and rig.safe == 0
    saved = CommissioningRecord.load(tmp_path)
    assert [o.stage for o in saved.outcomes] == rig.calls and all(o.passed for o in saved.outcomes)
    assert saved.next_stage() is None
    assert "stage 1/7 sensors" in lines[0] and "rig time left about" in lines[0]


def test_a_failing_stage_stops_at_safe_voltages_and_a_new_run_resumes_there(tmp_path):
    rig = Rig(fail="film")
    stopped = run_stages(CommissioningRecord(tmp_path), rig.runs(), rig.make_safe, progress=lambda _: None)
    assert stopped is not None and stopped.stage == "film" and stopped.verdict == Verdict.FAILED
    assert "x 3 m (needs <= 2 m)" in stopped.reason
    assert rig.calls == ["sensors", "valves", "arm_default", "film"] and rig.safe == 1
    again = Rig()
    assert run_stages(CommissioningRecord.load(tmp_path), again.runs(), again.make_safe,
                      progress=lambda _: None) is None
    assert again.calls == ["film", "redesign", "switch", "acceptance"]     # the passed stages are not redone


def test_ctrl_c_in_stage_4_makes_safe_records_it_and_resumes_at_stage_4(tmp_path):
    rig = Rig(interrupt="film")
    with pytest.raises(KeyboardInterrupt):
        run_stages(CommissioningRecord(tmp_path), rig.runs(), rig.make_safe, progress=lambda _: None)
    assert rig.safe == 1
    record = CommissioningRecord.load(tmp_path)
    assert record.latest("film").verdict == Verdict.INTERRUPTED and record.next_stage().key == "film"
    again = Rig()
    run_stages(record, again.runs(), again.make_safe, progress=lambda _: None)
    assert again.calls[0] == "film"


def test_a_stage_that_raises_ends_at_safe_voltages_with_the_error_named(tmp_path):
    rig = Rig(raise_in="valves")
    stopped = run_stages(CommissioningRecord(tmp_path), rig.runs(), rig.make_safe, progress=lambda _: None)
    assert stopped.verdict == Verdict.ERROR and stopped.reason == "RuntimeError: valve 3 did not answer"
    assert rig.safe == 1 and rig.calls == ["sensors", "valves"]


def test_a_stage_whose_plant_tripped_runs_again_up_to_the_retries_and_says_so(tmp_path):
    rig, lines = Rig(trips={"valves": TRIP_RETRIES}), []
    assert run_stages(CommissioningRecord(tmp_path), rig.runs(), rig.make_safe, progress=lines.append) is None
    assert rig.calls[:TRIP_RETRIES + 2] == ["sensors", *["valves"] * (TRIP_RETRIES + 1)] and rig.safe == TRIP_RETRIES
    valves = CommissioningRecord.load(tmp_path).latest("valves")
    assert valves.passed and valves.figures["plant_trips"].value == TRIP_RETRIES
    assert valves.figures["plant_trips"].passed
    assert "passed after the plant tripped or refused to arm: loop late" in valves.reason
    assert any("the plant tripped or refused to arm (loop late" in line for line in lines)


def test_a_stage_whose_plant_trips_every_time_stops_the_run_naming_the_fault(tmp_path):
    rig = Rig(trips={"film": TRIP_RETRIES + 1})
    stopped = run_stages(CommissioningRecord(tmp_path), rig.runs(), rig.make_safe, progress=lambda _: None)
    assert stopped is not None and stopped.stage == "film" and stopped.verdict == Verdict.FAILED
    assert stopped.reason.startswith(
        f"the plant tripped or refused to arm in each of {TRIP_RETRIES + 1} attempts; the last: loop late")
    assert stopped.figures["plant_trips"].passed is False
    assert rig.calls.count("film") == TRIP_RETRIES + 1 and "redesign" not in rig.calls and rig.safe >= 2


def test_the_plants_fault_is_read_from_its_status():
    assert plant_fault({"fault": "-"}) is None and plant_fault({}) is None
    assert plant_fault({"fault": "loop late: 26 of the last 50"}) == "loop late: 26 of the last 50"


def test_a_file_that_is_not_a_record_is_refused_by_name(tmp_path):
    (tmp_path / RECORD_FILE).write_text(json.dumps({"stages": []}))
    with pytest.raises(ValueError, match=RECORD_FILE):
        CommissioningRecord.load(tmp_path)


IN_TIME = LoopFigures(delay_p99=2.0, excess_share=0.004, arming_refusal="-")
LATE = LoopFigures(delay_p99=7.0, excess_share=0.4, arming_refusal="loop late: 40 % of samples beyond 2")


def lifted(seconds: float = 2.0, offset=(0.0, 0.0), pressure_noise: float = 2000.0, bias: float = P0,
           loop: LoopFigures = IN_TIME) -> SensorRecord:
    """The simulated rig lifted at the bias pressure with its valves at the safe voltage (nothing armed)."""
    sim = BearingSimulator(T, bias, noise=SensorNoise(displacement=5e-8, pressure=pressure_noise, seed=4),
                           initial_displacement=(1e-7, -1e-7))
    rows = []
    for _ in range(round(seconds / T)):
        m = sim.measure()
        rows.append((m.time, m.state[0] + offset[0], m.state[2] + offset[1], *m.pressure, *load_xy(*m.load)))
        sim.step(np.full(4, sim.bias_voltage))
    a = np.array(rows)
    return SensorRecord(a[:, 0], a[:, 1:3], a[:, 3:7], a[:, 7:9], P0, T, loop)


def test_a_lifted_shaft_with_sound_sensors_passes():
    outcome = check_sensors(lifted())
    assert outcome.passed, outcome.reason
    assert outcome.figures["displacement_noise_x"].value == pytest.approx(5e-8, rel=0.2)
    assert outcome.figures["pressure_noise_3"].value == pytest.approx(2000.0, rel=0.2)


@pytest.mark.parametrize("record, names", [
    (lifted(offset=(30e-6, 0.0)), ["displacement_offset_x"]),
    (lifted(pressure_noise=3e4), ["pressure_noise_1", "pressure_noise_2", "pressure_noise_3", "pressure_noise_4"]),
    (lifted(bias=1.2e6), ["pressure_offset_1", "pressure_offset_2", "pressure_offset_3", "pressure_offset_4"]),
    (lifted(loop=LATE), ["loop_in_time"]),
    (lifted(seconds=0.4), ["record_duration", "samples"]),
], ids=["offset", "noisy_pressure", "pressure_off_bias", "late_loop", "short"])
def test_a_sensor_off_its_limits_fails_the_stage_naming_it(record, names):
    outcome = check_sensors(record)
    assert outcome.verdict == Verdict.FAILED
    if record.loop is LATE:
        assert "it says: loop late" in outcome.reason
    assert [k for k, f in outcome.figures.items() if f.passed is False] == names, outcome.reason
    assert all(name in outcome.reason for name in names)


class Sections(HTMLParser):
    """Each <section> of a report as its text, read back with the standard library's parser."""

    def __init__(self) -> None:
        super().__init__()
        self.sections: list[str] = []
        self.images: list[str] = []
        self._inside = False

    def handle_starttag(self, tag, attrs):
        if tag == "section":
            self._inside = True
            self.sections.append("")
        elif tag == "img":
            self.images.append(dict(attrs)["src"])

    def handle_endtag(self, tag):
        if tag == "section":
            self._inside = False

    def handle_data(self, data):
        if self._inside:
            self.sections[-1] += data + " "


def test_the_report_has_a_section_a_stage_with_its_figures_and_what_stopped_the_run(tmp_path):
    rig = Rig(fail="film")
    record = CommissioningRecord(tmp_path)
    run_stages(record, rig.runs(), rig.make_safe, progress=lambda _: None, after_stage=write_report)
    page = Sections()
    page.feed((tmp_path / REPORT_FILE).read_text())
    assert len(page.sections) == len(STAGES)
    assert "passed" in page.sections[0] and "<= 2 m" in page.sections[0]
    assert "failed" in page.sections[3] and "x 3 m (needs <= 2 m)" in page.sections[3]
    assert all("not run" in s for s in page.sections[4:])


def test_a_stages_png_files_are_shown_relative_to_the_run_folder(tmp_path):
    record = CommissioningRecord(tmp_path, [StageOutcome("valves", Verdict.PASSED, files=["valves/bode.png",
                                                                                          "valves/fit.json"])])
    page = Sections()
    page.feed(write_report(record).read_text())
    assert page.images == ["valves/bode.png"] and "valves/fit.json" in page.sections[1]
