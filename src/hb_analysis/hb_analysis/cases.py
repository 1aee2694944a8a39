"""The controller designs and disturbance cases the comparison runs (no ROS import).

A design is a set of overrides of the controller's and valve driver's parameters; a case
a set of overrides of the plant's, and its length. ``comparison`` runs every pair in
process; ``hb_experiments.cross_check`` runs one pair through the DDS graph.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from hb_controller.design import EARLIER_LQR

__all__ = ["CASES", "DESIGNS", "Case", "Design"]


@dataclass(frozen=True)
class Design:
    """A controller configuration: overrides of the controller's and valve driver's parameters."""

    name: str
    description: str
    controller: Mapping[str, Any] = field(default_factory=dict)
    valve_driver: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Case:
    """A disturbance case: overrides of the plant's parameters, and its length."""

    name: str
    description: str
    plant: Mapping[str, Any]
    steps: int = 1000


_NO_FF = {"load_feedforward": False}
_PP = {"design_method": "pole_placement", "design_film": "paper"}
_LQR = {"design_method": "lqr", "design_film": "paper", **EARLIER_LQR}
_FULL = {"design_model": "bearing_valves"}
_STATIC = {"inverse_model": "static"}
_KF = {"state_source": "estimated"}

DESIGNS: tuple[Design, ...] = (
    Design("paper_sfc", "the paper: pole placement at -84 rad/s, no integral, no feedforward",
           {**_PP, "integral_action": False, **_NO_FF}),
    Design("pp_integral", "pole placement + integral action", {**_PP, **_NO_FF}),
    Design("pp_integral_ff", "pole placement + integral + load feedforward (hbrig's default before the "
           "robustness study)", _PP),
    Design("robust", "LQR on the isotropic soft film, one sample of delay in the model, integral + load "
           "feedforward (hbrig's default: docs/robustness.md)"),
    Design("robust_no_ff", "the default without load feedforward", _NO_FF),
    Design("lqr_integral", "discrete LQR (the earlier, fast weights) + integral action", {**_LQR, **_NO_FF}),
    Design("lqr_integral_ff", "discrete LQR (earlier weights) + integral + load feedforward", _LQR),
    Design("lqr_kalman", "LQR + integral, Kalman filter on the displacements only", {**_LQR, **_NO_FF, **_KF}),
    Design("lqr_full_model", "LQR on bearing + valves, static valve inverse", {**_LQR, **_NO_FF, **_FULL}, _STATIC),
    Design("lqr_full_model_kalman", "LQR on bearing + valves, Kalman filter, static valve inverse",
           {**_LQR, **_NO_FF, **_FULL, **_KF}, _STATIC),
    Design("lqr_bearing_static", "LQR on the bearing alone with the static valve inverse (valve lag ignored)",
           {**_LQR, **_NO_FF}, _STATIC),
)
"""Each design names every parameter it depends on, so a change of the defaults changes only ``robust``."""

_STEP = {"load_profile": "step", "load_magnitude": 100.0, "load_angle_deg": 35.0,
         "load_start": 0.1, "load_duration": 0.5}
_NOISE = {"noise_displacement_std": 5.0e-8, "noise_velocity_std": 7.0e-5, "noise_seed": 1}

CASES: tuple[Case, ...] = (
    Case("step", "the paper's Figure 7: 100 N at 35 deg from 0.1 s to 0.6 s", _STEP),
    Case("step_noisy", "the step with sensor noise: 50 nm on displacement, 70 um/s on velocity",
         {**_STEP, **_NOISE}),
    Case("step_valve_mismatch", "the step on a plant whose valves differ from the model: DC gain 20 % lower, "
         "fast pole at -565 rad/s instead of -943 (G = (1584.4 s + 2692.6) / (s^2 + 566.3 s + 679.6))",
         {**_STEP, "valve_numerator": [1584.4, 2692.6], "valve_denominator": [1.0, 566.3, 679.6]}),
    Case("milling", "milling: 100 N pulses at 50 Hz tooth passing, 30 % duty, 0.1 s to 0.6 s",
         {**_STEP, "load_profile": "milling", "load_frequency": 50.0, "load_duty_cycle": 0.3}),
    Case("unbalance", "rotating unbalance m e = 1e-3 kg m at 3000 rpm (98.7 N), 0.1 s to 0.6 s",
         {**_STEP, "load_profile": "unbalance", "unbalance_mass_eccentricity": 1.0e-3, "shaft_speed_rpm": 3000.0}),
    Case("ramp", "slow ramp: 0 to 100 N over 0.5 s from 0.1 s, then held", {**_STEP, "load_profile": "ramp"}),
)
