"""hb_analysis: the rig analysed without ROS.

Public API: the in-process rig loop built from the nodes' own cores (``run_in_process``,
the loop a lockstep DDS run reproduces to 1e-9), step metrics (``step_metrics``,
``settling_time``), the designs and cases of the controller comparison (``DESIGNS``,
``CASES``, ``run_comparison``). The paper-claims report is ``hb_analysis.paper_claims``.
"""

from __future__ import annotations

from hb_analysis.cases import CASES, DESIGNS, Case, Design
from hb_analysis.comparison import run_comparison
from hb_analysis.reference import LoopRecord, run_in_process, valve_run_in_process
from hb_analysis.step_metrics import settling_time, step_metrics

__all__ = ["CASES", "DESIGNS", "Case", "Design", "LoopRecord", "run_comparison", "run_in_process", "settling_time",
           "step_metrics", "valve_run_in_process"]
