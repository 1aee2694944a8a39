"""hardware_plant against the rig emulator, as real node processes over loopback UDP and DDS.

Safe arming (never driven before activate), link loss and corrupt datagrams giving safe
voltages within a bounded time, recovery only after a new activation, non-finite and
stale commands, foreign datagrams. The emulator (the I/O target) reports what it
received, so every assertion is on what actually reached the target.

The swap: controller + valve driver + hardware_plant + rig emulator, real time on wall
clock, the same controller and valve driver and YAML as with sim_plant (no use_sim_time);
only the plant set differs (``RigGraph(plant="hardware")``, as ``plant:=hardware`` in the
launch file). The emulated rig applies the paper's step load; the recorded bag, read
back with mcap-ros2-support, shows the shaft re-centred as with the simulated plant.
"""

from __future__ import annotations

import socket
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from hb_common import messages, qos, topics
from hb_common.testing import DiagnosticsProbe, NodeReports
from hb_experiments.graph_hardware import lifecycle_transition
from hb_experiments.graph_run import RigGraph
from mcap_reading import mcap_messages
from hb_experiments.processes import NodeProcess, real_time_prefix, ros_args
from hb_plant.io_link import free_udp_ports
from hb_msgs.msg import HeldVoltage, ShaftState, ValveVoltage
from hb_plant.io_layout import RawMeasurement, encode_measurement
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters

pytestmark = pytest.mark.graph     # starts node processes over DDS

LINK_TIMEOUT = 0.05
"""s, hardware_plant's link_timeout here: 2.5 times the shipped 20 ms, so that a test process held off
its core for more than 20 ms is not taken for a lost link; the link losses the test makes are silences
far longer than this."""
COMMAND_TIMEOUT = 0.05
"""s, hardware_plant's command_timeout (the shipped value, set here too so that the bound below is the run's)"""
SAFE_BOUND_MS = LINK_TIMEOUT * 1e3 + 80.0
"""ms, bound on link loss -> first safe datagram at the target: link_timeout, one period of detection and
one of sending (bench/hardware_link.py measures these, docs/benchmarks.md), plus 80 ms for the scheduling
of normal-priority processes on a machine shared with other jobs."""
PLANT, TARGET = "/hardware_plant", "/rig_emulator"


def hardware_files(tmp_path: Path, **plant: object) -> tuple[list[Path], int, int]:
    """rig.yaml, hardware.yaml and a last file with free ports (and ``plant`` overrides)."""
    share = Path(get_package_share_directory("hb_bringup")) / "config"
    host_port, target_port = free_udp_ports(2)
    run = tmp_path / "ports.yaml"
    run.write_text(yaml.safe_dump({
        "hardware_plant": {"ros__parameters": {"local_port": host_port, "target_port": target_port,
                                               "target_source_port": target_port, "link_timeout": LINK_TIMEOUT,
                                               "command_timeout": COMMAND_TIMEOUT, **plant}},
        "rig_emulator": {"ros__parameters": {"host_port": host_port, "local_port": target_port}}}))
    return [share / "rig.yaml", share / "hardware.yaml", run], host_port, target_port


