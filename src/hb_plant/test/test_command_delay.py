"""The command delay of the plant: a voltage acts from the sample after the one it answers."""

from __future__ import annotations

import numpy as np
import pytest
from hb_model.errors import ParameterError
from hb_model.valve import ValveModel, perturbed_valve
from hb_plant.command_delay import CommandDelay
from hb_plant.config import effective_command_delay
from hb_plant.simulator import BearingSimulator

T, P0 = 1e-3, 1.5e6


def test_delay_line_hands_back_the_command_pushed_d_steps_earlier():
    line = CommandDelay(2, np.zeros(4))
    out = [line.push(np.full(4, float(k)))[0] for k in range(1, 6)]
    assert out == [0.0, 0.0, 1.0, 2.0, 3.0]
    same = np.ones(4)
    assert CommandDelay(0, np.zeros(4)).push(same) is same
    with pytest.raises(ParameterError, match="command_delay"):
        CommandDelay(-1, np.zeros(4))


def test_a_delayed_plant_is_the_undelayed_one_fed_the_previous_voltage():
    rng = np.random.default_rng(0)
    plain, delayed = BearingSimulator(T, P0), BearingSimulator(T, P0, command_delay=1)
    previous = np.full(4, plain.bias_voltage)
    for _ in range(50):
        v = plain.bias_voltage + 0.1 * rng.standard_normal(4)
        plain.step(previous)
        delayed.step(v)
        previous = v
        assert np.array_equal(plain.state, delayed.state) and np.array_equal(plain.pressure, delayed.pressure)


@pytest.mark.parametrize("p, want", [
    ({"timing_mode": "lockstep", "command_delay": 0}, 0),
    ({"timing_mode": "lockstep", "command_delay": 2}, 2),
    ({"timing_mode": "realtime", "command_delay": 0}, 1),     # acts from the first sample after arriving
    ({"pacing": "answer", "command_delay": 1}, 1),
    ({"pacing": "realtime", "command_delay": 0}, 1),
])
def test_the_delay_is_the_parameter_only_where_the_plant_waits_for_each_command(p, want):
    assert effective_command_delay(p) == want


def test_off_model_valves_keep_the_operating_point_and_change_their_response():
    slow = perturbed_valve(ValveModel(), 1.3, (0.5, 1.5))
    assert slow.dc_gain == pytest.approx(1.3 * ValveModel().dc_gain, rel=1e-12)
    assert np.allclose(np.sort(np.roots(slow.denominator).real),
                       np.sort(np.roots(ValveModel().denominator).real) * (0.5, 1.5), rtol=1e-9)
    valves = [perturbed_valve(ValveModel(), g, (1.0, 1.0)) for g in (0.7, 1.3, 1.0, 0.9)]
    sim = BearingSimulator(T, P0, valves=valves)
    for _ in range(200):                         # the safe voltage still holds the bias everywhere
        sim.step(np.full(4, sim.bias_voltage))
    assert np.allclose(sim.pressure, P0, rtol=1e-9) and np.abs(sim.state).max() < 1e-12   # picometres of rounding
    sim.step(np.full(4, sim.bias_voltage + 1.0))
    for _ in range(300):
        sim.step(np.full(4, sim.bias_voltage + 1.0))
    rise = sim.pressure - P0
    assert rise[1] / rise[0] == pytest.approx(1.3 / 0.7, rel=0.05)
