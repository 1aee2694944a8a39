"""The valve driver's parameters and the inverse-valve bank they describe (no ROS import)."""

from __future__ import annotations

from typing import Any, Mapping

from hb_core.param_spec import (REALTIME_PARAMETERS, SHARED_PARAMETERS, STALE_PARAMETER, VALVE_SPREAD_PARAMETERS,
                                   VOLTAGE_LIMIT_PARAMETERS, ParamSpec)
from hb_core.rig_parameters import valve_from_parameters, valves_from_parameters, voltage_range_from_parameters
from hb_model.valve import safe_point_offsets

from hb_valve_driver.command_excitation import EXCITATION_PARAMETERS
from hb_valve_driver.inverse_valve import INVERSE_MODELS, InverseValveBank

VALVE_DRIVER_PARAMETERS = SHARED_PARAMETERS + (
    ParamSpec("rolloff_corner", 2000.0, "corner w_c of the low-pass that makes the inverse valve proper",
              "rad/s", low=1.0, high=1.0e6),
    ParamSpec("inverse_model", "dynamic",
              "dynamic: invert each valve's model G_k(s) (with the roll-off), so pressures follow their commands; "
              "static: invert only its DC gain G_k(0), leaving the valve dynamics to a controller designed on "
              "bearing_valves", choices=INVERSE_MODELS),
    *VALVE_SPREAD_PARAMETERS,
    *VOLTAGE_LIMIT_PARAMETERS,
    ParamSpec("watchdog_timeout", 0.05,
              "time without a valid pressure command after which the safe voltage (the one holding "
              "bias_pressure) is sent and /diagnostics reports an error (ROS time: simulated in lockstep)",
              "s", low=1.0e-3, high=10.0, read_only=False),
    STALE_PARAMETER,
) + EXCITATION_PARAMETERS + REALTIME_PARAMETERS


def valve_bank_from_parameters(p: Mapping[str, Any]) -> InverseValveBank:
    """Build the inverse-valve bank the parameters ``p`` describe: valve k's model from the valve model and
    ``valve_gain_scale`` / ``valve_pole_scale`` (``valves_from_parameters``), calibrated about the safe point
    (the safe voltage of the shared model holds ``bias_pressure`` on every valve).

    Raises:
        ParameterError: a value the model refuses (e.g. voltage_min >= voltage_max, a valve_pole_scale of the
            wrong length).
    """
    valves = valves_from_parameters(p)
    return InverseValveBank(valves, p["control_period"], p["rolloff_corner"], voltage_range_from_parameters(p),
                            inverse_model=p["inverse_model"],
                            pressure_offset=safe_point_offsets(valves, valve_from_parameters(p), p["bias_pressure"]))