class Operator:
    """What an operator does from outside, on the test's probe node: lifecycle transitions, emulator faults,
    commands; sees diagnostics (``plant``, ``target``: the two nodes' reports)."""

    def __init__(self, procs: list[NodeProcess], probe) -> None:
        self.procs = procs
        self.probe = probe
        node = probe.node
        self.diagnostics = DiagnosticsProbe(node)
        self.plant, self.target = self.diagnostics.of(PLANT), self.diagnostics.of(TARGET)
        self.states = 0
        self.last_state_ns: int | None = None
        node.create_subscription(ShaftState, topics.STATE, self.on_state, qos.RIG_DATA)
        self.pub = node.create_publisher(ValveVoltage, topics.VOLTAGE_COMMAND, qos.RIG_DATA)
        self.lifecycle = node.create_client(ChangeState, "/hardware_plant/change_state")
        self.lifecycle_state = node.create_client(GetState, "/hardware_plant/get_state")
        self.emulator_params = node.create_client(SetParameters, "/rig_emulator/set_parameters")
        self.command: list[float] | None = [4.0, 4.0, 4.0, 4.0]
        node.create_timer(0.005, self.send_command)

    def on_state(self, msg: ShaftState) -> None:
        self.states += 1
        self.last_state_ns = messages.stamp_to_ns(msg.header.stamp)

    def send_command(self) -> None:
        """The command answers the newest sample, as the controller's does (the plant forwards no other)."""
        if self.command is not None and self.last_state_ns is not None:
            self.pub.publish(messages.voltage_msg(self.last_state_ns, np.array(self.command)))

    def check_alive(self) -> None:
        for p in self.procs:
            p.check_alive()

    def spin_until(self, done, what: str) -> None:
        """Spin until ``done()``; fails naming ``what`` and both nodes' last status."""
        self.probe.spin_until(done, what, self, seen=lambda: self.diagnostics)

    def fresh_status(self, reports: NodeReports) -> None:
        """Wait for a /diagnostics report newer than now."""
        self.spin_until(reports.fresh(), f"a fresh report of {reports.name}")

    def transition(self, transition_id: int) -> bool:
        return lifecycle_transition(self.spin_until, self.lifecycle, self.lifecycle_state, transition_id,
                                    "change_state")

    def set_fault(self, fault: str) -> None:
        self.spin_until(self.emulator_params.service_is_ready, "the emulator's parameters")
        future = self.emulator_params.call_async(SetParameters.Request(parameters=[ParameterMsg(
            name="fault", value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=fault))]))
        self.spin_until(future.done, "set_parameters")
        assert future.result().results[0].successful


def start(tmp_path: Path, **plant: object) -> tuple[list[NodeProcess], int]:
    """Emulated target and hardware plant, with the test's ``Operator`` as the controller. The Operator
    answers from the test process, not as a designed controller: the loop-health gate is off here
    (``loop_health_gate``); with the real chain it is on (tests/test_loop_health_gate.py)."""
    files, host_port, _ = hardware_files(tmp_path, **{"loop_health_gate": False, **plant})
    procs = [NodeProcess("hb_plant", "rig_emulator", ros_args(files), log_path=tmp_path / "emulator.log"),
             NodeProcess("hb_plant", "hardware_plant", ros_args(files), log_path=tmp_path / "hardware_plant.log")]
    for p in procs:
        p.start()
    return procs, host_port


def stop(procs: list[NodeProcess]) -> list[int]:
    return [p.stop() for p in reversed(procs)]


def assert_safe_not_before_a_timeout(op: Operator) -> float:
    """The first safe datagram after the fault came no sooner than one of the host's timeouts allows, and
    within the bound; returns its time from the last intact sample (ms).

    The host goes safe ``link_timeout`` after the last sample it heard (the target's ``fault_to_safe_ms``
    counts from that sample going out) or ``command_timeout`` after the sample its last forwarded command
    answered (``last_answered_to_safe_ms``), whichever comes first. This test's operator answers every
    5 ms, so that sample can be up to 5 periods older than the last: with both timeouts 50 ms, the
    command timeout can fire up to 5 ms before the link timeout."""
    first_safe_ms = op.target.float_value("fault_to_safe_ms")
    from_answered_ms = op.target.float_value("last_answered_to_safe_ms")
    assert first_safe_ms >= LINK_TIMEOUT * 1e3 or from_answered_ms >= COMMAND_TIMEOUT * 1e3, \
        (first_safe_ms, from_answered_ms)
    assert first_safe_ms <= SAFE_BOUND_MS
    return first_safe_ms


def armed_commands(op: Operator) -> int:
    op.fresh_status(op.target)
    return op.target.int_value("armed_commands")


