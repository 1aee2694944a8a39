"""The Foxglove console beside the running rig graph, seen from a real WebSocket client.

The client speaks the Foxglove WebSocket protocol itself (the ``websockets`` package; the
SDK 0.30 server offers the subprotocol ``foxglove.sdk.v1``, the v1 protocol's messages under
the SDK's name): it sees the advertised channels and schemas, subscribes, decodes the CDR with
mcap-ros2-support from the advertised ``ros2msg`` schema alone, sets parameters and calls the
operator's services. The lockstep run is recorded (by the runner, not the console) and the
console's messages are compared with the bag; the hardware plant is armed and disarmed
through the console against the emulator.
"""

from __future__ import annotations

import math
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import hardware_files, step_load_files
from hb_console.client import FoxgloveClient, decode, free_tcp_port
from hb_console.layout import rig_topic_types
from hb_console.services import CONSOLE_SERVICES
from hb_common.testing import DiagnosticsProbe
from hb_controller.config import CONTROLLER_PARAMETERS
from hb_experiments.graph_run import CONSOLE, RigGraph
from hb_experiments.processes import NodeProcess, ros_args
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

pytestmark = pytest.mark.graph     # starts node processes over DDS

STEPS = 1000
WAIT = 60.0


def _bag_messages(bag: Path, topic: str) -> list[Any]:
    (mcap,) = bag.glob("*.mcap")
    with mcap.open("rb") as f:
        return [m for _, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=[topic])]


def _default(name: str) -> float:
    return next(float(s.default) for s in CONTROLLER_PARAMETERS if s.name == name)


def test_console_serves_the_lockstep_graph_its_parameters_and_its_start(tmp_path):
    port = free_tcp_port()
    weight = 4.0 * _default("lqr_displacement_weight")
    with RigGraph(tmp_path / "run", step_load_files(), console=True, console_port=port, timeout=240.0) as graph:
        client = FoxgloveClient(port, timeout=WAIT)
        try:
            spin = graph.spin_until
            client.wait_for(lambda: set(rig_topic_types()) <= set(client.channels) and
                            set(CONSOLE_SERVICES.values()) <= set(client.services), "advertised channels", spin)
            assert {"parameters", "services"} <= set(client.server_info["capabilities"])
            state = client.channels["/bearing/state"]
            assert (state["encoding"], state["schemaName"], state["schemaEncoding"]) == (
                "cdr", "hb_msgs/msg/ShaftState", "ros2msg")
            msg_file = Path(get_package_share_directory("hb_msgs"), "msg", "ShaftState.msg").read_text()
            assert state["schema"].startswith(msg_file.rstrip("\n")) and "MSG: std_msgs/Header" in state["schema"]
            sub = client.subscribe("/bearing/state")

            # a refused set comes back with the node's own reason; the value stays
            client.set_parameters({"/sfc_controller.lqr_pressure_weight": -1.0}, "refused")
            client.wait_for(lambda: "refused" in client.parameter_values and client.statuses, "the refusal", spin)
            refusal = client.statuses[-1]
            assert refusal["level"] == 2 and "lqr_pressure_weight" in refusal["message"]
            assert "out of range" in refusal["message"] and "1e+30" in refusal["message"], refusal  # rclpy's reason
            (kept,) = client.parameter_values["refused"]
            assert kept["name"] == "/sfc_controller.lqr_pressure_weight" and kept["value"] == _default(
                "lqr_pressure_weight")
            # an accepted set (a whole number: the app sends it as an integer) redesigns the gain
            client.set_parameters({"/sfc_controller.lqr_displacement_weight": int(weight)}, "accepted")
            client.wait_for(lambda: "accepted" in client.parameter_values, "the accepted set", spin)
            assert client.parameter_values["accepted"][0]["value"] == weight
            spin(lambda: graph.monitor.value("/sfc_controller", "redesigns") == "1", "the controller's redesign")

            # the operator starts the run through the console: the plant's own ~/start
            call = client.call(CONSOLE_SERVICES["start_run"])
            client.wait_for(lambda: call in client.responses, "start_run's answer", spin)
            assert client.responses[call]["success"] is True, client.responses[call]
            result = graph.wait_complete(STEPS)
            client.wait_for(lambda: len(client.messages[sub]) >= 5, "state messages from the console", spin)
        finally:
            client.close()

    # every message the console sent is the recorded one of its stamp, decoded from the advertised schema
    recorded = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in _bag_messages(result.bag, "/bearing/state")}
    received = client.messages[sub]
    for _, payload in received:
        got = decode(state, payload)
        assert all(math.isfinite(v) for v in [*got.displacement, *got.velocity])
        want = recorded[(got.header.stamp.sec, got.header.stamp.nanosec)]
        assert list(got.displacement) == list(want.displacement) and list(got.velocity) == list(want.velocity)
    # decimated: never two messages of the topic within 1/100 s (the default rate limit)
    stamps = np.array([t for t, _ in received])
    assert np.diff(stamps).min() >= 10_000_000, np.diff(stamps).min()
    print(f"console: {len(received)} of {result.counts.get('/bearing/state')} state messages sent")

    # the loop with the console beside it is the in-process loop with the new weight, to 1e-9
    command = np.array([list(m.pressure) for m in _bag_messages(result.bag, "/controller/pressure_command")])
    ref = run_in_process(step_load_files(), STEPS, controller={"lqr_displacement_weight": weight})
    default = run_in_process(step_load_files(), STEPS)
    scale = np.abs(ref.pressure_command).max()
    assert np.abs(command - ref.pressure_command).max() <= 1e-9 * scale
    swing = np.abs(default.pressure_command - default.pressure_command[0]).max()     # the load's response
    assert np.abs(ref.pressure_command - default.pressure_command).max() > 0.01 * swing     # 1.5 kPa of 51




