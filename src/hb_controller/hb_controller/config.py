"""The controller's parameters and the controller they describe (no ROS import)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np
from hb_core.param_spec import (FILM_PARAMETERS, REALTIME_PARAMETERS, SHARED_PARAMETERS, STALE_PARAMETER,
                                  ParamSpec)
from hb_core.rig_parameters import bearing_from_parameters, valve_from_parameters
from hb_model.bearing import bearing_model
from hb_model.uncertainty import DESIGN_FILMS, design_film
from numpy.typing import NDArray

from hb_controller.control_law import StateFeedbackController
from hb_controller.design import (
    DEFAULT_INTEGRAL_POLES,
    DEFAULT_VALVE_POLES,
    DESIGN_METHODS,
    PAPER_POLES,
    DesignSpec,
    LqrWeights,
    StateFeedbackDesign,
    design,
)
from hb_controller.design_models import DESIGN_MODELS, MAX_DELAY, design_model
from hb_controller.estimator import STATE_SOURCES, NoiseSpec, kalman_gain

_LQR, _NOISE = LqrWeights(), NoiseSpec()

DEFAULT_TOLERATED_DELAY = 2
"""``tolerated_delay`` of the default design (a test holds it equal to what the robustness study computes)."""

FILM_FROM_PARAMETERS = "parameters"
"""design_film value: design on film_stiffness / film_damping (an identified film)."""

RUNTIME_FILM_PARAMETERS = tuple(replace(s, read_only=False) for s in FILM_PARAMETERS)
"""The film as the controller takes it: settable while running (a redesign on an identified film, switched
bumplessly: ``StateFeedbackController.retune``); the plant's film stays fixed."""

CONTROLLER_PARAMETERS = SHARED_PARAMETERS + RUNTIME_FILM_PARAMETERS + (
    ParamSpec("design_method", "lqr", "how the gain is designed (discrete, at control_period)",
              choices=DESIGN_METHODS, read_only=False),
    ParamSpec("design_model", "bearing",
              "model the gain is designed on: the bearing alone (pair with the valve driver's "
              "inverse_model: dynamic) or bearing + valves (pair with inverse_model: static)",
              choices=DESIGN_MODELS),
    ParamSpec("design_delay", 1,
              "command delay the design model carries: samples from the sample a command answers to the first "
              "one it acts on (1: the real rig's, and the plants' default; 0: the idealised loop)", "samples",
              low=0, high=MAX_DELAY),
    ParamSpec("design_film", "isotropic_soft",
              "film of the design model: paper (derived from the paper's poles, principal axes at 45 deg), "
              "isotropic_soft (the soft principal axis in every direction: a gain that does not depend on "
              "where the real film's axes lie) or parameters (film_stiffness / film_damping, e.g. an "
              "identified film)", choices=(*DESIGN_FILMS, "parameters"), read_only=False),
    ParamSpec("state_source", "measured",
              "measured: the bearing state of /bearing/state (needs its velocity); estimated: a Kalman "
              "filter on the measured displacements only", choices=STATE_SOURCES),
    ParamSpec("poles", PAPER_POLES, "pole placement: closed-loop poles of the bearing state, continuous time "
              "(mapped to z = exp(p T))", "rad/s", low=-1.0e5, high=-1.0e-6, length=4, read_only=False),
    ParamSpec("valve_poles", DEFAULT_VALVE_POLES,
              "pole placement on bearing_valves: closed-loop poles of the two valves' modes", "rad/s",
              low=-1.0e5, high=-1.0e-6, length=4, read_only=False),
    ParamSpec("integral_action", True, "integrate the displacements to remove the steady offset"),
    ParamSpec("integral_poles", DEFAULT_INTEGRAL_POLES, "pole placement: closed-loop poles of the two integrators",
              "rad/s", low=-1.0e5, high=-1.0e-6, length=2, read_only=False),
    ParamSpec("lqr_displacement_weight", _LQR.displacement, "LQR: Q weight on delta_x and delta_y", "1/m^2",
              low=0.0, high=1.0e30, read_only=False),
    ParamSpec("lqr_velocity_weight", _LQR.velocity, "LQR: Q weight on v_x and v_y", "s^2/m^2",
              low=0.0, high=1.0e30, read_only=False),
    ParamSpec("lqr_integral_weight", _LQR.integral, "LQR: Q weight on the displacement integrals",
              "1/(m s)^2", low=0.0, high=1.0e30, read_only=False),
    ParamSpec("lqr_pressure_weight", _LQR.pressure, "LQR: R weight on dp_x and dp_y (must be > 0)", "1/Pa^2",
              low=0.0, high=1.0e30, read_only=False),
    ParamSpec("estimator_force_noise", _NOISE.force,
              "Kalman filter: standard deviation of the unknown force on each axis, per sample", "N",
              low=0.0, high=1.0e6, read_only=False),
    ParamSpec("estimator_displacement_noise", _NOISE.displacement,
              "Kalman filter: standard deviation of each displacement measurement (must be > 0)", "m",
              low=0.0, high=1.0e-3, read_only=False),
    ParamSpec("load_feedforward", True,
              "feed the measured load (/bearing/load, the paper's F_d) forward; the state of sample k is then "
              "computed only with the load of the same stamp"),
    ParamSpec("tolerated_delay", DEFAULT_TOLERATED_DELAY,
              "the largest command delay at which this design stays stable over the uncertainty set of "
              "docs/robustness.md (the default design's; `ros2 run hb_analysis robustness` computes it for yours "
              "and fails when this claims more). Published on /controller/tolerated_delay: the hardware plant "
              "refuses to arm, or trips, when the loop is later than this", "samples", low=0, high=MAX_DELAY,
              read_only=False),
    ParamSpec("redesign_in_worker", True,
              "in real time, compute a new design (a design parameter set at run time) in a worker process at "
              "normal priority, started with the node, off the interpreter of the loop (hb_controller."
              "design_worker); false, and in lockstep: in the node's own thread, the interpreter handed to a "
              "composed rig's loop every 0.1 ms (hb_core.realtime.interpreter_handed_over_often), which still "
              "skipped up to 11 samples around a switch"),
    STALE_PARAMETER,
) + REALTIME_PARAMETERS
"""``integral_action``, ``design_model``, ``design_delay``, ``state_source`` and ``load_feedforward`` change
the controller's structure and are fixed at start-up. The design parameters and the design film
(``design_film``, ``film_stiffness``, ``film_damping``) can be set at run time: the gain is recomputed and
switched to at a sample boundary without a bump (``StateFeedbackController.retune``); a request the
design refuses is refused and the running gain kept."""