OPERATOR_SAMPLE_AGE_PERIODS = 50.0
"""The hardware plant's stale limit (max_sample_age_periods) where this test's operator answers the samples:
50 periods, the command timeout. The operator is a normal-priority process answering every 5 ms, so its
commands answer samples up to several periods old, later still when it is held off its core; with the
shipped 5 periods the plant may refuse most of them, and the target would not be applying armed voltages
when a fault begins, which the fault's figures (timed from armed outputs) need."""


def test_outputs_are_safe_until_activated_and_link_loss_needs_a_new_activation(tmp_path, probe):
    procs, _ = start(tmp_path, max_sample_age_periods=OPERATOR_SAMPLE_AGE_PERIODS)
    op = Operator(procs, probe)
    try:
        # unconfigured: no socket, the target hears nothing although commands are published
        op.spin_until(lambda: op.plant.value("lifecycle_state") == "unconfigured" and op.target.count > 0,
                      "both nodes' reports")
        assert op.target.int_value("commands") == 0
        assert op.transition(Transition.TRANSITION_ACTIVATE) is False        # not from unconfigured
        assert op.transition(Transition.TRANSITION_CONFIGURE)
        # configured: sensors published, only safe (unarmed) datagrams reach the target
        op.spin_until(lambda: op.states > 50 and op.plant.flag("link_up"), "published samples")
        op.spin_until(lambda: op.target.int_value("commands") > 100, "commands at the target")
        assert op.target.int_value("armed_commands") == 0 and op.target.flag("applying_host_voltages") is False
        assert op.plant.value("lifecycle_state") == "inactive"
        # active: the commanded 4 V reach the target
        assert op.transition(Transition.TRANSITION_ACTIVATE)
        op.spin_until(lambda: op.target.int_value("armed_commands") > 100, "armed commands at the target")
        assert op.target.float_value("command_voltage_max") == 4.0
        # link loss: the target stops sending; safe voltages within the bound, ERROR, inactive
        op.set_fault("stop")
        op.spin_until(lambda: op.plant.value("lifecycle_state") == "inactive" and op.target.value("fault_to_safe_ms"),
                      "the plant to give up the link")
        assert op.plant.value("fault").startswith("link lost") and op.plant.level == 2
        first_safe_ms = assert_safe_not_before_a_timeout(op)
        print(f"link loss (stop) -> first safe datagram at the target: {first_safe_ms:.2f} ms")
        # link back: still safe until activated again
        op.set_fault("none")
        op.spin_until(lambda: op.plant.flag("link_up"), "the link to come back")
        before = armed_commands(op)
        op.spin_until(lambda: op.target.int_value("commands") > op.target.int_value("armed_commands") + 200,
                      "more commands after the link came back")
        assert armed_commands(op) == before and op.target.flag("applying_host_voltages") is False
        assert op.transition(Transition.TRANSITION_ACTIVATE)
        op.spin_until(lambda: op.target.int_value("armed_commands") > before + 100, "armed commands again")
        assert op.plant.value("fault") == "-"
        # corrupt datagrams: rejected, link lost, safe within the same bound
        op.set_fault("corrupt")
        op.spin_until(lambda: op.plant.value("lifecycle_state") == "inactive" and op.target.value("fault_to_safe_ms"),
                      "corrupt datagrams to take the link down")
        corrupt_ms = assert_safe_not_before_a_timeout(op)
        print(f"corrupt datagrams -> first safe datagram at the target: {corrupt_ms:.2f} ms")
        assert op.plant.int_value("rejected_bad_layout") > 0
        op.set_fault("none")
        op.spin_until(lambda: op.plant.flag("link_up"), "the link to come back")
        assert op.transition(Transition.TRANSITION_ACTIVATE)
        op.spin_until(lambda: op.target.flag("applying_host_voltages"), "the target to apply commands")
        # deactivate: safe at once
        assert op.transition(Transition.TRANSITION_DEACTIVATE)
        op.fresh_status(op.target)
        op.fresh_status(op.target)
        assert op.target.flag("applying_host_voltages") is False
        assert op.transition(Transition.TRANSITION_ACTIVATE)
        op.spin_until(lambda: op.target.flag("applying_host_voltages"), "the target to apply commands")
        # shutdown (Ctrl-C) of the plant: its last datagram is a safe one
        assert procs[1].stop() in (0, -2)
        op.procs = procs[:1]
        op.fresh_status(op.target)
        assert op.target.flag("applying_host_voltages") is False
    finally:
        stop(procs)


