"""Controller designs over real DDS: an output-feedback run matches the core loop, and run-time redesign.

The cross-check runs the comparison's ``lqr_kalman`` design on its ``step_noisy`` case
through the three node processes in lockstep, with the plant publishing no velocity
(as the real rig), and compares the recorded bag with the in-process loop.
"""

from __future__ import annotations

import pytest

import numpy as np
from hb_bag.bag import COMMAND, STATE, VOLTAGE
from hb_common.testing import DiagnosticsProbe
from hb_analysis.cases import CASES, DESIGNS
from hb_experiments.cross_check import cross_check
from hb_experiments.processes import NodeProcess, ros_args
from hb_model.bearing import PAPER_FILM
from hb_bringup.config_files import step_load_files

pytestmark = pytest.mark.graph     # starts node processes over DDS

STEPS = 300


def test_output_feedback_design_over_dds_matches_the_core_loop(tmp_path):
    design = next(d for d in DESIGNS if d.name == "lqr_kalman")
    case = next(c for c in CASES if c.name == "step_noisy")
    check = cross_check(tmp_path, step_load_files(), design, case, STEPS, publish_velocity=False)
    state = check.series[STATE].values
    assert state.shape == (STEPS + 1, 4) and np.all(np.isnan(state[:, [1, 3]]))   # no velocity was sent
    assert set(check.relative_difference) == {STATE, COMMAND, VOLTAGE}
    assert check.worst <= 1e-9, check.relative_difference
    assert np.ptp(check.reference.pressure_command) > 1e4           # the controller acted on the load


def test_design_requests_at_run_time_are_refused_with_a_reason_or_redesign(tmp_path, probe):
    controller = DiagnosticsProbe(probe.node).of("/sfc_controller")
    with NodeProcess("hb_controller", "sfc_controller", ros_args(step_load_files()[:1]),
                     log_path=tmp_path / "controller.log") as proc:
        def set_parameter(name: str, value):
            return probe.set_parameter("/sfc_controller", name, value, proc)
        paper = set_parameter("design_method", "pole_placement")     # the default is LQR (the robust one)
        assert paper.successful, paper.reason
        triple = set_parameter("poles", [-84.0, -84.0, -84.0, -50.0])
        assert not triple.successful and "poles" in triple.reason and "repeated more than 2" in triple.reason
        unstable = set_parameter("integral_poles", [-60.0, 5.0])
        assert not unstable.successful and "integral_poles" in unstable.reason
        weight = set_parameter("lqr_pressure_weight", 0.0)
        assert not weight.successful and "lqr_pressure_weight" in weight.reason
        assert "positive definite" in weight.reason
        lqr = set_parameter("design_method", "lqr")
        assert lqr.successful, lqr.reason
        fresh = controller.fresh()
        probe.spin_until(lambda: fresh() and controller.value("design", "").startswith("lqr"),
                         "the controller to report the LQR design", proc, seen=lambda: controller)
        assert controller.int_value("redesigns") == 2
        # a design on another film (e.g. one identified on the rig), switched to while running
        film = set_parameter("film_stiffness", [PAPER_FILM.K_xx, PAPER_FILM.K_xy, PAPER_FILM.K_yx, PAPER_FILM.K_yy])
        assert film.successful, film.reason
        on_film = set_parameter("design_film", "parameters")
        assert on_film.successful, on_film.reason
        fresh = controller.fresh()
        probe.spin_until(lambda: fresh() and controller.int_value("redesigns") == 4,
                         "the controller to report the design on the given film", proc, seen=lambda: controller)
        assert controller.float_value("switch_bump_pa") == 0.0       # nothing ran yet: nothing to take up
        assert controller.int_value("switch_stamp_ns") == 0           # and no sample answered with new gains
