"""One graph per run: two demos at once on one machine each record their own run only, and a run given a
domain where another graph runs stops at once with a message instead of mixing with it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from hb_bringup.config_files import step_load_files
from hb_common.testing import rclpy_context, spin_until
from hb_core.domain_lease import lease_domain
from hb_experiments.graph_run import RigGraph, RunFailed
from hb_experiments.processes import NodeProcess, ros_args

from mcap_reading import mcap_messages

pytestmark = pytest.mark.graph     # starts node processes over DDS

STEPS = 1000
RIG = ("/bearing/state", "/bearing/load", "/bearing/recess_pressure", "/controller/pressure_command",
       "/valve/voltage_command", "/clock")
LOADS = (100.0, 150.0)
"""N: each demo's step load, so that a message of the other run would show in a bag"""


def test_two_demos_started_together_each_record_only_their_own_run(tmp_path):
    runs = tmp_path / "runs"
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}     # as `make demo`: none set
    demos = []
    for load in LOADS:
        extra = tmp_path / f"load_{load:g}.yaml"
        extra.write_text(yaml.safe_dump({"sim_plant": {"ros__parameters": {"load_magnitude": load}}}))
        demos.append(subprocess.Popen([sys.executable, "-m", "hb_experiments.step_load", "--runs-dir", str(runs),
                                       "--params-file", str(extra), "--timeout", "240"], env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
    outputs = []
    for demo in demos:
        try:
            outputs.append(demo.communicate(timeout=400)[0])
        finally:
            if demo.poll() is None:
                demo.kill()
                demo.wait()
    assert [d.returncode for d in demos] == [0, 0], outputs
    domains = [int(re.search(r"ROS domain (\d+) \(leased for this run", out).group(1)) for out in outputs]
    assert domains[0] != domains[1], outputs
    bags = [Path(re.search(r"^bag: +(\S+)$", out, re.M).group(1)) for out in outputs]
    assert bags[0].parent != bags[1].parent and all(b.parent.parent == runs for b in bags), bags
    for load, bag in zip(LOADS, bags, strict=True):
        messages = mcap_messages(bag)
        assert set(messages) == {*RIG, "/diagnostics"}, (bag, sorted(messages))
        for topic in RIG:
            assert len(messages[topic]) == STEPS + 1, (bag, topic, len(messages[topic]))
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in messages["/bearing/state"]]
        assert stamps == [k * 1_000_000 for k in range(STEPS + 1)], bag
        applied = {round(m.magnitude, 6) for m in messages["/bearing/load"]}
        assert applied == {0.0, load}, (bag, applied)        # its own step, none of the other's
        reporters = {s.name for a in messages["/diagnostics"] for s in a.status}
        assert reporters == {"/sim_plant", "/sfc_controller", "/valve_driver", "/bag_recorder"}, reporters


def _foreign_plant(domain_id: int, log: Path) -> NodeProcess:
    """A sim_plant of another graph on ``domain_id``, waiting for a start that never comes."""
    return NodeProcess("hb_plant", "sim_plant", ros_args(step_load_files(), {"wait_for_start": True}),
                       log_path=log, env={**os.environ, "ROS_DOMAIN_ID": str(domain_id)})


def _wait_until_seen(domain_id: int, foreign: NodeProcess, timeout: float = 60.0) -> None:
    """Spin a node of its own on ``domain_id`` until the foreign plant publishes /bearing/state there."""
    with rclpy_context(domain_id) as context:
        node = Node("test_foreign_watch", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        spin_until(executor, lambda: node.count_publishers("/bearing/state") >= 1,
                   f"the foreign plant's /bearing/state on domain {domain_id}", timeout, alive=foreign.check_alive)
        executor.shutdown()
        node.destroy_node()


def test_a_run_on_a_domain_where_another_rig_node_runs_stops_before_starting_a_node(tmp_path):
    with lease_domain() as lease, _foreign_plant(lease.domain_id, tmp_path / "foreign.log") as foreign:
        _wait_until_seen(lease.domain_id, foreign)
        env = {**os.environ, "ROS_DOMAIN_ID": str(lease.domain_id)}
        pattern = rf"another ROS graph on domain {lease.domain_id}: /sim_plant.*/sim_plant publishes /bearing/state"
        with pytest.raises(RunFailed, match=pattern):
            RigGraph(tmp_path / "run", step_load_files(), env=env)
        assert not (tmp_path / "run" / "logs").exists()     # no node of the run was started
        foreign.check_alive()


def test_a_rig_node_of_another_graph_joining_a_running_graph_ends_the_run(tmp_path):
    with lease_domain() as lease:
        env = {**os.environ, "ROS_DOMAIN_ID": str(lease.domain_id)}
        with RigGraph(tmp_path / "run", step_load_files(), record=False, env=env) as graph:
            with _foreign_plant(lease.domain_id, tmp_path / "foreign.log") as foreign:
                with pytest.raises(RunFailed, match=rf"another ROS graph on domain {lease.domain_id}: "
                                                    r"a second /sim_plant"):
                    graph.spin_until(lambda: False, "waiting with a foreign plant starting")
                foreign.check_alive()