def test_non_finite_stale_and_foreign_input_never_reach_the_target(tmp_path, probe):
    procs, host_port = start(tmp_path)
    op = Operator(procs, probe)
    op.command = None
    try:
        op.spin_until(lambda: op.plant.value("lifecycle_state") == "unconfigured", "the plant")
        assert op.transition(Transition.TRANSITION_CONFIGURE)
        op.spin_until(lambda: op.plant.flag("link_up") and op.states > 50, "the link")
        # a command publisher in the graph is not a matched link: only a command received is
        op.fresh_status(op.plant)
        assert op.plant.int_value("commands_heard") == 0 and op.plant.flag("links_matched") is False
        op.command = [4.0, 4.0, 4.0, 4.0]
        op.spin_until(lambda: op.plant.flag("links_matched"), "the plant to hear a command")
        assert op.plant.int_value("commands_heard") > 0
        assert op.transition(Transition.TRANSITION_ACTIVATE)
        op.spin_until(lambda: op.target.flag("applying_host_voltages"), "armed commands")
        # non-finite command: safe at once, ERROR; valid commands resume without re-activation
        op.command = [4.0, float("nan"), 4.0, 4.0]
        op.spin_until(lambda: op.plant.value("safe_reason") == "invalid command"
                      and op.target.flag("applying_host_voltages") is False, "the non-finite command's safe voltages")
        assert op.plant.level == 2 and op.plant.int_value("voltage_dropped") > 0
        assert np.isfinite(op.target.float_value("command_voltage_max"))
        op.command = [12.0, -3.0, 4.0, 4.0]                    # out of range: clamped to [0, 10] V
        op.spin_until(lambda: op.target.flag("applying_host_voltages"), "commands to resume")
        op.spin_until(lambda: op.target.float_value("command_voltage_max") == 10.0, "a clamped command")
        assert op.target.float_value("command_voltage_min") == 0.0
        # the plant's report may predate the target's: each node reports on its own 1 s tick
        op.spin_until(lambda: op.plant.int_value("clamped_commands") > 0, "the plant to report the clamping")
        # stale: no more commands, safe after command_timeout, ERROR
        op.command = None
        op.spin_until(lambda: op.plant.value("safe_reason") == "stale command"
                      and op.target.flag("applying_host_voltages") is False, "the stale command's safe voltages")
        assert op.plant.level == 2 and op.plant.value("lifecycle_state") == "active"
        # a well-formed datagram from a foreign port is counted and not acted on
        samples = op.plant.int_value("samples")
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as intruder:
            intruder.bind(("127.0.0.2", 0))
            fake = RawMeasurement(sequence=2**31, target_time_ns=0, displacement=np.array([9.0, 9.0]),
                                  pressure=np.zeros(4), load=np.zeros(2))
            for _ in range(5):
                intruder.sendto(encode_measurement(fake), ("127.0.0.1", host_port))
        op.spin_until(lambda: op.plant.int_value("rejected_foreign_peer", 0) >= 5, "the intruder to be counted")
        assert op.plant.int_value("samples") > samples and op.plant.flag("link_up")
    finally:
        assert all(code in (0, -2) for code in stop(procs))


DURATION = 1.0


def stamps(msgs) -> np.ndarray:
    """header stamps (s)"""
    return np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs])


