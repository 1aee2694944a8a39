"""The simulated rig: exact stepping, operating point, pressure limits, bad input."""

import numpy as np
import pytest
import scipy.linalg
from hb_model.bearing import bearing_model
from hb_model.errors import ParameterError
from hb_model.load_profiles import LoadSettings, StepLoad, make_load_profile
from hb_model.valve import ValveModel
from hb_plant.simulator import BearingSimulator, SensorNoise

T, P0 = 1e-3, 1.5e6


def test_rests_at_the_operating_point_without_load():
    sim = BearingSimulator(T, P0)
    for _ in range(200):
        sim.step(np.full(4, sim.bias_voltage))
    assert np.allclose(sim.state, 0.0, atol=1e-15)
    assert np.allclose(sim.pressure, P0, rtol=1e-12)


def test_steps_exactly_like_the_continuous_model():
    """12-state bearing + valves with held voltages equals the matrix exponential of the coupled model."""
    sim = BearingSimulator(T, P0)
    v = np.array([3.1, 2.9, 3.0, 3.05])
    n = 50
    for _ in range(n):
        sim.step(v)
    # independent: build the coupled continuous system by hand and take expm over n T
    m, vs = bearing_model(), ValveModel().state_space()
    Av, Bv, Cv = (scipy.linalg.block_diag(*[x] * 4) for x in (vs.A, vs.B, vs.C))
    A = np.block([[m.A, m.B @ Cv], [np.zeros((8, 4)), Av]])
    B = np.vstack([np.zeros((4, 4)), Bv])
    xi0 = np.concatenate([np.zeros(4), np.tile(-np.linalg.solve(vs.A, vs.B[:, 0]) * sim.bias_voltage, 4)])
    M = scipy.linalg.expm(np.block([[A, B @ v[:, None]], [np.zeros((1, 13))]]) * n * T)
    xi = M[:12, :12] @ xi0 + M[:12, 12]
    assert np.allclose(sim.state, xi[:4], rtol=1e-7, atol=1e-18)
    assert np.max(np.abs(sim.state)) > 1e-7            # it did move


def test_pressures_stay_within_0_and_supply_pressure():
    sim = BearingSimulator(T, P0)
    for _ in range(100):
        sim.step(np.array([100.0, -100.0, 100.0, -100.0]))
        assert sim.pressure.min() >= 0.0 and sim.pressure.max() <= 3.0e6
    assert sim.pressure[0] == 3.0e6 and sim.pressure[1] == 0.0


def test_step_load_profile_and_noise():
    sim = BearingSimulator(T, P0, load=StepLoad(), noise=SensorNoise(displacement=1e-8, seed=3))
    loads = []
    for _ in range(700):
        loads.append(sim.measure().load[0])
        sim.step(np.full(4, sim.bias_voltage))
    loads = np.array(loads)
    assert loads[:100].max() == 0.0 and loads[100:600].min() == 100.0 and loads[600:].max() == 0.0
    a, b = BearingSimulator(T, P0, noise=SensorNoise(displacement=1e-8, seed=3)), \
        BearingSimulator(T, P0, noise=SensorNoise(displacement=1e-8, seed=3))
    assert np.array_equal(a.measure().state, b.measure().state)      # seeded: reproducible
    assert a.measure().state[0] != 0.0


def test_bad_voltage_is_refused_and_loses_nothing():
    sim = BearingSimulator(T, P0)
    before = sim.state
    for bad in ([np.nan, 3, 3, 3], [3, 3, 3]):
        with pytest.raises(ParameterError, match="voltage"):
            sim.step(np.array(bad, dtype=float))
    assert sim.step_index == 0 and np.array_equal(sim.state, before)


def test_bad_configuration_is_refused_naming_the_parameter():
    with pytest.raises(ParameterError, match="bias_pressure"):
        BearingSimulator(T, 5e6)
    with pytest.raises(ParameterError, match="load_profile"):
        make_load_profile("earthquake", LoadSettings())


def test_disturbance_profiles_give_the_loads_they_describe():
    from hb_model.load_profiles import MillingLoad, RampLoad, UnbalanceLoad
    from hb_model.units import rpm_to_rad_per_s
    milling = MillingLoad(magnitude=80.0, start=0.1, duration=0.5, frequency=50.0, duty_cycle=0.3)
    assert milling.at(0.1)[0] == 80.0 and milling.at(0.1 + 0.0059)[0] == 80.0
    assert milling.at(0.1 + 0.0061)[0] == 0.0 and milling.at(0.1 + 0.02)[0] == 80.0 and milling.at(0.61)[0] == 0.0
    omega = rpm_to_rad_per_s(3000.0)
    unbalance = UnbalanceLoad(mass_eccentricity=1e-3, speed=omega, start=0.0, duration=1.0)
    assert unbalance.at(0.5)[0] == pytest.approx(1e-3 * omega**2) == pytest.approx(98.696, rel=1e-4)
    assert unbalance.at(0.005)[1] == pytest.approx(omega * 0.005)      # turns with the shaft
    ramp = RampLoad(magnitude=100.0, start=0.1, duration=0.5)
    assert ramp.at(0.05)[0] == 0.0 and ramp.at(0.35)[0] == pytest.approx(50.0) and ramp.at(0.9)[0] == 100.0
    with pytest.raises(ParameterError, match="load_duty_cycle"):
        MillingLoad(duty_cycle=0.0)
    with pytest.raises(ParameterError, match="load_duration"):
        RampLoad(duration=0.0)
