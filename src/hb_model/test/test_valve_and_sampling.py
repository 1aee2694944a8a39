"""Valve model (Eq. 12) and the exact ZOH discretisation."""

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from hb_model.bearing import bearing_model
from hb_model.errors import ParameterError
from hb_model.sampling import tustin, zoh
from hb_model.valve import ValveModel, controllable_canonical, perturbed_valve, steady_state


def test_valve_dc_gain_and_units():
    v = ValveModel()
    assert v.dc_gain == pytest.approx(5609.6 / 1132.7 * 1e5)          # Pa/V
    assert v.voltage_for_pressure(v.dc_gain) == pytest.approx(1.0)
    assert v.relative_degree == 1
    ss = v.state_space()
    assert float((ss.C @ steady_state(ss, 2.0))[0]) == pytest.approx(2.0 * v.dc_gain)


@pytest.mark.parametrize("num, den, name", [
    ((1.0, 2.0, 3.0), (1.0, 2.0, 3.0), "valve_numerator"),      # not strictly proper
    ((1.0,), (1.0, -2.0), "valve_denominator"),                  # unstable
    ((0.0,), (1.0, 2.0), "valve_numerator"),                     # zero gain
    ((1.0,), (0.0, 2.0), "valve_denominator"),
])
def test_bad_valve_models_are_refused(num, den, name):
    with pytest.raises(ParameterError, match=name):
        ValveModel(num, den)


def test_zoh_is_the_matrix_exponential():
    A = bearing_model().A
    B = bearing_model().B
    T = 1e-3
    Phi, Gamma = zoh(A, B, T)
    M = scipy.linalg.expm(np.block([[A, B], [np.zeros((4, 8))]]) * T)
    assert np.allclose(Phi, M[:4, :4], rtol=1e-12, atol=1e-15)
    assert np.allclose(Gamma, M[:4, 4:], rtol=1e-10, atol=1e-20)
    # the discrete poles are exp(p T): the -3443.5 rad/s mode maps inside the unit circle ...
    assert np.allclose(np.sort(np.abs(np.linalg.eigvals(Phi))), np.sort(np.exp(np.linalg.eigvals(A).real * T)))
    # ... where explicit Euler (1 + pT) would be unstable for it
    assert abs(1 + (-3443.5) * T) > 1


def test_zoh_refuses_a_bad_period():
    with pytest.raises(ParameterError, match="control_period"):
        zoh(np.eye(2), np.ones((2, 1)), 0.0)


@pytest.mark.parametrize("valve", [ValveModel(), perturbed_valve(ValveModel(), 0.8, (1.3, 0.6)),
                                   ValveModel((1.0, 2.0), (1.0, 3.0, 5.0, 7.0))])
def test_valve_realisation_is_python_controls_bit_for_bit(valve):
    """state_space() without python-control (fast node start) gives control.tf2ss's matrices exactly."""
    want = control.tf2ss(valve.transfer_function, method="scipy")
    got = valve.state_space()
    assert all(np.array_equal(getattr(want, m), getattr(got, m)) for m in "ABCD")
    with pytest.raises(ValueError, match="len"):
        controllable_canonical([1.0, 2.0, 3.0], [1.0, 2.0])


def test_zoh_and_tustin_are_scipy_signals_bit_for_bit():
    m = bearing_model()
    A, B = m.A, np.hstack([m.B, m.E])
    C, D = np.ones((1, 4)), np.zeros((1, B.shape[1]))
    for method, got in (("zoh", zoh(A, B, 1e-3)), ("bilinear", tustin(A, B, C, D, 1e-3))):
        want = scipy.signal.cont2discrete((A, B, C, D), 1e-3, method=method)
        assert all(np.array_equal(w, g) for w, g in zip(want[:len(got)], got, strict=True)), method
    with pytest.raises(ParameterError, match="control_period"):
        tustin(A, B, C, D, 0.0)
