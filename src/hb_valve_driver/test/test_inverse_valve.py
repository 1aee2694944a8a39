"""Inverse valve: G * H is the roll-off, DC exact, clamped, no start-up transient; one model per valve."""

import control
import numpy as np
import pytest
from hb_core.param_spec import defaults
from hb_core.rig_parameters import safe_voltage, valves_from_parameters
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS, valve_bank_from_parameters
from hb_model.errors import ParameterError
from hb_model.valve import ValveModel
from hb_valve_driver.inverse_valve import InverseValveBank, inverse_transfer_function


T = 1e-3


def test_valve_times_inverse_is_the_rolloff():
    G = ValveModel().transfer_function
    H = inverse_transfer_function(ValveModel(), 2000.0)
    for w in (0.1, 1.0, 10.0, 100.0, 1000.0):
        got = control.evalfr(G * H, 1j * w)
        assert got == pytest.approx(2000.0 / (1j * w + 2000.0), rel=1e-9)


def test_bank_is_dc_exact_and_settles_on_its_first_command():
    valve = ValveModel()
    bank = InverseValveBank(valve, T, 2000.0, (0.0, 10.0))
    p = np.array([1.5e6, 1.0e6, 2.0e6, 0.5e6])
    first, _ = bank.update(p)
    assert np.allclose(first, p / valve.dc_gain, rtol=1e-12)
    for _ in range(50):
        v, clamped = bank.update(p)
    assert np.allclose(v, p / valve.dc_gain, rtol=1e-9) and not clamped


def test_pressure_step_through_valve_and_inverse_tracks_the_command():
    valve = ValveModel()
    bank = InverseValveBank(valve, T, 2000.0, (-100.0, 100.0))
    sys_d = control.c2d(control.ss(*valve.state_space()), T, "zoh")
    x = np.linalg.solve(np.eye(2) - sys_d.A, sys_d.B[:, 0]) * (1.5e6 / valve.dc_gain)
    out = []
    for k in range(100):
        p_cmd = 1.5e6 if k < 10 else 1.6e6
        v, _ = bank.update(np.full(4, p_cmd))
        out.append(float((sys_d.C @ x)[0]))
        x = sys_d.A @ x + sys_d.B[:, 0] * v[0]
    step = np.array(out[10:]) - 1.5e6
    assert step[1] > 0.95e5                       # within 5 % of the 0.1 MPa step one period later
    assert step.max() < 1.01e5                    # no overshoot beyond 1 %
    assert out[-1] == pytest.approx(1.6e6, rel=1e-4)   # and it stays, where the valve alone creeps for ~1 s


def test_zoh_discretised_inverse_would_overshoot():
    """Why the bank uses Tustin: the ZOH equivalent of H overshoots by ~30 % at w_c = 2000 rad/s."""
    valve = ValveModel()
    G_d = control.c2d(valve.transfer_function, T, "zoh")
    H = inverse_transfer_function(valve, 2000.0)
    k = np.arange(0, 0.05, T)
    overshoot = {m: control.step_response(G_d * control.c2d(H, T, m), T=k).outputs.max() - 1.0
                 for m in ("zoh", "tustin")}
    assert overshoot["zoh"] > 0.2 and overshoot["tustin"] < 0.01


def test_voltages_are_clamped_to_the_range():
    bank = InverseValveBank(ValveModel(), T, 2000.0, (0.0, 10.0))
    bank.update(np.full(4, 1.5e6))
    v, clamped = bank.update(np.array([1e9, -1e9, 1.5e6, 1.5e6]))
    assert clamped and v[0] == 10.0 and v[1] == 0.0


def test_bad_limits_and_corner_are_refused():
    with pytest.raises(ValueError, match=r"voltage range \[5.0, 1.0\] V"):     # the core's own terms
        InverseValveBank(ValveModel(), T, 2000.0, (5.0, 1.0))
    with pytest.raises(ParameterError, match="voltage_max"):                  # the node layer names the parameter
        valve_bank_from_parameters(defaults(VALVE_DRIVER_PARAMETERS, voltage_min=5.0, voltage_max=1.0))
    with pytest.raises(ParameterError, match="rolloff_corner"):
        InverseValveBank(ValveModel(), T, -1.0, (0.0, 10.0))


SPREAD = {"valve_gain_scale": [1.0, 1.25, 0.8, 1.1], "valve_pole_scale": [1.0, 1.0, 0.7, 1.2, 1.3, 0.6, 0.9, 1.4]}
"""Four different valve models (valve 1 the shared model itself)."""


