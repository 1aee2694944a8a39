"""Shared fixtures of the cross-package tests: one recorded lockstep run of the step-load experiment, and a
probe node in the test process."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import rclpy
from hb_bringup.config_files import step_load_files
from hb_common.testing import TIMEOUT, rclpy_context, spin_until
from hb_experiments.graph_run import run_graph
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

# importlib import mode puts no test directory on sys.path: the tests' shared helper modules
# (mcap_reading, the two-hosts runner) are imported from here
sys.path.insert(0, str(Path(__file__).parent))

STEPS = 1000
"""The paper's 1 s step-load experiment at 1 kHz."""


@pytest.fixture
def host_watch():
    """The steal of this machine's CPU over the test (``host_late``: for the real-time end-to-end tests)."""
    from host_late import HostWatch
    return HostWatch()


@pytest.fixture(scope="session")
def step_run(tmp_path_factory):
    """The three rig nodes as processes in lockstep over DDS, recorded to an MCAP bag."""
    out = tmp_path_factory.mktemp("step_run")
    return run_graph(out, step_load_files(), STEPS, timeout=240.0)


@pytest.fixture(scope="session")
def composed_step_run(tmp_path_factory):
    """The same run with the three rig nodes composed in one process (rig_container), recorded from this one."""
    out = tmp_path_factory.mktemp("composed_step_run")
    return run_graph(out, step_load_files(), STEPS, timeout=240.0, composed=True)


class Probe:
    """A node in this process on ``context``, spun until conditions hold (no sleeps)."""

    def __init__(self, context: Context) -> None:
        self.context = context
        self.node = Node("test_probe", context=context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._parameter_clients: dict[str, object] = {}

    def spin_until(self, done, what: str, procs, timeout: float = TIMEOUT, **options) -> None:
        """``hb_common.testing.spin_until`` on this probe's executor, failing as soon as one of ``procs`` (a
        ``NodeProcess``, anything with ``check_alive()``, or a list of them) has died; ``options``: its
        ``seen``, ``turn``."""
        watched = procs if isinstance(procs, list) else [procs]

        def alive() -> None:
            for proc in watched:
                proc.check_alive()
        spin_until(self.executor, done, what, timeout, alive=alive, **options)

    def set_parameter(self, node: str, name: str, value, proc) -> SetParametersResult:
        """Set ``name`` on ``node`` (e.g. "/valve_driver") through its SetParameters service, as
        `ros2 param set` does; the type follows the Python value (float, str, list of float...)."""
        if node not in self._parameter_clients:
            self._parameter_clients[node] = self.node.create_client(SetParameters, f"{node}/set_parameters")
        client = self._parameter_clients[node]
        self.spin_until(client.service_is_ready, f"{node}'s parameter service", proc)
        future = client.call_async(SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))
        self.spin_until(future.done, f"set_parameters {name} on {node}", proc)
        return future.result().results[0]

    def close(self) -> None:
        self.node.destroy_node()
        self.executor.shutdown()


@pytest.fixture
def probe():
    """A node in the test process, on the test's DDS domain, closed after the test."""
    with rclpy_context() as context:
        p = Probe(context)
        yield p
        p.close()
