"""Nodes started by hand, in any order and without the runner, still complete a lockstep run."""

from __future__ import annotations

import pytest
import yaml
from hb_bringup.config_files import step_load_files
from hb_common.testing import DiagnosticsProbe
from hb_experiments.processes import NodeProcess, ros_args

pytestmark = pytest.mark.graph     # starts node processes over DDS

WAIT = 60.0
"""s each wait of the test lasts at most: a node process's start, and the 0.3 s run"""


def test_plant_first_then_controller_then_driver(tmp_path, probe):
    run = tmp_path / "run.yaml"
    run.write_text(yaml.safe_dump({"sim_plant": {"ros__parameters": {"duration": 0.3, "timing_mode": "lockstep"}},
                                   "sfc_controller": {"ros__parameters": {"use_sim_time": True}},
                                   "valve_driver": {"ros__parameters": {"use_sim_time": True}}}))
    files = [*step_load_files(), run]
    diagnostics = DiagnosticsProbe(probe.node)
    plant = diagnostics.of("/sim_plant")
    procs = [NodeProcess(pkg, exe, ros_args(files), log_path=tmp_path / f"{exe}.log")
             for pkg, exe in (("hb_plant", "sim_plant"), ("hb_controller", "sfc_controller"),
                              ("hb_valve_driver", "valve_driver"))]
    try:
        for proc in procs:
            proc.start()
            # the next node starts only once this one is up and reporting
            probe.spin_until(diagnostics.of(f"/{proc.name}").fresh(), f"/{proc.name}'s first report", proc, WAIT)
        probe.spin_until(lambda: plant.flag("complete"), "the plant to complete the run", procs, WAIT,
                         seen=lambda: diagnostics)
        assert plant.int_value("step") == 300
        assert plant.int_value("voltage_dropped") == 0
    finally:
        for proc in reversed(procs):
            if proc.process is not None:
                assert proc.stop() in (0, -2), proc.output_tail()
