"""hb_sysid: system identification of the rig, without ROS in the core.

Public API: excitation signals (``make_excitation`` and the classes it builds), the
continuous-time output-error valve fit (``fit_output_error`` -> ``ValveFit``), valve data
from a bag and its report (``valve_data``, ``identify``). The excitation node
(``excitation_node``) and the ``identify_valve`` command (``identify_valve_cli``) are not
imported here.
"""

from __future__ import annotations

from hb_sysid.excitation import EXCITATIONS, ChirpExcitation, PrbsExcitation, SineExcitation, make_excitation
from hb_sysid.valve_fit import IdentificationError, ValveFit, fit_output_error, fit_percent, h1_estimate
from hb_sysid.valve_report import ValveData, identify, valve_data

__all__ = ["EXCITATIONS", "ChirpExcitation", "IdentificationError", "PrbsExcitation", "SineExcitation", "ValveData",
           "ValveFit", "fit_output_error", "fit_percent", "h1_estimate", "identify", "make_excitation",
           "valve_data"]
