"""The identification signal added to the valve voltages: off by default, known from the stamps alone."""

from __future__ import annotations

import numpy as np
import pytest
from hb_core.param_spec import defaults
from hb_model.errors import ParameterError
from hb_model.load_profiles import PrbsLoad
from hb_model.prbs import PrbsPair
from hb_model.valve import ValveModel

from hb_valve_driver.command_excitation import excitation_from_parameters
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS
from hb_valve_driver.inverse_valve import InverseValveBank

T = 1e-3


def test_the_pair_is_two_balanced_uncorrelated_sequences_inside_its_window_only():
    pair = PrbsPair(rate=200.0, start=0.5, duration=20.0)
    t = np.arange(0.0, 21.0, T)
    bits = pair.series(t)
    inside = (t >= 0.5) & (t < 20.5)
    assert np.all(bits[~inside] == 0.0) and set(np.unique(bits[inside])) == {-1.0, 1.0}
    assert abs(bits[inside, 0].mean()) < 0.01 and abs(np.corrcoef(bits[inside].T)[0, 1]) < 0.02
    assert all(tuple(bits[k]) == pair.at(t[k]) for k in range(0, t.size, 97))


def test_the_prbs_load_is_the_pair_scaled():
    load, pair = PrbsLoad(magnitude=150.0, start=0.1, frequency=200.0), PrbsPair(200.0, 0.1)
    for t in np.arange(0.0, 2.0, 0.0137):
        w, theta = load.at(t)
        bx, by = pair.at(t)
        assert np.allclose([w * np.cos(theta), w * np.sin(theta)], [150.0 * bx, 150.0 * by], atol=1e-9)


def test_the_signal_is_off_by_default_and_without_a_duration():
    assert not excitation_from_parameters(defaults(VALVE_DRIVER_PARAMETERS)).active
    no_time = defaults(VALVE_DRIVER_PARAMETERS, excitation_voltage_x=[0.2, 0.0, 0.0, 0.0])
    assert not excitation_from_parameters(no_time).active


def test_the_film_pattern_moves_the_differential_pressures_on_two_uncorrelated_axes():
    a = 0.3
    p = defaults(VALVE_DRIVER_PARAMETERS, excitation_voltage_x=[-a, 0.0, a, 0.0],
                 excitation_voltage_y=[0.0, -a, 0.0, a], excitation_start=1.0, excitation_duration=5.0)
    ex = excitation_from_parameters(p)
    t = np.arange(0.0, 7.0, T)
    added = ex.series(t)
    assert np.all(added[(t < 1.0) | (t >= 6.0)] == 0.0)
    assert np.array_equal(added[:, 0], -added[:, 2]) and np.array_equal(added[:, 1], -added[:, 3])
    on = (t >= 1.0) & (t < 6.0)
    assert set(np.abs(added[on]).ravel()) == {a}
    assert abs(np.corrcoef(added[on, 2], added[on, 3])[0, 1]) < 0.05
    assert ex.at(0.5) is None and np.array_equal(ex.at(t[3000]), added[3000])


def test_the_bank_adds_the_signal_after_its_filters_and_before_the_limits():
    plain = InverseValveBank(ValveModel(), T, 2000.0, (0.0, 10.0))
    excited = InverseValveBank(ValveModel(), T, 2000.0, (0.0, 10.0))
    rng = np.random.default_rng(1)
    for _ in range(50):
        p = 1.5e6 + rng.normal(0.0, 5e4, 4)
        v, _ = plain.update(p)
        w, clamped = excited.update(p, added=np.array([0.2, -0.2, 0.0, 0.1]))
        assert np.allclose(w - v, [0.2, -0.2, 0.0, 0.1]) and not clamped     # the filters never saw it
    w, clamped = excited.update(np.full(4, 1.5e6), added=np.array([20.0, 0.0, 0.0, 0.0]))
    assert clamped and w[0] == 10.0


@pytest.mark.parametrize("name, value", [("excitation_voltage_x", [6.0, 0.0, 0.0, 0.0]),
                                         ("excitation_bit_rate", 0.0), ("excitation_duration", -1.0)])
def test_a_signal_out_of_range_is_refused_naming_the_parameter(name, value):
    with pytest.raises(ParameterError, match=name):
        defaults(VALVE_DRIVER_PARAMETERS, **{name: value})