def test_console_arms_the_hardware_plant_only_through_its_lifecycle(tmp_path):
    port = free_tcp_port()
    files = hardware_files(tmp_path, plant={"link_timeout": 2.0})
    with RigGraph(tmp_path / "run", files, plant="hardware", timing_mode="realtime",
                  console=True, console_port=port, record=False, timeout=120.0) as graph:
        client = FoxgloveClient(port, timeout=WAIT)
        try:
            spin = graph.spin_until
            client.wait_for(lambda: "/rig/outputs_applied" in client.channels and
                            set(CONSOLE_SERVICES.values()) <= set(client.services), "advertised channels", spin)
            applied = client.channels["/rig/outputs_applied"]
            sub = client.subscribe("/rig/outputs_applied")

            def armed() -> bool | None:
                got = client.messages[sub]
                return bool(decode(applied, got[-1][1]).data) if got else None

            def act(action: str) -> dict[str, Any]:
                if action == "activate":    # as an operator: once the loop-health gate would pass it
                    spin(lambda: graph.monitor.value("/hardware_plant", "arming_refusal") == "-",
                         "the loop-health gate's consent")
                call = client.call(CONSOLE_SERVICES[action])
                client.wait_for(lambda: call in client.responses, f"{action}'s answer", spin)
                return client.responses[call]

            client.wait_for(lambda: armed() is False, "the configured plant's safe outputs", spin)
            answer = act("stop")
            assert answer["success"] is True and "already safe" in answer["message"], answer
            # the commissioning starts the rig's graphs itself: beside this one it would be a second plant
            refused = act("commission")
            assert refused["success"] is False and "a rig graph is running" in refused["message"], refused
            assert "/hardware_plant" in refused["message"], refused
            answer = act("activate")
            assert answer["success"] is True and answer["message"].endswith("now active"), answer
            client.wait_for(lambda: armed() is True, "the armed outputs", spin)
            again = act("activate")     # the lifecycle has no activate from active: refused, nothing changes
            assert again["success"] is False and "refused" in again["message"], again
            answer = act("deactivate")
            assert answer["success"] is True and answer["message"].endswith("now inactive"), answer
            client.wait_for(lambda: armed() is False, "the safe outputs after deactivate", spin)
            assert act("activate")["success"] is True
            client.wait_for(lambda: armed() is True, "armed again", spin)
            assert act("stop")["success"] is True
            client.wait_for(lambda: armed() is False, "safe after stop", spin)
            states = [bool(decode(applied, p).data) for _, p in client.messages[sub]]
            assert states[0] is False and states.count(True) >= 2
        finally:
            client.close()


