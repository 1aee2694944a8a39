"""The rig on two hosts: the plant computer and the control computer, as two network namespaces.

The test makes two network namespaces joined by a veth pair (addresses only inside them, as
root) and runs the plant (sim_plant; or the emulated I/O target and hardware_plant) in one,
controller, valve driver and the runner's recorder in the other (tests/two_hosts_runner.py).
DDS finds its way the ROS way: ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (multicast discovery on
the rig network), with Fast DDS's shared-memory transport off (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``:
both namespaces share /dev/shm, and data must cross the link as it would between two machines).
Where namespaces cannot be made (no root, no ``ip``), the tests are skipped saying so;
docs/hardware.md gives the manual procedure for two real machines.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import step_load_files
from hb_experiments.fault_run import LINK_PULLED
from mcap_reading import mcap_messages

pytestmark = pytest.mark.graph     # starts node processes over DDS

STEPS = 1000
TAG = os.getpid() % 10000
PLANT_NS, CONTROL_NS = f"hb_plant_{TAG}", f"hb_control_{TAG}"
PLANT_IF, CONTROL_IF = f"hbp{TAG}", f"hbc{TAG}"
SUBNET = "10.213.0"


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@pytest.fixture(scope="module")
def hosts():
    """Two namespaces, a veth pair between them, lo and the link up, a default route (multicast) each."""
    try:
        _ip("netns", "add", PLANT_NS)
        _ip("netns", "add", CONTROL_NS)
        _ip("link", "add", PLANT_IF, "netns", PLANT_NS, "type", "veth", "peer", "name", CONTROL_IF,
            "netns", CONTROL_NS)
    except (OSError, subprocess.CalledProcessError) as err:
        for ns in (PLANT_NS, CONTROL_NS):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        detail = err.stderr.strip() if isinstance(err, subprocess.CalledProcessError) else str(err)
        pytest.skip(f"cannot make network namespaces on this machine ({detail}); see docs/hardware.md for "
                    f"the two-machine procedure")
    try:
        for ns, dev, host in ((PLANT_NS, PLANT_IF, 1), (CONTROL_NS, CONTROL_IF, 2)):
            _ip("-n", ns, "addr", "add", f"{SUBNET}.{host}/24", "dev", dev)
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "route", "add", "default", "dev", dev)
        yield
    finally:
        for ns in (PLANT_NS, CONTROL_NS):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def _run_control_host(mode: str, out: Path) -> dict:
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    env.pop("ROS_STATIC_PEERS", None)
    proc = subprocess.run(["ip", "netns", "exec", CONTROL_NS, sys.executable,
                           str(Path(__file__).with_name("two_hosts_runner.py")), mode, str(out), PLANT_NS, PLANT_IF],
                          env=env, capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _array(msgs, field: str) -> np.ndarray:
    return np.array([list(getattr(m, field)) for m in msgs])


def _first_of_each_stamp(msgs) -> list:
    """The messages once per stamp. A lockstep step stalled for lockstep_retry_period (a sample lost while
    the hosts' readers match) is sent again, and the bag holds both copies: they must be the same message."""
    first: dict[tuple[int, int], object] = {}
    for m in msgs:
        key = (m.header.stamp.sec, m.header.stamp.nanosec)
        kept = first.setdefault(key, m)
        assert repr(kept) == repr(m), f"two different messages stamped {key}"
    return list(first.values())


def test_lockstep_across_two_hosts_equals_the_in_process_loop(hosts, tmp_path):
    got = _run_control_host("lockstep", tmp_path / "run")
    msgs = {t: _first_of_each_stamp(m) for t, m in mcap_messages(Path(got["bag"])).items()
            if t in ("/bearing/state", "/controller/pressure_command", "/valve/voltage_command")}
    ref = run_in_process(step_load_files(), STEPS)
    d, v = _array(msgs["/bearing/state"], "displacement"), _array(msgs["/bearing/state"], "velocity")
    for name, have, want in (("state", np.column_stack([d[:, 0], v[:, 0], d[:, 1], v[:, 1]]), ref.state),
                             ("pressure_command", _array(msgs["/controller/pressure_command"], "pressure"),
                              ref.pressure_command),
                             ("voltage", _array(msgs["/valve/voltage_command"], "voltage"), ref.voltage)):
        assert have.shape == want.shape, (name, have.shape, want.shape)
        assert np.abs(have - want).max() <= 1e-9 * np.abs(want).max(), name


def test_link_between_the_hosts_pulled_for_300_ms_gives_safe_valves_and_recovers(hosts, tmp_path):
    r = _run_control_host("link", tmp_path / "run")
    print(f"link pulled: {r}")
    assert 0.0 <= r["to_safe_s"] <= LINK_PULLED.bound_s, (r["to_safe_s"], LINK_PULLED.why_bound)
    assert "/valve_driver" in r["reported"]
    assert r["resumed_s"] is not None       # the control host drives the valves again
    assert r["stale_answers_after"] == 0 and r["non_finite"] == 0
