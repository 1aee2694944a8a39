"""Cores of hb_sysid without ROS: excitations, the valve fit, valve data from bags.

Bags here are real MCAP bags written by ``BagWriter`` (rosbags); the identification
data come from the plant's own simulator."""

from __future__ import annotations

import numpy as np
import pytest
from hb_analysis.reference import valve_run_in_process
from hb_bag.bag import BagWriter
from hb_common.messages import TOPIC_TYPES  # noqa: F401  (hb_msgs must be importable: the type store reads it)
from hb_model.errors import ParameterError
from hb_model.units import PA_PER_BAR
from hb_model.valve import PAPER_DENOMINATOR, PAPER_NUMERATOR_BAR_PER_V
from hb_plant.simulator import BearingSimulator
from hb_sysid.excitation import ChirpExcitation, PrbsExcitation, SineExcitation, make_excitation
from hb_sysid.valve_fit import IdentificationError, fit_output_error, fit_percent, simulate
from hb_sysid.valve_report import identify, valve_data

T = 1e-3


def test_excitations_start_at_the_offset_and_stay_within_the_amplitude():
    t = np.arange(0, 10.0, T)
    for ex in (SineExcitation(3.0, 1.0, 0.25), ChirpExcitation(3.0, 1.0, 0.1, 100.0, 10.0),
               PrbsExcitation(3.0, 1.0, 0.002, 10)):
        v = np.array([ex.at(x) for x in t])
        assert abs(v[0] - 3.0) <= 1.0 + 1e-12 and np.all(np.abs(v - 3.0) <= 1.0 + 1e-12), ex
    assert SineExcitation().at(1.0) == pytest.approx(3.0 + 1.0)       # quarter period of 0.25 Hz
    prbs = np.array([PrbsExcitation(0.0, 1.0, 0.002, 6).at(x) for x in t[:2 * 63 * 2]])
    assert set(np.round(prbs, 12)) == {-1.0, 1.0}
    assert np.all(prbs[:126] == prbs[126:252])                        # period 63 bits of 2 samples
    assert np.all(prbs[0:126:2] == prbs[1:126:2])                     # each bit held for 2 ms
    with pytest.raises(ParameterError, match="signal"):
        make_excitation("square", offset=0, amplitude=1, frequency=1, f0=1, f1=2, duration=1, bit_period=T,
                        order=8)
    with pytest.raises(ParameterError, match="f1"):
        ChirpExcitation(f0=10.0, f1=5.0)


def _relative_errors(fit):
    got = np.array([*fit.numerator_bar_per_v, *fit.denominator[1:]])
    want = np.array([*PAPER_NUMERATOR_BAR_PER_V, *PAPER_DENOMINATOR[1:]])
    return np.abs(got - want) / want


@pytest.mark.slow
@pytest.mark.parametrize("excitation", [ChirpExcitation(3.0, 1.0, 0.05, 200.0, 20.0),
                                        PrbsExcitation(3.0, 1.0, 0.002, 13)], ids=["chirp", "prbs"])
def test_broadband_excitation_recovers_eq12_within_2_percent_under_noise(excitation):
    u, y = valve_run_in_process(excitation, 20.0, pressure_noise=2000.0, seed=1)
    fit = fit_output_error(u, y, T)
    assert np.all(_relative_errors(fit) < 0.02), (fit.numerator_bar_per_v, fit.denominator)
    assert fit.fit_percent > 98.0
    # the standard errors are honest: each coefficient within 4 sigma of the truth
    got = np.array([*fit.numerator_bar_per_v, *fit.denominator[1:]])
    want = np.array([*PAPER_NUMERATOR_BAR_PER_V, *PAPER_DENOMINATOR[1:]])
    sigma = np.array([*fit.numerator_std, *fit.denominator_std[1:]])
    assert np.all(np.abs(got - want) < 4 * sigma + 1e-9)
    assert fit.valve_model().dc_gain == pytest.approx(5609.6 / 1132.7 * PA_PER_BAR, rel=0.02)