def paced_loop_peak(files: list[Path]) -> float:
    """Peak eccentricity of the in-process loop: sim (emulator values), velocity from the
    displacements (or none, NaN, when the plant publishes none), controller, valve driver;
    each voltage acting from the sample after the one it answers (the emulator's command_delay) (m)."""
    from hb_controller.config import CONTROLLER_PARAMETERS, controller_from_parameters
    from hb_analysis.reference import node_parameters
    from hb_plant.config import simulator_from_parameters
    from hb_plant.hardware_config import HARDWARE_PLANT_PARAMETERS, RIG_EMULATOR_PARAMETERS
    from hb_plant.velocity_estimate import VelocityEstimator
    from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS, valve_bank_from_parameters
    sim = simulator_from_parameters(node_parameters(files, "rig_emulator", RIG_EMULATOR_PARAMETERS))
    law = controller_from_parameters(node_parameters(files, "sfc_controller", CONTROLLER_PARAMETERS))
    bank = valve_bank_from_parameters(node_parameters(files, "valve_driver", VALVE_DRIVER_PARAMETERS))
    plant = node_parameters(files, "hardware_plant", HARDWARE_PLANT_PARAMETERS)
    estimate = VelocityEstimator(plant["velocity_filter_corner"])
    peak = 0.0
    for k in range(round(DURATION * 1e3)):
        m = sim.measure()
        x = m.state.copy()
        x[[1, 3]] = estimate.update(x[[0, 2]], k * 1_000_000) if plant["publish_velocity"] else np.nan
        sim.step(bank.update(law.update(x, m.load).pressure)[0])
        peak = max(peak, float(np.hypot(m.state[0], m.state[2])))
    return peak


VELOCITY_SOURCES = {
    "derivative": {},
    # the real rig's sensors, displacement only, with the controller's Kalman filter
    "estimated": {"hardware_plant": {"publish_velocity": False}, "sfc_controller": {"state_source": "estimated"}},
}