@dataclass(frozen=True)
class ControllerDesign:
    """Everything the parameters design: the state-feedback gains and the estimator gain."""

    gains: StateFeedbackDesign
    estimator_gain: NDArray[np.float64] | None
    estimator_poles: NDArray[np.complex128] | None


def design_from_parameters(p: Mapping[str, Any]) -> ControllerDesign:
    """Design gains (and the Kalman gain for ``state_source: estimated``) from parameters ``p``.

    Raises:
        ParameterError: a request the design refuses; the message names the parameter.
    """
    table = bearing_from_parameters(p)
    if p["design_film"] != FILM_FROM_PARAMETERS:
        table = replace(table, film=design_film(p["design_film"]))
    bearing = bearing_model(table)
    valve = valve_from_parameters(p)
    model = design_model(p["design_model"], bearing, valve, p["control_period"], p["design_delay"])
    spec = DesignSpec(method=p["design_method"], poles=tuple(p["poles"]),
                      valve_poles=tuple(p["valve_poles"]), integral_poles=tuple(p["integral_poles"]),
                      integral_action=p["integral_action"],
                      lqr=LqrWeights(displacement=p["lqr_displacement_weight"], velocity=p["lqr_velocity_weight"],
                                     integral=p["lqr_integral_weight"], pressure=p["lqr_pressure_weight"]))
    gains = design(model, spec)
    if p["state_source"] == "estimated":
        M, poles = kalman_gain(model, NoiseSpec(force=p["estimator_force_noise"],
                                                displacement=p["estimator_displacement_noise"]))
        return ControllerDesign(gains, M, poles)
    return ControllerDesign(gains, None, None)


def controller_from_parameters(p: Mapping[str, Any]) -> StateFeedbackController:
    """Design the gains and build the control law the parameters ``p`` describe.

    Raises:
        ParameterError: a value the design refuses.
    """
    d = design_from_parameters(p)
    return StateFeedbackController(d.gains, p["bias_pressure"], p["supply_pressure"],
                                   load_feedforward=p["load_feedforward"], estimator_gain=d.estimator_gain)