def test_console_answers_at_once_for_a_free_running_sim_plant(tmp_path, probe):
    """A driver that waits for no ~/start and a plant without lifecycle: start_run says the run is going,
    stop that nothing is armed (success), configure that there is no lifecycle (refused), none of them after
    waiting for a service that is not there."""
    port = free_tcp_port()
    overrides = tmp_path / "free_running.yaml"
    overrides.write_text(yaml.safe_dump({"sim_plant": {"ros__parameters": {"wait_for_start": False}},
                                         "hb_console": {"ros__parameters": {"port": port}}}))
    files = [*step_load_files(), overrides]
    procs = [NodeProcess("hb_plant", "sim_plant", ros_args(files), log_path=tmp_path / "sim_plant.log"),
             NodeProcess(*CONSOLE, ros_args(files), log_path=tmp_path / "hb_console.log")]
    with ExitStack() as stack:
        for proc in procs:
            stack.enter_context(proc)

        def spin(done, what: str) -> None:
            probe.spin_until(done, what, procs)
        probe.spin_until(lambda: "/hb_console/ready" in dict(probe.node.get_service_names_and_types()),
                         "the console's services", procs)
        client = FoxgloveClient(port, timeout=WAIT)
        try:
            client.wait_for(lambda: set(CONSOLE_SERVICES.values()) <= set(client.services), "the services", spin)
            # the console sees the plant once it serves its parameters (the plant's services are discovered)
            asked = 0

            def plant_seen() -> bool:
                nonlocal asked
                if any(p["name"].startswith("/sim_plant.") for p in client.parameter_values.get(str(asked), [])):
                    return True
                if asked == 0 or str(asked) in client.parameter_values:
                    asked += 1
                    client.get_parameters(["/sim_plant.wait_for_start"], str(asked))
                return False
            client.wait_for(plant_seen, "the plant's parameters through the console", spin)

            def act(action: str) -> dict[str, Any]:
                call = client.call(CONSOLE_SERVICES[action])
                client.wait_for(lambda: call in client.responses, f"{action}'s answer", spin)
                return client.responses[call]

            start = act("start_run")
            assert start["success"] is True and "already going" in start["message"], start
            assert "did not answer" not in start["message"]
            stop = act("stop")
            assert stop["success"] is True and "nothing is armed" in stop["message"], stop
            configure = act("configure")
            assert configure["success"] is False and "no lifecycle" in configure["message"], configure
            assert "did not answer" not in configure["message"]
        finally:
            client.close()


def test_a_node_on_wall_time_beside_a_lockstep_plant_names_use_sim_time(tmp_path, probe):
    """Bare `ros2 run` of the lockstep step load without use_sim_time:=true on the controller: the plant's
    simulated stamps are stale on its wall clock; it logs once how to start it instead (the valve driver, which
    then gets no command, the same when it alone is on wall time)."""
    procs = [NodeProcess(pkg, exe, ros_args(step_load_files()), log_path=tmp_path / f"{exe}.log")
             for pkg, exe in (("hb_plant", "sim_plant"), ("hb_controller", "sfc_controller"),
                              ("hb_valve_driver", "valve_driver"))]
    plant, controller, _ = procs

    def hints(proc: NodeProcess) -> int:
        return proc.log_path.read_text(errors="replace").count("use_sim_time:=true")
    with ExitStack() as stack:
        for proc in procs:
            stack.enter_context(proc)
        probe.spin_until(lambda: hints(controller) > 0, "the controller's hint", procs)
        # the plant resends the step every lockstep_retry_period: later drops log nothing more
        reports = DiagnosticsProbe(probe.node).of("/sfc_controller")
        probe.spin_until(lambda: reports.int_value("state_stale_dropped", 0) >= 3, "more stale states", procs,
                         seen=lambda: reports)
    assert hints(controller) == 1, controller.output_tail()
    assert hints(plant) == 0