@pytest.mark.parametrize("corner", [2000.0, 300.0])
def test_each_filter_is_python_controls_tustin_realisation_of_its_valve_bit_for_bit(corner):
    """The driver builds H_k without python-control (a fast start); the matrices are those it gave, valve by
    valve."""
    valves = valves_from_parameters(defaults(VALVE_DRIVER_PARAMETERS, **SPREAD))
    Phi, Gamma, C, D = InverseValveBank(valves, T, corner, (0.0, 10.0)).filter_matrices
    assert Phi.shape == (4, 2, 2) and len(set(valves)) == 4
    for k, valve in enumerate(valves):
        H = control.c2d(control.tf2ss(inverse_transfer_function(valve, corner), method="scipy"), T, "tustin")
        assert np.array_equal(Phi[k], H.A) and np.array_equal(Gamma[k], H.B[:, 0])
        assert np.array_equal(C[k], H.C[0]) and H.D[0, 0] == D[k]


def _shared_inverse_voltages(commands, applied, corner=2000.0):
    """The shared-model inverse on its own: python-control's Tustin H of Eq. 12 on each valve, settled on the
    first command and on every command not applied."""
    H = control.c2d(control.tf2ss(inverse_transfer_function(ValveModel(), corner), method="scipy"), T, "tustin")
    x_unit = np.linalg.solve(np.eye(2) - H.A, H.B[:, 0])
    x, out = None, []
    for k, (p, a) in enumerate(zip(commands, applied, strict=True)):
        if k == 0 or not a:
            x = np.outer(p, x_unit)
        out.append(x @ H.C[0] + H.D[0, 0] * p)
        x = x @ H.A.T + np.outer(p, H.B[:, 0])
    return np.clip(out, 0.0, 10.0)


def test_default_scales_give_the_shared_model_voltages():
    """valve_gain_scale / valve_pole_scale all 1: the voltages of the one shared model, to 1e-12, over a random
    command sequence (some of it not applied, some of it clamped); the one-model constructor is that bank."""
    rng = np.random.default_rng(7)
    commands = 1.5e6 + 4.0e5 * rng.standard_normal((400, 4))
    applied = rng.random(400) > 0.05
    bank = valve_bank_from_parameters(defaults(VALVE_DRIVER_PARAMETERS))
    shared = InverseValveBank(ValveModel(), T, 2000.0, (0.0, 10.0))
    got = np.array([bank.update(p, applied=a)[0] for p, a in zip(commands, applied, strict=True)])
    one = np.array([shared.update(p, applied=a)[0] for p, a in zip(commands, applied, strict=True)])
    want = _shared_inverse_voltages(commands, applied)
    assert np.array_equal(got, one)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    assert np.any((got == 0.0) | (got == 10.0)) and np.ptp(got) > 1.0     # the sequence moved and clamped them


@pytest.mark.parametrize("inverse_model", ["dynamic", "static"])
def test_each_valve_is_inverted_about_the_safe_point(inverse_model):
    """Valve k's model p = P_0 + G_k (v - v_safe): the bias pressure gives the safe voltage on every valve, a
    held command p gives v_safe + (p - P_0) / G_k(0)."""
    p = defaults(VALVE_DRIVER_PARAMETERS, inverse_model=inverse_model, **SPREAD)
    bank = valve_bank_from_parameters(p)
    v_safe, P0 = safe_voltage(p), p["bias_pressure"]
    gains = np.array([v.dc_gain for v in valves_from_parameters(p)])
    v, _ = bank.update(np.full(4, P0))
    assert np.allclose(v, v_safe, rtol=1e-12) and np.allclose(bank.voltage_for_pressure(P0), v_safe, rtol=1e-12)
    command = P0 + np.array([1.0e5, -2.0e5, 0.5e5, 0.0])
    bank.reset(command)                 # the steady state (the inverse's slow pole, G's zero, takes seconds)
    for _ in range(5):
        v, _ = bank.update(command)
    assert np.allclose(v, v_safe + (command - P0) / gains, rtol=1e-9)
    assert not np.allclose(v, v_safe + (command - P0) / ValveModel().dc_gain, rtol=1e-3)   # not one shared gain


def test_bad_valve_scales_are_refused_naming_the_parameter_and_range():
    with pytest.raises(ParameterError, match=r"'valve_gain_scale'.*4 finite values in \[0.01, 100\]"):
        defaults(VALVE_DRIVER_PARAMETERS, valve_gain_scale=[1.0, 0.0, 1.0, 1.0])
    with pytest.raises(ParameterError, match=r"'valve_pole_scale'.*\[0.01, 100\]"):
        defaults(VALVE_DRIVER_PARAMETERS, valve_pole_scale=[1.0] * 7 + [200.0])
    with pytest.raises(ParameterError, match=r"'valve_pole_scale'.*8 values \(4 valves x order 2\), each in "
                                             r"\[0.01, 100\]"):
        valve_bank_from_parameters(defaults(VALVE_DRIVER_PARAMETERS, valve_pole_scale=[1.0] * 6))
    with pytest.raises(ParameterError, match="'valves'"):
        InverseValveBank([ValveModel()] * 3, T, 2000.0, (0.0, 10.0))
    with pytest.raises(ParameterError, match="'pressure_offset'"):
        InverseValveBank(ValveModel(), T, 2000.0, (0.0, 10.0), pressure_offset=[0.0, np.nan, 0.0, 0.0])
