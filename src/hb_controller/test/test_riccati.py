"""riccati.dlqr is python-control's dlqr(method="scipy"), without python-control at start-up."""

from __future__ import annotations

import control
import numpy as np
import pytest
from hb_controller.config import CONTROLLER_PARAMETERS
from hb_controller.design import augmented
from hb_controller.design_models import design_model
from hb_controller.riccati import dlqr
from hb_core.param_spec import defaults
from hb_core.rig_parameters import bearing_from_parameters, valve_from_parameters
from hb_model.bearing import bearing_model


def _default_loop() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    p = defaults(CONTROLLER_PARAMETERS)
    model = design_model(p["design_model"], bearing_model(bearing_from_parameters(p)), valve_from_parameters(p),
                         p["control_period"], p["design_delay"])
    Phi, Gamma = augmented(model.undelayed(), True)
    Q = np.diag(np.linspace(1.0, 1e12, Phi.shape[0]))
    return Phi, Gamma, Q, 1e-10 * np.eye(Gamma.shape[1])


@pytest.mark.parametrize("seed", range(5))
def test_dlqr_is_python_controls_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    A, B = rng.normal(size=(5, 5)), rng.normal(size=(5, 2))
    Q, R = np.diag(rng.uniform(0.1, 10.0, 5)), np.diag(rng.uniform(0.1, 10.0, 2))
    ours, theirs = dlqr(A, B, Q, R), control.dlqr(A, B, Q, R, method="scipy")
    for a, b in zip(ours, theirs, strict=True):
        assert np.array_equal(np.asarray(a), np.asarray(b))


def test_dlqr_on_the_rigs_design_model_is_python_controls_bit_for_bit():
    Phi, Gamma, Q, R = _default_loop()
    K, X, E = dlqr(Phi, Gamma, Q, R)
    K_c, X_c, E_c = control.dlqr(Phi, Gamma, Q, R, method="scipy")
    assert np.array_equal(K, K_c) and np.array_equal(X, X_c) and np.array_equal(E, E_c)
    assert np.all(np.abs(E) < 1.0)


def test_no_stabilising_solution_is_an_error():
    with pytest.raises((ValueError, np.linalg.LinAlgError)):
        dlqr(np.diag([2.0, 0.5]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1))    # unstable mode not reachable
