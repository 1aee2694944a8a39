"""Controller core: discrete pole placement, allocation, offset removal, closed loop on the core models."""

import numpy as np
import pytest
from hb_controller.allocation import ALLOCATION_MATRIX, allocate, differential
from hb_controller.control_law import StateFeedbackController
from hb_controller.design import PAPER_POLES, DesignSpec, design
from hb_controller.design_models import design_model
from hb_controller.pairing import StampPairer
from hb_model.bearing import bearing_model
from hb_model.errors import ParameterError
from hb_model.load_profiles import StepLoad
from hb_model.sampling import zoh
from hb_model.valve import ValveModel
from hb_plant.simulator import BearingSimulator
from hb_valve_driver.inverse_valve import InverseValveBank

T, PS, P0 = 1e-3, 3.0e6, 1.5e6


def bearing_design(spec: DesignSpec):
    return design(design_model("bearing", bearing_model(), ValveModel(), T), spec)


def test_poles_are_placed_in_discrete_time():
    g = bearing_design(DesignSpec(method="pole_placement"))
    want = np.exp(np.array(PAPER_POLES + (-60.0, -60.001)) * T)
    got = np.sort(g.closed_loop_poles.real)
    assert np.max(np.abs(g.closed_loop_poles.imag)) < 1e-6
    assert np.allclose(got, np.sort(want), atol=1e-6)
    assert g.K.shape == (4, 4)


def test_allocation_is_symmetric_minimum_norm_and_keeps_the_flow():
    m = bearing_model()
    dp = np.array([2.0e5, -1.0e5])
    p = np.array(allocate(*dp, P0))
    assert np.array_equal(p, P0 + ALLOCATION_MATRIX @ dp)     # the matrix M, written out
    assert np.allclose(differential(p), dp)
    assert p.sum() == pytest.approx(4 * P0)
    # B M dp reproduces the effect of the four-pressure input, and M is the pseudo-inverse map
    assert np.allclose(m.B @ p, (m.B @ ALLOCATION_MATRIX) @ dp)
    assert np.allclose(np.linalg.pinv(m.B) @ (m.B @ ALLOCATION_MATRIX), ALLOCATION_MATRIX)


def test_feedforward_cancels_the_load_in_the_discrete_model():
    m = bearing_model()
    g = bearing_design(DesignSpec(method="pole_placement"))
    _, Gamma = zoh(m.A, np.hstack([m.B @ ALLOCATION_MATRIX, m.E]), T)
    w = np.array([81.9, 57.4])
    assert np.allclose(Gamma[:, :2] @ (g.K_w @ w) + Gamma[:, 2:] @ w, 0.0, atol=1e-18)


def _closed_loop(spec: DesignSpec, feedforward: bool, steps: int = 1000):
    sim = BearingSimulator(T, P0, load=StepLoad())
    law = StateFeedbackController(bearing_design(spec), P0, PS, load_feedforward=feedforward)
    bank = InverseValveBank(ValveModel(), T, 2000.0, (0.0, 10.0))
    x, p = [], []
    for _ in range(steps):
        meas = sim.measure()
        cmd = law.update(meas.state, meas.load)
        v, _ = bank.update(cmd.pressure)
        sim.step(v)
        x.append(meas.state)
        p.append(cmd.pressure)
    return np.array(x), np.array(p)


@pytest.mark.parametrize("feedforward", [True, False])
def test_shaft_back_within_1um_within_100ms_with_integral_action(feedforward):
    x, p = _closed_loop(DesignSpec(method="pole_placement", integral_action=True), feedforward)
    ecc = np.hypot(x[:, 0], x[:, 2])
    assert ecc[200:600].max() < 1e-6 and ecc[700:].max() < 1e-6
    assert p.min() > 0.0 and p.max() < PS


def test_pure_state_feedback_leaves_an_offset_under_constant_load():
    x, _ = _closed_loop(DesignSpec(method="pole_placement", integral_action=False), feedforward=False)
    ecc = np.hypot(x[:, 0], x[:, 2])
    assert ecc[550] > 1e-6        # still off-centre at the end of the load


def test_saturation_holds_the_integrators():
    law = StateFeedbackController(bearing_design(DesignSpec(method="pole_placement")), P0, PS)
    cmd = law.update(np.array([1e-3, 0.0, 0.0, 0.0]))     # 1 mm: far beyond the pressure range
    assert cmd.saturated and cmd.pressure.min() == 0.0 and cmd.pressure.max() == PS
    assert np.all(law.z == 0.0)


@pytest.mark.parametrize("kwargs, name", [({"poles": (-84.0, -84.0, -84.0, 1.0)}, "poles"),
                                          ({"integral_poles": (-1.0,)}, "integral_poles")])
def test_bad_design_parameters_are_refused(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        DesignSpec(**kwargs)


def test_a_bad_period_is_refused_by_the_design_model():
    with pytest.raises(ParameterError, match="control_period"):
        design_model("bearing", bearing_model(), ValveModel(), 0.0)


def test_pairer_matches_state_and_load_by_stamp_in_either_order():
    p: StampPairer[str, str] = StampPairer(depth=2)
    assert p.add_state(1, "x1") is None
    assert p.add_load(2, "w2") is None
    assert p.add_load(1, "w1") == ("x1", "w1")
    assert p.add_state(2, "x2") == ("x2", "w2")
    for k in range(3, 10):
        p.add_state(k, f"x{k}")
    assert p.add_load(3, "w3") is None        # older than the depth: forgotten, not paired wrongly
