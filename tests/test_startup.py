"""A fast, quiet start: no python-control in the rig nodes, no ERROR on a normal start,
and Ctrl-C at any point of start-up ends the process with status 0 and no traceback."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time

import pytest
from hb_bringup.config_files import step_load_files
from hb_common.testing import DiagnosticsProbe, wait_until
from hb_experiments.processes import executable, ros_args

DEADLINE = 30.0
SIGTERM_CAUGHT = 1 << (signal.SIGTERM - 1)
"""SigCgt bit that hb_common.entry sets: the process runs the project's start-up code"""


@pytest.mark.slow
@pytest.mark.parametrize("module", ["hb_plant.sim_plant_node", "hb_plant.hardware_plant_node",
                                    "hb_plant.rig_emulator_node", "hb_valve_driver.valve_driver_node"])
def test_a_rig_node_module_does_not_load_python_control(module):
    code = f"import sys, {module}; print(sorted(m for m in ('control', 'scipy.signal') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=DEADLINE)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr


@pytest.mark.slow
def test_the_controller_designs_its_default_gain_without_python_control():
    code = ("import sys, hb_controller.sfc_controller_node\n"
            "from hb_controller.config import CONTROLLER_PARAMETERS, controller_from_parameters\n"
            "from hb_core.param_spec import defaults\n"
            "law = controller_from_parameters(defaults(CONTROLLER_PARAMETERS))\n"
            "print(sorted(m for m in ('control', 'scipy.signal') if m in sys.modules), law.gains.K.shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=DEADLINE)
    assert out.returncode == 0 and out.stdout.startswith("[] "), out.stdout + out.stderr


def test_the_entry_module_imports_nothing_heavy():
    code = "import sys, hb_common.entry; print(sorted(m for m in ('rclpy', 'numpy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=DEADLINE)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr


class Started:
    """A node executable with its merged output read in a thread (so the test can wait on a line)."""

    def __init__(self, package: str, name: str, extra: list[str] | None = None) -> None:
        self.name = name
        self.proc = subprocess.Popen([str(executable(package, name)), *(extra or []),
                                      *ros_args(step_load_files()[:1])],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     start_new_session=True)
        self.lines: list[str] = []
        self.first_line = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line)
            self.first_line.set()

    def handles_stop_signals(self) -> bool:
        try:
            with open(f"/proc/{self.proc.pid}/status") as f:
                caught = next(line for line in f if line.startswith("SigCgt:"))
        except (OSError, StopIteration):
            return False
        return bool(int(caught.split()[1], 16) & SIGTERM_CAUGHT)

    def check_alive(self) -> None:
        """Raises AssertionError, with the output so far, once the process has ended."""
        assert self.proc.poll() is None, f"{self.name} ended ({self.proc.returncode}): {self.output()}"

    def wait_until(self, done, what: str) -> None:
        """Wait (no ROS) until ``done()``; fails once the process ends, or after ``DEADLINE``."""
        def alive_then_pause() -> None:
            self.check_alive()
            self.first_line.wait(0.001)
        wait_until(done, what, between=alive_then_pause, timeout=DEADLINE)

    def interrupt(self) -> int:
        self.proc.send_signal(signal.SIGINT)
        try:
            code = self.proc.wait(timeout=DEADLINE)
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._reader.join(timeout=5.0)
        return code

    def output(self) -> str:
        return "".join(self.lines)


NODES = [("hb_plant", "sim_plant"), ("hb_plant", "hardware_plant"), ("hb_controller", "sfc_controller"),
         ("hb_valve_driver", "valve_driver")]


@pytest.mark.graph
@pytest.mark.parametrize("package, name", NODES)
@pytest.mark.parametrize("point", ["entry", "first_line", "random", "first_report"])
def test_sigint_during_start_up_ends_with_status_0_and_no_traceback(package, name, point, probe):
    first_report = DiagnosticsProbe(probe.node).of(f"/{name}").fresh()
    node = Started(package, name)
    node.wait_until(node.handles_stop_signals, "the entry point's signal handling")
    if point == "first_line":
        node.wait_until(node.first_line.is_set, "the first line")
    elif point == "random":     # anywhere in the first second (the import, the constructor, the first spin)
        time.sleep(random.uniform(0.0, 1.0))
    elif point == "first_report":
        probe.spin_until(first_report, "the first /diagnostics report", node)
    code = node.interrupt()
    assert code == 0 and "Traceback" not in node.output(), f"{point}: status {code}\n{node.output()}"


@pytest.mark.graph
def test_a_normal_start_of_the_three_rig_nodes_logs_no_error(probe):
    """sim_plant, controller and valve driver started by hand (lockstep: nothing steps before all are matched):
    each reports its links matched, the driver reports waiting or running, and no line says ERROR."""
    diagnostics = DiagnosticsProbe(probe.node)
    nodes = [Started("hb_plant", "sim_plant"), Started("hb_controller", "sfc_controller"),
             Started("hb_valve_driver", "valve_driver")]
    try:
        reports = [diagnostics.of(n) for n in ("/sim_plant", "/sfc_controller", "/valve_driver")]
        probe.spin_until(lambda: all(r.flag("links_matched") for r in reports),
                         "the three nodes to report their links matched", nodes, seen=lambda: diagnostics)
    finally:
        codes = [n.interrupt() for n in nodes]
    for n, code in zip(nodes, codes, strict=True):
        assert code == 0, n.output()
        assert "ERROR" not in n.output() and "Traceback" not in n.output(), n.output()
