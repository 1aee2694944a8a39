"""Nodes started by hand, in any order and without the runner, still complete a lockstep run."""

from __future__ import annotations

import pytest

import time

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from hb_common import qos, topics
from hb_experiments.processes import NodeProcess, ros_args
from hb_bringup.config_files import step_load_files
from rclpy.node import Node

pytestmark = pytest.mark.graph     # starts node processes over DDS


def test_plant_first_then_controller_then_driver(tmp_path):
    run = tmp_path / "run.yaml"
    run.write_text(yaml.safe_dump({"sim_plant": {"ros__parameters": {"duration": 0.3, "timing_mode": "lockstep"}},
                                   "sfc_controller": {"ros__parameters": {"use_sim_time": True}},
                                   "valve_driver": {"ros__parameters": {"use_sim_time": True}}}))
    files = [*step_load_files(), run]
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("test_manual_start", context=context)
    status: dict[str, dict[str, str]] = {}
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, lambda m: status.update(
        {s.name: {kv.key: kv.value for kv in s.values} for s in m.status}), qos.DIAGNOSTICS)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    procs = [NodeProcess(pkg, exe, ros_args(files), log_path=tmp_path / f"{exe}.log")
             for pkg, exe in (("hb_plant", "sim_plant"), ("hb_controller", "sfc_controller"),
                              ("hb_valve_driver", "valve_driver"))]
    try:
        deadline = time.monotonic() + 60.0
        for proc in procs:
            proc.start()
            # the next node starts only once this one is up and reporting
            while f"/{proc.name}" not in status:
                executor.spin_once(timeout_sec=0.05)
                proc.check_alive()
                assert time.monotonic() < deadline
        while status.get("/sim_plant", {}).get("complete") != "True":
            executor.spin_once(timeout_sec=0.05)
            for proc in procs:
                proc.check_alive()
            assert time.monotonic() < deadline, status
        assert status["/sim_plant"]["step"] == "300"
        assert status["/sim_plant"]["voltage_dropped"] == "0"
    finally:
        for proc in reversed(procs):
            if proc.process is not None:
                assert proc.stop() in (0, -2), proc.output_tail()
        node.destroy_node()
        executor.shutdown()
        rclpy.shutdown(context=context)