@pytest.mark.parametrize("velocity", VELOCITY_SOURCES)
def test_step_load_is_recentred_through_the_hardware_plant_and_emulator(tmp_path, velocity):
    """The swap. The emulator runs paced by the host's answers (``pacing: answer``): a chain of
    normal-priority processes over DDS need not answer within the 1 ms period (docs/realtime.md),
    and the design tolerates about 3 periods of delay, so a free-running 1 kHz target could see
    the loop run away. Paced, every sample is answered before the next step, and the run shows
    what the graph computes through the hardware path. The timeouts (2 s) are far longer than a
    process is held off its core on a shared machine, so that such a stall slows the run down
    instead of tripping a watchdog, and so is the age at which the controller, the driver and the
    hardware plant drop an input as stale (in real time, 5 periods)."""
    # paced by the host's answers, the emulator is no free-running target: the gate's figure (the delay a
    # free-running target would act with) does not apply, and is off
    files, _, _ = hardware_files(tmp_path, link_timeout=2.0, command_timeout=2.0, max_sample_age_periods=1000.0,
                                 loop_health_gate=False)
    pace = tmp_path / "pace.yaml"
    # paced, a sample is worth answering however late: the stale limit goes past the stalls too
    patient = {"max_sample_age_periods": 1000.0}
    sections = {"rig_emulator": {"pacing": "answer", "command_timeout": 1.0},
                "valve_driver": {"watchdog_timeout": 2.0, **patient}, "sfc_controller": dict(patient)}
    for node, values in VELOCITY_SOURCES[velocity].items():
        sections[node] = {**sections.get(node, {}), **values}
    pace.write_text(yaml.safe_dump({node: {"ros__parameters": values} for node, values in sections.items()}))
    # normal priority, as the docstring says: three processes at SCHED_FIFO on two cores starve the runner's
    # recorder (its DDS history then overwrites samples it has not taken: a state without its load)
    with RigGraph(tmp_path / "run", [*files, pace], plant_parameters={"duration": DURATION},
                  timing_mode="realtime", plant="hardware", composed=False, thread_priority=0,
                  timeout=120.0) as graph:
        graph.start()
        result = graph.wait_complete(round(DURATION * 1e3))
        target = dict(graph.monitor.status["/rig_emulator"])
        host = dict(graph.monitor.status["/hardware_plant"])
        loop = {n: dict(graph.monitor.status.get(n, {})) for n in ("/sfc_controller", "/valve_driver")}
    print(f"swap: target figures {target}; host figures {host}; controller and driver {loop}")
    msgs = mcap_messages(result.bag)
    state, load = msgs["/bearing/state"], msgs["/bearing/load"]
    # one load per state, with the same stamp, but at the ends of the recording: its readers of the
    # two topics match a few ms apart (the plant publishes from configure on), and it stops when the
    # run ends, which may fall between the plant's publishes of one sample (load, then pressures, state)
    state_ns, load_ns = ({messages.stamp_to_ns(m.header.stamp) for m in ms} for ms in (state, load))
    both = state_ns & load_ns
    assert len(both) > 1000
    unpaired = {t for t in state_ns ^ load_ns if min(both) < t < max(both)}
    assert not unpaired, (len(unpaired), len(load), len(state))
    # stamps: host receive time on the wall clock, increasing
    assert np.all(np.diff(stamps(state)) > 0)
    d = np.array([list(m.displacement) for m in state])
    ecc = np.hypot(d[:, 0], d[:, 1])
    w = np.array([m.magnitude for m in load])
    on = np.flatnonzero(w > 50.0)
    assert 450 < on.size < 550, "the 0.5 s, 100 N step load must be in the bag (load cell channels)"
    assert np.allclose(w[on], 100.0, rtol=1e-9)
    # the target applied the host's voltages throughout the run
    assert int(target["armed_commands"]) > 1000 and float(target["command_voltage_max"]) <= 10.0
    assert target["command_delay"] == "1"             # each command acts from the sample after the one it answers
    # the load moved the shaft; the loop held it within 1 um, as with sim_plant, and re-centred it
    peak = ecc[on[0]:on[-1]].max()
    assert 1e-8 < peak < 1e-6
    # paced, the loop is the sim plant's lockstep loop with the velocity estimate in it
    expected = paced_loop_peak([*files, pace])
    assert abs(peak - expected) < 0.05 * expected, (peak, expected)
    # re-centred: the robust default's integral tail leaves about 0.05 um 0.4 s after the load goes off
    assert ecc[on[0]:].max() < 1e-6 and ecc[-100:].max() < 0.1e-6
    print(f"swap ({velocity}): peak eccentricity {peak * 1e6:.3f} um, in process {expected * 1e6:.3f} um")
    if velocity == "estimated":
        assert all(len(m.velocity) == 0 for m in state)
        return
    # velocity on /bearing/state: the filtered derivative of the displacement, same sign as the slope
    v = np.array([list(m.velocity) for m in state])
    slope = np.diff(d[:, 0])
    moving = np.abs(slope) > 1e-10
    assert np.mean(np.sign(v[1:][moving, 0]) == np.sign(slope[moving])) > 0.9


REAL_TIME_PREFIX = real_time_prefix()
"""Every thread of the host's process (and of the emulated target's) at SCHED_FIFO 50 where permitted, so
the shared machine's other jobs cannot hold the 1 kHz loop up; the nodes' own fallback is tested in test_realtime.py."""