@pytest.mark.slow
def test_the_papers_sine_fits_over_99_percent_but_leaves_the_fast_pole_undetermined():
    u, y = valve_run_in_process(SineExcitation(3.0, 1.0, 0.25), 20.0, pressure_noise=2000.0, seed=1)
    fit = fit_output_error(u, y, T)
    assert fit.fit_percent >= 99.0
    dc = fit.numerator_bar_per_v[-1] / fit.denominator[-1]
    assert dc == pytest.approx(5609.6 / 1132.7, rel=0.01)            # the low-frequency gain is there
    fast = float(np.max(np.abs(fit.poles)))
    rel_std = np.array(fit.denominator_std[1:]) / np.abs(fit.denominator[1:])
    # the fast pole (942.6 rad/s) is not: off by more than 2 %, and its coefficient's standard error says so
    assert abs(fast - 942.6) / 942.6 > 0.02 or rel_std[0] > 0.1, (fast, rel_std)


def test_noise_free_data_are_fitted_exactly_and_fit_percent_is_matlabs():
    u, y = valve_run_in_process(ChirpExcitation(3.0, 1.0, 0.05, 200.0, 5.0), 5.0, pressure_noise=0.0, seed=1)
    fit = fit_output_error(u, y, T)
    assert np.all(_relative_errors(fit) < 1e-6)
    assert fit.fit_percent == pytest.approx(100.0, abs=1e-6)
    assert fit_percent(y, np.full_like(y, y.mean())) == pytest.approx(0.0)
    y_model = simulate(np.array(PAPER_NUMERATOR_BAR_PER_V), np.array(PAPER_DENOMINATOR), u, T, y[0])
    assert np.abs(y_model - y).max() < 1e-6


def test_identification_refuses_unusable_data():
    u = np.sin(np.arange(50) * 0.1)
    with pytest.raises(IdentificationError, match="too few"):
        fit_output_error(u, u, T)
    with pytest.raises(IdentificationError, match="constant"):
        fit_output_error(np.ones(1000), np.arange(1000.0), T)
    with pytest.raises(IdentificationError, match="zeros < poles"):
        fit_output_error(np.arange(1000.0), np.arange(1000.0), T, n_poles=1, n_zeros=1)
    with pytest.raises(IdentificationError, match="equal length"):
        fit_output_error(np.arange(1000.0), np.arange(999.0), T)


def _write_valve_bag(path, samples: int, topics=("/valve/voltage_command", "/bearing/recess_pressure")):
    """A real bag of ``samples`` lockstep steps: voltages and the pressures they produce."""
    from hb_common import messages
    from rclpy.serialization import serialize_message
    ex = PrbsExcitation(3.0, 1.0, 0.002, 10)
    sim = BearingSimulator(T, 1.5e6)
    conns = [(t, {"/valve/voltage_command": "hb_msgs/msg/ValveVoltage", "/bearing/recess_pressure":
                  "hb_msgs/msg/RecessPressure", "/clock": "rosgraph_msgs/msg/Clock"}[t]) for t in topics]
    with BagWriter(path, conns) as w:
        for k in range(samples):
            stamp = k * 1_000_000
            m = sim.measure()
            v = np.full(4, ex.at(m.time))
            if "/clock" in topics:
                from rosgraph_msgs.msg import Clock
                w.write("/clock", stamp, serialize_message(Clock(clock=messages.ns_to_stamp(stamp))))
            if "/bearing/recess_pressure" in topics:
                w.write("/bearing/recess_pressure", stamp, serialize_message(messages.pressure_msg(stamp, m.pressure)))
            if "/valve/voltage_command" in topics:
                w.write("/valve/voltage_command", stamp, serialize_message(messages.voltage_msg(stamp, v)))
            sim.step(v)


@pytest.mark.slow
def test_a_bag_lacking_the_topic_or_with_too_few_samples_is_refused_by_name(tmp_path):
    from hb_bag.bag import read_series
    _write_valve_bag(tmp_path / "only_voltage", 500, topics=("/valve/voltage_command",))
    with pytest.raises(IdentificationError, match="no topic /bearing/recess_pressure"):
        valve_data(read_series(tmp_path / "only_voltage"))
    _write_valve_bag(tmp_path / "short", 40)
    with pytest.raises(IdentificationError, match="samples are too few"):
        identify(valve_data(read_series(tmp_path / "short")))
    with pytest.raises(IdentificationError, match=r"channels 1\.\.4, not 5"):
        valve_data(read_series(tmp_path / "short"), output_channel=5)
    _write_valve_bag(tmp_path / "good", 3000)
    ident = identify(valve_data(read_series(tmp_path / "good")))
    assert np.all(_relative_errors(ident.fit) < 1e-6) and ident.fit.delay.samples == 0
