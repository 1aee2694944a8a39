"""Inverse valve: G * H is the roll-off, DC exact, clamped, no start-up transient."""

import control
import numpy as np
import pytest
from hb_core.param_spec import defaults
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS, valve_bank_from_parameters
from hb_model.errors import ParameterError
from hb_model.valve import ValveModel
from hb_model.valve import perturbed_valve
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


@pytest.mark.parametrize("valve", [ValveModel(), perturbed_valve(ValveModel(), 1.3, (0.7, 1.2))])
@pytest.mark.parametrize("corner", [2000.0, 300.0])
def test_filter_is_python_controls_tustin_realisation_bit_for_bit(valve, corner):
    """The driver builds H without python-control (a fast start); the matrices are those it gave."""
    H = control.c2d(control.tf2ss(inverse_transfer_function(valve, corner), method="scipy"), T, "tustin")
    Phi, Gamma, C, D = InverseValveBank(valve, T, corner, (0.0, 10.0)).filter_matrices
    assert np.array_equal(Phi, H.A) and np.array_equal(Gamma, H.B[:, 0])
    assert np.array_equal(C, H.C[0]) and H.D[0, 0] == D
