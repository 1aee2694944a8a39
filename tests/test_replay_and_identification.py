"""Replay into the graph and valve identification, with real node processes and real bags.

- controller-in-the-loop: the recorded step-load run's plant outputs, replayed by the
  ``bag_replay`` process into a fresh controller and valve driver, give back the
  recorded pressure commands and voltages to 1e-9;
- the recorded load, exported by ``export_load``, drives the simulated plant through
  the same run;
- the open-loop identification experiment (``valve_excitation`` + plant with the rig's one
  sample of command delay, PRBS, noisy pressure sensor) estimates that delay and recovers
  Eq. 12 within 2 %, its bag carries the experiment, and the
  ``report`` and ``identify_valve`` commands work on it or refuse clearly.
"""

from __future__ import annotations

import pytest

import json
import subprocess

import numpy as np
import yaml
from hb_bag.bag import read_series
from hb_experiments.controller_replay import replay_controller
from hb_experiments.graph_run import run_graph
from hb_experiments.processes import executable
from hb_analysis.reference import run_in_process
from hb_experiments.bag_report import experiment_of, report
from hb_bringup.config_files import step_load_files
from hb_experiments.valve_experiment import run_identification
from hb_sysid.valve_report import identify, valve_data
from hb_model.valve import PAPER_DENOMINATOR, PAPER_NUMERATOR_BAR_PER_V

pytestmark = pytest.mark.graph     # starts node processes over DDS

STEPS = 1000   # tests/conftest.py's step-load run


def test_controller_in_the_loop_replay_reproduces_the_recorded_commands(step_run, tmp_path):
    comparison = replay_controller(step_run.bag, tmp_path, step_load_files())
    for topic in ("/controller/pressure_command", "/valve/voltage_command"):
        c = comparison[topic]
        assert c["common_samples"] == c["recorded_samples"] == c["replayed_samples"] == STEPS + 1, c
        assert c["max_relative_difference"] <= 1e-9, c
    assert json.loads((tmp_path / "replay_comparison.json").read_text())["steps"] == STEPS + 1
    assert experiment_of(tmp_path / "bag")["kind"] == "controller_replay"


def test_a_recorded_load_drives_the_simulated_plant_through_the_same_run(step_run, tmp_path):
    table = tmp_path / "load.csv"
    out = subprocess.run([str(executable("hb_bag", "export_load")), str(step_run.bag), str(table)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    replayed = run_in_process(step_load_files(), STEPS, load_profile="recorded", load_file=str(table))
    recorded = read_series(step_run.bag)
    state = recorded["/bearing/state"].values
    assert np.abs(replayed.state - state).max() <= 1e-9 * np.abs(state).max()
    assert np.array_equal(replayed.load, recorded["/bearing/load"].values)
    assert replayed.load[:, 0].max() == 100.0
    # the same through the graph: the sim_plant process on the recorded load, no step parameters
    run = run_graph(tmp_path / "graph", step_load_files(), STEPS, timeout=240.0, plant_parameters={
        "load_profile": "recorded", "load_file": str(table), "load_magnitude": 0.0})
    again = read_series(run.bag)
    assert np.array_equal(again["/bearing/load"].values, recorded["/bearing/load"].values)
    assert np.abs(again["/bearing/state"].values - state).max() <= 1e-9 * np.abs(state).max()


def test_prbs_identification_experiment_estimates_the_delay_and_recovers_eq12_within_2_percent(tmp_path):
    excitation = {"signal": "prbs", "offset": 3.0, "amplitude": 1.0, "prbs_order": 12}
    result = run_identification(tmp_path, excitation, 8.0, pressure_noise=500.0, timeout=400.0)
    series = read_series(result.bag)
    # a step the plant resent after a machine stall is recorded twice: count stamps, not messages
    assert all(np.unique(series[t].stamp).size == 8001 for t in ("/valve/voltage_command", "/bearing/recess_pressure"))
    assert result.plant_status.get("command_delay") == "1"          # the rig's own, from the parameter files
    ident = identify(valve_data(series))
    # the plant's command delay is what the fit finds beyond the hold, and the data rule out every other
    assert ident.accepted and ident.fit.delay.samples == 1, (ident.reasons, ident.fit.delay)
    assert list(ident.fit.delay.confidence_set) == [1], ident.fit.delay
    fit = ident.fit
    got = np.array([*fit.numerator_bar_per_v, *fit.denominator[1:]])
    want = np.array([*PAPER_NUMERATOR_BAR_PER_V, *PAPER_DENOMINATOR[1:]])
    assert np.all(np.abs(got - want) / want < 0.02), (got, want)
    assert experiment_of(result.bag)["excitation"]["signal"] == "prbs"

    metrics = report(result.bag, tmp_path / "report")
    assert metrics["kind"] == "valve_identification"
    assert (tmp_path / "report" / "figure11.png").stat().st_size > 10_000
    assert (tmp_path / "report" / "bode.png").stat().st_size > 10_000
    assert (tmp_path / "report" / "residuals.png").stat().st_size > 10_000
    params = yaml.safe_load((tmp_path / "report" / "identified_valve.yaml").read_text())["/**"]["ros__parameters"]
    assert np.allclose(params["valve_numerator"], fit.numerator_bar_per_v)

    cli = subprocess.run([str(executable("hb_sysid", "identify_valve")), str(result.bag),
                          "--output-topic", "/bearing/nothing", "--out", str(tmp_path / "refused")],
                         capture_output=True, text=True, timeout=120)
    assert cli.returncode == 1 and "no topic /bearing/nothing" in cli.stderr, cli.stderr


def test_report_of_a_closed_loop_bag_is_figure7_and_step_metrics(step_run, tmp_path):
    out = subprocess.run([str(executable("hb_experiments", "bag_report")), str(step_run.bag), "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["kind"] == "closed_loop" and metrics["plots"] == ["figure7.png", "orbit.png"]
    assert (tmp_path / "figure7.png").stat().st_size > 10_000 and (tmp_path / "orbit.png").stat().st_size > 10_000
    assert metrics["excitation_frequency_hz"] is None         # a step load: no spectrum
    assert 0.0 < metrics["peak_eccentricity_m"] < 1e-6
    assert metrics["message_counts"]["/bearing/state"] == STEPS + 1


def test_timed_replay_publishes_every_message_in_order_at_the_recorded_pace(step_run, tmp_path, probe):
    import time

    from hb_common import qos, topics
    from hb_experiments.processes import NodeProcess, ros_args
    from hb_msgs.msg import ShaftState

    rate = 2.0
    arrivals: list[tuple[float, int]] = []
    probe.node.create_subscription(ShaftState, topics.STATE, lambda m: arrivals.append(
        (time.monotonic(), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)), qos.RIG_DATA)
    replay = NodeProcess("hb_bag", "bag_replay", ros_args(parameters={
        "bag": str(step_run.bag), "mode": "timed", "rate": rate, "topics": "[bearing/state]"}),
        log_path=tmp_path / "bag_replay.log")
    with replay:
        probe.spin_until(lambda: len(arrivals) >= STEPS + 1, f"{STEPS + 1} replayed states", replay, 60.0,
                         seen=lambda: f"{len(arrivals)} arrived")
    stamps = [s for _, s in arrivals]
    assert stamps == [k * 1_000_000 for k in range(STEPS + 1)]
    recorded_span = 1.0          # the bag's receive times are simulated time: 0 .. 1 s
    assert arrivals[-1][0] - arrivals[0][0] >= 0.8 * recorded_span / rate
