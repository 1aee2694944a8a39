"""hb_sysid: system identification of the rig, without ROS in the core.

Public API: excitation signals (``make_excitation`` and the classes it builds; the closed
loop's ``ValveForceExcitation`` for the film fit), the continuous-time output-error valve
fit with delay and initial conditions
(``fit_output_error`` -> ``ValveFit``) and its SRIVC start (``srivc``), validation
(``residual_analysis``, ``assess``, ``order_table``), valve data from a bag and the whole
identification (``valve_data``, ``identify`` -> ``ValveIdentification``). The excitation node
(``excitation_node``) and the ``identify_valve`` command (``identify_valve_cli``) are not
imported here.
"""

from __future__ import annotations

from hb_sysid.excitation import (EXCITATIONS, ChirpExcitation, PrbsExcitation, SineExcitation, ValveForceExcitation,
                                 make_excitation)
from hb_sysid.srivc import srivc
from hb_sysid.valve_fit import IdentificationError, ValveFit, fit_output_error, fit_percent, h1_estimate
from hb_sysid.valve_report import Settings, ValveData, ValveIdentification, identify, valve_data
from hb_sysid.valve_validation import Thresholds, assess, order_table, residual_analysis

__all__ = ["EXCITATIONS", "ChirpExcitation", "IdentificationError", "PrbsExcitation", "Settings", "SineExcitation",
           "Thresholds", "ValveData", "ValveFit", "ValveForceExcitation", "ValveIdentification", "assess",
           "fit_output_error", "fit_percent", "h1_estimate", "identify", "make_excitation", "order_table",
           "residual_analysis", "srivc", "valve_data"]