def test_step_load_is_held_against_the_free_running_target(tmp_path):
    """The swap against a real target's timing: the emulator samples every millisecond whether
    the host has answered or not (``pacing: realtime``, its default), and the host side runs
    composed (hardware_plant, controller and valve driver in one rig_container process), both
    under ``chrt -f 50`` where permitted (``REAL_TIME_PREFIX``): the recommended deployment. A
    command acts from the sample after it arrives: one sample of delay or more, and on a machine
    shared with other jobs several (docs/benchmarks.md), beyond the robust default's 0..2-sample
    set. The test therefore runs the design with the
    largest delay margin on the nominal plant (which the emulator is): pole placement on the
    paper's film, designed with one sample of delay (disk margin 11.8 dB / 61 deg against the
    default's 6.8 dB / 41 deg, docs/robustness.md). Asserted: the shaft is held and re-centred, the target applied the
    host's voltages throughout, and the recorder (another process) sees the composed nodes' topics.
    No timing figure is asserted (bench/realtime_loop.py measures them)."""
    files, _, _ = hardware_files(tmp_path)
    design = tmp_path / "design.yaml"
    design.write_text(yaml.safe_dump({"sfc_controller": {"ros__parameters": {
        "design_method": "pole_placement", "design_film": "paper", "design_delay": 1}}}))
    files.append(design)
    with RigGraph(tmp_path / "run", files, plant_parameters={"duration": DURATION}, timing_mode="realtime",
                  plant="hardware", composed=True, timeout=120.0, prefix=REAL_TIME_PREFIX) as graph:
        assert [p.name for p in graph.processes] == ["rig_emulator", "rig_container"]
        graph.start()
        result = graph.wait_complete(round(DURATION * 1e3))
        monitor = graph.monitor
        target = dict(monitor.status["/rig_emulator"])
        host = dict(monitor.status["/hardware_plant"])
    print(f"free-running swap: target {target}; host {host}")
    assert target["pacing"] == "realtime"
    msgs = mcap_messages(result.bag)
    state, load = msgs["/bearing/state"], msgs["/bearing/load"]
    assert len(state) > 1000 and len(load) > 1000 and len(msgs["/bearing/recess_pressure"]) > 1000

    def ns(m) -> int:
        return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
    # the 100 N step is in the bag; its window by stamps (the host publishes only the newest sample
    # after a stall, and the recorder, at normal priority, may fall behind the real-time processes)
    loaded = [ns(m) for m in load if m.magnitude > 50.0]
    assert loaded and all(m.magnitude == 100.0 for m in load if m.magnitude > 50.0)
    assert 0.3e9 < loaded[-1] - loaded[0] < 0.7e9
    t = np.array([ns(m) for m in state])
    d = np.array([list(m.displacement) for m in state])
    ecc = np.hypot(d[:, 0], d[:, 1])
    # the target applied the host's voltages throughout, and the link is up at the end. Not asserted against:
    # the host held off its cores past the target's 20 ms watchdog (a safe sample now and then) or past its
    # link_timeout (20 ms: a link loss, safe valves, then resumed), which other jobs on the machine can cause
    assert int(target["armed_commands"]) > 500 and host["link_up"] == "True"
    print(f"link losses seen by the host: {host['link_losses']}")
    # composed: the I/O thread runs the chain in process (hb_common.in_process), the DDS copies are dropped
    assert int(host["voltage_in_process"]) > 500
    peak = ecc[(t >= loaded[0]) & (t <= loaded[-1])].max()
    # the load moved the shaft and the loop held it. Bound: the step specification the default is
    # designed to (docs/robustness.md: peak <= 10 um), not the in-process peak (0.54 / 0.80 / 1.23 um
    # with 1 / 2 / 3 samples of delay): stalls past the target's watchdog add safe samples, which let
    # the shaft move further
    assert 1e-8 < peak < 10e-6, peak
    # and re-centred by the end. Not asserted: the spec's "within 1 um 0.1 s after the load goes off",
    # which stalls past the target's watchdog can break on a shared machine; bench/realtime_loop.py
    # measures it
    assert ecc[-100:].max() < 0.1e-6
    print(f"free-running swap: peak eccentricity {peak * 1e6:.3f} um, {len(state)} samples")


def test_activation_is_refused_with_an_unpinned_target(tmp_path, probe):
    """target_source_port 0 would let any process on the target's address drive the valves."""
    procs, _ = start(tmp_path, target_source_port=0)
    op = Operator(procs, probe)
    try:
        assert op.transition(Transition.TRANSITION_CONFIGURE)
        op.spin_until(lambda: op.plant.flag("link_up"), "the link")
        assert op.transition(Transition.TRANSITION_ACTIVATE) is False
        op.fresh_status(op.plant)
        op.fresh_status(op.target)
        assert op.plant.value("lifecycle_state") == "inactive" and op.target.int_value("armed_commands") == 0
    finally:
        stop(procs)
    assert "activate refused: target_source_port is 0" in (tmp_path / "hardware_plant.log").read_text()


