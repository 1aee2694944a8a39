"""Ctrl-C and SIGTERM end every rig process cleanly: exit status 0, no FATAL line, no traceback.

The rig runs in real time with traffic on every topic (plant, controller, valve driver,
the hardware plant configured against the emulator, a recorder), then each process gets
one signal, as ``ros2 launch`` forwards a single Ctrl-C or a service manager stops it.
"""

from __future__ import annotations

import signal

import pytest
import yaml
from hb_bringup.config_files import hardware_files
from hb_common import topics
from hb_common.testing import DiagnosticsProbe
from hb_experiments.processes import NodeProcess, ros_args
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState

pytestmark = pytest.mark.graph     # starts node processes over DDS

NODES = [("hb_plant", "sim_plant"), ("hb_controller", "sfc_controller"), ("hb_valve_driver", "valve_driver"),
         ("hb_plant", "rig_emulator"), ("hb_plant", "hardware_plant"), ("hb_bag", "bag_recorder")]


def spun_in_participant_teardown(log: str) -> bool:
    """The teardown limit's dump (``hb_common.node_main.TEARDOWN_LIMIT``) with rclpy's ``Node.destroy_node`` as the
    innermost frame of a thread: the node's own teardown was done and the middleware's never returned, the Fast DDS
    spin in participant destruction of docs/realtime.md ("Known limits"), which hbrig cannot mend."""
    if "Timeout (" not in log:
        return False
    blocks = log[log.index("Timeout ("):].split("(most recent call first):")[1:]
    innermost = [b.strip().splitlines()[0] for b in blocks if b.strip()]
    return any("rclpy/node.py" in line and "in destroy_node" in line for line in innermost)



@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_one_signal_ends_every_rig_process_with_status_0(tmp_path, probe, sig):
    extra = tmp_path / "run.yaml"
    extra.write_text(yaml.safe_dump({
        "sim_plant": {"ros__parameters": {"timing_mode": "realtime", "load_profile": "step"}},
        "bag_recorder": {"ros__parameters": {"output": str(tmp_path / "bag")}}}))
    files = [*hardware_files(tmp_path), extra]        # rig.yaml, hardware.yaml, free ports; then this run's
    procs = [NodeProcess(pkg, exe, ros_args(files), log_path=tmp_path / f"{exe}.log").start() for pkg, exe in NODES]
    recorder = DiagnosticsProbe(probe.node).of("/bag_recorder")
    lifecycle = probe.node.create_client(ChangeState, "/hardware_plant/change_state")
    try:
        probe.spin_until(lifecycle.service_is_ready, "the hardware plant's lifecycle service", procs[4])
        future = lifecycle.call_async(ChangeState.Request(transition=Transition(id=Transition.TRANSITION_CONFIGURE)))
        probe.spin_until(future.done, "configure", procs[4])
        assert future.result().success
        rig = [f"/{t}" for t in topics.RIG_TOPICS]
        probe.spin_until(lambda: all(recorder.int_value(f"count {t}", 0) > 200 for t in rig), "traffic on every topic",
                         procs[-1], seen=lambda: recorder)
    finally:
        for p in procs:
            if p.process is not None and p.process.poll() is None:
                p.process.send_signal(sig)
        codes = {p.name: p.process.wait(timeout=20) for p in procs}
        for p in procs:
            p.stop()
    logs = {exe: (tmp_path / f"{exe}.log").read_text() for _, exe in NODES}
    stuck = sorted(exe for exe, code in codes.items() if code == 1 and spun_in_participant_teardown(logs[exe]))
    assert codes == {exe: 1 if exe in stuck else 0 for _, exe in NODES}, codes
    for exe, log in logs.items():
        assert "FATAL" not in log and "Traceback" not in log, f"{exe}:\n{log[-2000:]}"
    assert (tmp_path / "bag" / "metadata.yaml").exists()      # the recorder closed its bag
    if stuck:       # everything else held; reported as the known outside defect, never as a pass
        pytest.xfail(f"{stuck}: Fast DDS spun in participant destruction and the teardown limit ended it")


def test_only_a_teardown_stuck_in_rclpy_destroy_node_counts_as_the_fast_dds_spin():
    """A dump of the limit with rclpy's destroy_node innermost, against a node stuck in its own teardown and a
    clean log."""
    head = "Timeout (0:00:10)!\nThread 0x00007f76ad4a5540 (most recent call first):\n"
    rest = '  File "/i/hb_common/node_main.py", line 145 in _spin_nodes\n'
    in_rclpy = f'{head}  File "/v/site-packages/rclpy/node.py", line 2082 in destroy_node\n{rest}'
    in_node = (f'{head}  File "/usr/lib/python3.11/threading.py", line 320 in wait\n'
               '  File "x.py", line 9 in destroy_node\n')
    assert spun_in_participant_teardown("[INFO] started\n" + in_rclpy)
    assert not spun_in_participant_teardown(in_node + rest)
    assert not spun_in_participant_teardown("[INFO] started\n[INFO] closed\n")
