"""The console's commission button, from a real Foxglove client: the commissioning command starts on the
console's domain (the console there is not taken for another graph), its progress comes to the app as status
messages, and the stop button ends it as Ctrl-C does: the stage's graph down, the stage recorded
interrupted, the report written, resumable."""

from __future__ import annotations

import os
import signal
import time
from contextlib import ExitStack
from typing import Any

import pytest
import yaml
from hb_bringup.config_files import hardware_files
from hb_console.client import FoxgloveClient, free_tcp_port
from hb_console.services import CONSOLE_SERVICES
from hb_common.testing import DiagnosticsProbe
from hb_experiments.commissioning import CommissioningRecord, Verdict
from hb_experiments.commissioning_report import REPORT_FILE
from hb_experiments.graph_run import CONSOLE
from hb_experiments.processes import NodeProcess, ros_args

pytestmark = [pytest.mark.graph, pytest.mark.slow]     # the console, then the commissioning's first graph

WAIT = 120.0


def _stop_command(pids: list[int]) -> None:
    """The commissioning command (the console's child, not ours), if still running after the test: SIGTERM, as
    the button sends, up to 30 s for its graph's shutdown, then SIGKILL."""
    for pid in pids:
        try:
            os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            continue
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            os.kill(pid, signal.SIGKILL)


def test_the_console_starts_commissioning_and_stops_it_at_safe_voltages(tmp_path, probe):
    port = free_tcp_port()
    rig = hardware_files(tmp_path)[-1]          # the link's ports: the rig's own file
    runs = tmp_path / "runs"
    console = tmp_path / "console.yaml"
    console.write_text(yaml.safe_dump({"hb_console": {"ros__parameters": {
        "port": port, "commission_params_file": str(rig), "commission_runs_dir": str(runs)}}}))
    proc = NodeProcess(*CONSOLE, ros_args([console]), log_path=tmp_path / "hb_console.log")
    command: list[int] = []
    with ExitStack() as stack:
        stack.enter_context(proc)
        stack.callback(_stop_command, command)      # the command outlives the console: stopped here if left

        def spin(done, what: str) -> None:
            probe.spin_until(done, what, [proc])
        probe.spin_until(lambda: "/hb_console/ready" in dict(probe.node.get_service_names_and_types()),
                         "the console's services", [proc])
        reports = DiagnosticsProbe(probe.node).of("/hb_console")
        client = FoxgloveClient(port, timeout=WAIT)
        try:
            client.wait_for(lambda: set(CONSOLE_SERVICES.values()) <= set(client.services), "the services", spin)

            def act(action: str) -> dict[str, Any]:
                call = client.call(CONSOLE_SERVICES[action])
                client.wait_for(lambda: call in client.responses, f"{action}'s answer", spin)
                return client.responses[call]

            def said(text: str) -> bool:
                return any(text in s.get("message", "") for s in client.statuses)

            started = act("commission")
            assert started["success"] is True and "started" in started["message"], started
            command.append(int(started["message"].split("(pid ")[1].split(")")[0]))
            again = act("commission")
            assert again["success"] is False and "running already" in again["message"], again
            client.wait_for(lambda: said("stage 1/7"), "stage 1's progress line", spin)
            # stopped once the stage's graph is up: the hardware plant on the console's own domain
            spin(lambda: ("hardware_plant", "/") in probe.node.get_node_names_and_namespaces(),
                 "the stage's hardware plant")
            stopped = act("commission_stop")
            assert stopped["success"] is True and "asked to stop" in stopped["message"], stopped
            client.wait_for(lambda: said("commission: interrupted"), "the command's interrupted line", spin)
            probe.spin_until(lambda: reports.value("commissioning") == "interrupted", "the console's report of the end",
                             [proc], seen=lambda: reports)
            folder = reports.value("commissioning_folder")
        finally:
            client.close()
    record = CommissioningRecord.load(runs / folder.rsplit("/", 1)[-1])
    assert [(o.stage, o.verdict) for o in record.outcomes] == [("sensors", Verdict.INTERRUPTED)]
    assert (record.folder / REPORT_FILE).exists()