TARGET_WATCHDOG = 0.04
"""s, the emulated target's command_timeout in the held-voltage test (a controller pause of PAUSE trips it)"""
HOST_COMMAND_TIMEOUT = 0.5
"""s, the hardware plant's command_timeout there: longer than PAUSE, so the host itself never goes safe, and what
the held voltages say during the pause comes from the target's flag alone"""
PAUSE = 0.15
"""s the operator (the controller here) sends nothing: the target's watchdog fires, the host's does not"""


def test_held_voltages_are_nan_where_the_target_held_its_own_safe_voltages(tmp_path, probe):
    """/rig/held_voltage tells what the valves held at every sample. The controller pauses past the target's
    watchdog (not the host's): the host's newest command is still an armed 4 V one, but the samples' flag
    says the target went to its own safe voltages, and the held voltages say NaN there, then 4 V again."""
    files, _, _ = hardware_files(tmp_path, loop_health_gate=False, publish_held_voltage=True,
                                 max_sample_age_periods=OPERATOR_SAMPLE_AGE_PERIODS)
    ports = yaml.safe_load(files[-1].read_text())
    ports["hardware_plant"]["ros__parameters"]["command_timeout"] = HOST_COMMAND_TIMEOUT
    ports["rig_emulator"]["ros__parameters"]["command_timeout"] = TARGET_WATCHDOG
    files[-1].write_text(yaml.safe_dump(ports))
    procs = [NodeProcess("hb_plant", "rig_emulator", ros_args(files), log_path=tmp_path / "emulator.log"),
             NodeProcess("hb_plant", "hardware_plant", ros_args(files), log_path=tmp_path / "hardware_plant.log")]
    for p in procs:
        p.start()
    op = Operator(procs, probe)
    held: list[tuple[int, bool, float]] = []          # (target sample, NaN, first voltage)
    probe.node.create_subscription(HeldVoltage, topics.HELD_VOLTAGE, lambda m: held.append(
        (m.sample, bool(np.isnan(m.voltage[0])), float(m.voltage[0]))), qos.RIG_DATA)
    try:
        op.spin_until(lambda: op.target.count > 0, "the target's report")
        assert op.transition(Transition.TRANSITION_CONFIGURE) and op.transition(Transition.TRANSITION_ACTIVATE)
        op.spin_until(lambda: op.target.int_value("armed_commands") > 200 and len(held) > 200,
                      "armed commands at the target and held voltages")
        trips = op.target.int_value("watchdog_trips")
        paused_from = len(held)
        op.command = None                               # the controller pauses
        began = time.monotonic()
        op.spin_until(lambda: time.monotonic() > began + PAUSE, "the pause")
        op.command = [4.0, 4.0, 4.0, 4.0]
        resumed_from = len(held)
        op.spin_until(lambda: len(held) > resumed_from + 200, "held voltages after the pause")
        op.fresh_status(op.target)
        op.fresh_status(op.plant)
        assert op.target.int_value("watchdog_trips") > trips          # the target did go safe
        assert op.plant.value("fault") == "-" and op.plant.value("lifecycle_state") == "active"
    finally:
        stop(procs)
    before, during, after = held[:paused_from], held[paused_from:resumed_from], held[-100:]
    print(f"held voltages: {sum(n for _, n, _ in during)} NaN of {len(during)} during the pause")
    assert not any(n for _, n, _ in before[-100:]) and all(v == 4.0 for _, _, v in before[-100:])
    assert sum(n for _, n, _ in during) >= round((PAUSE - TARGET_WATCHDOG) * 1e3 / 2)   # most of the safe span
    assert not any(n for _, n, _ in after) and all(v == 4.0 for _, _, v in after)
