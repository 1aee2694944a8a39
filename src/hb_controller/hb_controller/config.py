"""The controller's parameters and the controller they describe (no ROS import)."""

from __future__ import annotations

from typing import Any, Mapping

from hb_common.param_spec import SHARED_PARAMETERS, ParamSpec
from hb_model.bearing import BearingParameters, bearing_model

from hb_controller.control_law import StateFeedbackController
from hb_controller.design import DEFAULT_INTEGRAL_POLES, PAPER_POLES, DesignSpec, design

CONTROLLER_PARAMETERS = SHARED_PARAMETERS + (
    ParamSpec("poles", PAPER_POLES, "closed-loop poles of the state, continuous time (mapped to z = exp(p T))",
              "rad/s", low=-1.0e5, high=-1.0e-6, length=4),
    ParamSpec("integral_action", True, "integrate the displacements to remove the steady offset"),
    ParamSpec("integral_poles", DEFAULT_INTEGRAL_POLES, "closed-loop poles of the two integrators",
              "rad/s", low=-1.0e5, high=-1.0e-6, length=2),
    ParamSpec("load_feedforward", True,
              "feed the measured load (/bearing/load, the paper's F_d) forward; the state of sample k is then "
              "computed only with the load of the same stamp"),
)


def controller_from_parameters(p: Mapping[str, Any]) -> StateFeedbackController:
    """Design the gains and build the control law the parameters ``p`` describe.

    Raises:
        ParameterError: a value the design refuses.
    """
    model = bearing_model(BearingParameters(supply_pressure=p["supply_pressure"]))
    spec = DesignSpec(period=p["control_period"], poles=tuple(p["poles"]),
                      integral_poles=tuple(p["integral_poles"]), integral_action=p["integral_action"])
    return StateFeedbackController(design(model, spec), p["bias_pressure"], p["supply_pressure"],
                                   load_feedforward=p["load_feedforward"])
