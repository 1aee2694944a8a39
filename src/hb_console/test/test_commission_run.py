"""The commission button's process handling, with a stand-in command (a short Python script that prints as the
commissioning command does and ends on SIGTERM as it does on Ctrl-C; the real command runs in
tests/test_console_commission_graph.py)."""

from __future__ import annotations

import sys
import threading
from pathlib import Path

from hb_console.commission_run import CommissioningRun, commission_command

STAND_IN = """
import signal, sys
folder = sys.argv[1]
def stopped(*_):
    print("commission: interrupted; safe voltages; report " + folder + "/commissioning.html", flush=True)
    sys.exit(130)
signal.signal(signal.SIGTERM, stopped)
print("commission: ROS domain 7 (from ROS_DOMAIN_ID; ROS_DOMAIN_ID=7 to watch it)", flush=True)
print("commission: " + folder, flush=True)
print("commission: stage 1/7 sensors: Lift and check the sensors (rig time left about 105 s)", flush=True)
while True:
    signal.pause()
"""
"""the stand-in: what the command prints at its start, then waits to be stopped"""


class Lines:
    """The lines the run hands over, and an event once one contains ``text``"""

    def __init__(self, text: str) -> None:
        self.text, self.got, self.seen = text, [], threading.Event()

    def __call__(self, line: str) -> None:
        self.got.append(line)
        if self.text in line:
            self.seen.set()


def _stand_in(tmp_path: Path) -> list[str]:
    folder = tmp_path / "runs" / "20261224-120000_commission"
    folder.mkdir(parents=True)
    return [sys.executable, "-c", STAND_IN, str(folder)]


def test_a_run_reports_its_lines_and_folder_and_stops_as_on_ctrl_c(tmp_path):
    lines = Lines("stage 1/7")
    run = CommissioningRun(lines)
    assert run.state == "idle" and run.stop()[0] is True           # nothing to stop: says so
    ok, message = run.start(_stand_in(tmp_path), tmp_path / "runs")
    try:
        assert ok and "started" in message and run.state == "running" and run.pid is not None
        assert lines.seen.wait(timeout=60.0), lines.got
        again, why = run.start(_stand_in(tmp_path / "second"), tmp_path / "runs")
        assert not again and "running already" in why                   # one at a time
        assert run.folder.endswith("20261224-120000_commission")
        ok, message = run.stop()
        assert ok and "asked to stop" in message
        assert "stopping already" in run.stop()[1]                      # signalled once
    finally:
        run.stop()
        code = run.wait(timeout=60.0)
    assert code == 130 and run.state == "interrupted" and run.pid is None
    assert lines.got[-1].startswith("commission: interrupted") and run.last_line == lines.got[-1]
    assert run.log is not None and run.log.read_text().splitlines() == lines.got     # every line, in order


def test_a_run_that_ended_can_be_followed_by_another(tmp_path):
    lines = Lines("never")
    run = CommissioningRun(lines)
    ok, _ = run.start([sys.executable, "-c", "print('commission: stage 1/7'); raise SystemExit(1)"], tmp_path)
    assert ok and run.wait(timeout=60.0) == 1 and run.state == "failed" and lines.got == ["commission: stage 1/7"]
    ok, _ = run.start([sys.executable, "-c", "print('done')"], tmp_path)
    assert ok and run.wait(timeout=60.0) == 0 and run.state == "commissioned" and run.started == 2
    assert run.folder == "-"            # no folder line: none named


def test_the_command_is_the_commissioning_beside_the_console_with_the_rigs_file():
    argv = commission_command(["my_rig.yaml"], Path("runs"))
    assert argv[1:3] == ["-m", "hb_experiments.commission"] and "--beside-console" in argv
    assert argv[-3:] == ["--ros-args", "--params-file", "my_rig.yaml"]
    assert "--ros-args" not in commission_command([""], Path("runs"))     # no file: the shipped ones alone
