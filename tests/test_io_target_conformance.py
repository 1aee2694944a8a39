"""hardware_plant against a target built from docs/io_target_protocol.md alone.

The datagram layouts are parsed out of the document's tables (not taken from
``hb_plant.io_layout``), so the test fails if the document and the node disagree: the
target here packs measurements and unpacks commands from those tables, with zlib's
CRC-32 as the document specifies, and checks what the document promises the host does.
"""

from __future__ import annotations

import itertools
import hashlib
import hmac
import math
import re
import socket
import struct
import threading
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml
from hb_bringup.config_files import config_dir
from hb_common import messages, qos, topics
from hb_common.testing import DiagnosticsProbe
from hb_experiments.graph_hardware import lifecycle_transition
from hb_experiments.processes import NodeProcess, ros_args
from hb_plant.io_link import free_udp_ports
from hb_msgs.msg import BearingLoad, ShaftState, ValveVoltage
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState

pytestmark = pytest.mark.graph     # starts node processes over DDS

DOC = Path(__file__).resolve().parent.parent / "docs" / "io_target_protocol.md"
TYPES = {"char[4]": "4s", "uint16": "H", "uint32": "I", "uint64": "Q", "double[2]": "2d", "double[4]": "4d"}
PERIOD = 1.0e-3
LINK_TIMEOUT = 0.5          # generous: a stalled test thread on a loaded machine is not what is tested here
SAFE_VOLTAGE_DOC = 3.028826  # the document's worked value for Eq. 12 and P_0 = 15 bar
RAW_DISPLACEMENT = (0.25, -1.5)
RAW_PRESSURE = (3.0, 3.0, 3.0, 3.0)
RAW_LOAD = (0.8, 0.6)


def doc_layout(name: str) -> tuple[struct.Struct, list[str]]:
    """The struct and field names of the document's table ``<!-- layout:name -->``; offsets checked."""
    table = re.search(rf"<!-- layout:{name} -->\n(.*?)<!-- /layout -->", DOC.read_text(), re.S).group(1)
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in table.splitlines()[2:]]
    fmt, fields = "<", []
    for offset, kind, field in rows:
        assert struct.calcsize(fmt) == int(offset), f"{name}: {field} at {offset}, packed at {struct.calcsize(fmt)}"
        fmt += TYPES[kind]
        fields.append(field)
    return struct.Struct(fmt), fields


MEASUREMENT, _ = doc_layout("measurement")
COMMAND, _ = doc_layout("command")


def doc_v2_trailer() -> tuple[int, int, int]:
    """(offset in a measurement, offset in a command, tag length) of the v2 trailer, from the document."""
    table = re.search(r"<!-- layout:v2-trailer -->\n(.*?)<!-- /layout -->", DOC.read_text(), re.S).group(1)
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in table.splitlines()[2:]]
    (m0, c0), kinds = (int(x) for x in rows[0][0].split("/")), [r[1] for r in rows]
    assert kinds == ["uint64", "uint64", "uint8[16]"], kinds
    return m0, c0, 16


V2_MEASUREMENT_AT, V2_COMMAND_AT, TAG = doc_v2_trailer()


def measurement(seq: int, flags: int = 0x1, v2: tuple[bytes, int, int] | None = None) -> bytes:
    """v1, or with ``v2`` = (key, sender nonce, peer nonce) the authenticated layout."""
    body = MEASUREMENT.pack(b"HBM1", 1 if v2 is None else 2, flags, seq % 2**32, seq * round(PERIOD * 1e9),
                            *RAW_DISPLACEMENT, *RAW_PRESSURE, *RAW_LOAD, 0)[:-4]
    if v2 is None:
        return body + struct.pack("<I", zlib.crc32(body))
    key, sender, peer = v2
    assert len(body) == V2_MEASUREMENT_AT
    signed = body + struct.pack("<QQ", sender, peer)
    return signed + hmac.new(key, signed, hashlib.sha256).digest()[:TAG]


def command(data: bytes, key: bytes | None = None) -> dict:
    if key is None:
        assert len(data) == COMMAND.size
        magic, version, flags, seq, answers, v1, v2, v3, v4, reserved, crc = COMMAND.unpack(data)
        assert crc == zlib.crc32(data[:-4]), "command CRC-32 is not zlib's over the bytes before it"
        nonces = (0, 0)
    else:
        assert len(data) == V2_COMMAND_AT + 16 + TAG
        assert data[-TAG:] == hmac.new(key, data[:-TAG], hashlib.sha256).digest()[:TAG], "command HMAC tag"
        magic, version, flags, seq, answers, v1, v2, v3, v4, reserved = struct.unpack_from(
            COMMAND.format[:-1], data)
        nonces = struct.unpack_from("<QQ", data, V2_COMMAND_AT)
    return {"magic": magic, "version": version, "flags": flags, "sequence": seq, "answers": answers,
            "voltage": (v1, v2, v3, v4), "reserved": reserved, "sender_nonce": nonces[0], "peer_nonce": nonces[1]}


TARGET_TIMEOUT = 0.02      # the target's watchdog (the document's default)


class DocTarget:
    """A free-running 1 kHz target: sends measurements, records every command (with its arrival time).

    As the document's target: an accepted armed command latches the host's voltages, a disarmed one or
    ``TARGET_TIMEOUT`` without an accepted command the safe ones; measurement flag bit 1 says which
    (``never_apply``: a faulty target that keeps it clear whatever the host sends).
    """

    def __init__(self, key: bytes | None = None) -> None:
        self.key = key
        self.nonce = 0x5EED_0000_0000_0001      # the target's connection nonce (v2)
        self.echo = 0                            # the host's nonce as last seen (v2)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.port = self.sock.getsockname()[1]
        self.host: tuple[str, int] | None = None
        self.sequence = 1000                    # any start is allowed
        self.sending = threading.Event()
        self.stop = threading.Event()
        self.commands: list[dict] = []
        self.sent: dict[int, int] = {}          # sequence -> send time (steady, ns)
        self.applying = False                   # the host's voltages latched (flag bit 1)
        self.never_apply = False
        self.last_command_ns = 0
        self.last_applying_sent_ns = 0          # when the last measurement with flag bit 1 went out
        self.lock = threading.Lock()
        self.threads = [threading.Thread(target=self._send, daemon=True),
                        threading.Thread(target=self._receive, daemon=True)]

    def start(self, host: tuple[str, int]) -> None:
        self.host = host
        self.sending.set()
        for t in self.threads:
            t.start()

    def send_now(self, data: bytes) -> None:
        self.sock.sendto(data, self.host)

    def _send(self) -> None:
        next_t = time.monotonic()
        while not self.stop.is_set():
            next_t += PERIOD
            time.sleep(max(0.0, next_t - time.monotonic()))
            with self.lock:
                seq = self.sequence
                self.sequence += 1              # every sample period consumes a number, sent or not
                now = time.monotonic_ns()
                if now - self.last_command_ns > TARGET_TIMEOUT * 1e9:
                    self.applying = False       # the watchdog
                if not self.sending.is_set():
                    continue
                self.sent[seq % 2**32] = now
                flags = 0x1 | (0x2 if self.applying else 0)
                if self.applying:
                    self.last_applying_sent_ns = now
            self.send_now(self.measurement(seq, flags))

    def measurement(self, seq: int, flags: int = 0x1) -> bytes:
        return measurement(seq, flags, None if self.key is None else (self.key, self.nonce, self.echo))

    def _receive(self) -> None:
        while not self.stop.is_set():
            try:
                data, _ = self.sock.recvfrom(2048)
            except socket.timeout:
                continue
            c = command(data, self.key)
            if self.key is not None and c["peer_nonce"] in (0, self.nonce):
                self.echo = c["sender_nonce"]       # the document's handshake: answer the host's nonce
            c["arrived_ns"] = time.monotonic_ns()
            with self.lock:
                self.commands.append(c)
                if self.key is None or c["peer_nonce"] == self.nonce:      # accepted (this connection)
                    self.applying = c["flags"] == 1 and not self.never_apply
                    self.last_command_ns = c["arrived_ns"]

    def snapshot(self) -> list[dict]:
        with self.lock:
            return list(self.commands)

    def close(self) -> None:
        self.stop.set()
        for t in self.threads:
            t.join(timeout=2.0)
        self.sock.close()



NO_CONTROLLER = {"loop_health_gate": False}
"""The test is the target and sends the valve commands itself: there is no designed controller behind the host
whose tolerated delay the loop-health gate could check (tests/test_loop_health_gate.py runs it with one)."""


def test_hardware_plant_speaks_the_documented_protocol(tmp_path, probe):
    hw = yaml.safe_load((config_dir() / "hardware.yaml").read_text())["hardware_plant"]["ros__parameters"]
    target, host_port = DocTarget(), free_udp_ports(1)[0]
    overrides = tmp_path / "link.yaml"
    overrides.write_text(yaml.safe_dump({"hardware_plant": {"ros__parameters": {
        "local_port": host_port, "target_port": target.port, "target_source_port": target.port,
        "link_timeout": LINK_TIMEOUT, "command_timeout": 0.05, **NO_CONTROLLER}}}))
    files = [config_dir() / "rig.yaml", config_dir() / "hardware.yaml", overrides]
    plant = NodeProcess("hb_plant", "hardware_plant", ros_args(files), log_path=tmp_path / "hardware_plant.log")
    node = probe.node
    host = DiagnosticsProbe(node).of("/hardware_plant")
    states: list[ShaftState] = []
    loads: list[BearingLoad] = []
    node.create_subscription(ShaftState, topics.STATE, states.append, qos.RIG_DATA)
    node.create_subscription(BearingLoad, topics.LOAD, loads.append, qos.RIG_DATA)
    valve = node.create_publisher(ValveVoltage, topics.VOLTAGE_COMMAND, qos.RIG_DATA)
    lifecycle = node.create_client(ChangeState, "/hardware_plant/change_state")
    lifecycle_state = node.create_client(GetState, "/hardware_plant/get_state")

    def transition(tid: int) -> bool:
        return lifecycle_transition(lambda done, what: probe.spin_until(done, what, plant), lifecycle,
                                    lifecycle_state, tid, "change_state")

    plant.start()
    try:
        target.start(("127.0.0.1", host_port))
        assert transition(Transition.TRANSITION_CONFIGURE)
        probe.spin_until(lambda: len(states) > 50 and len(target.snapshot()) > 50, "samples and commands", plant)

        # configured: disarmed commands carrying the documented safe voltage, numbered from 1
        sent = target.snapshot()
        assert all(c["magic"] == b"HBC1" and c["version"] == 1 and c["reserved"] == 0 for c in sent)
        assert all(c["flags"] == 0 for c in sent)
        assert np.allclose([c["voltage"] for c in sent], SAFE_VOLTAGE_DOC, atol=1e-6)
        assert [c["sequence"] for c in sent] == list(range(1, len(sent) + 1))
        # a disarmed command sent before the host accepted a measurement answers 0 (documented); then the newest
        first = next(i for i, c in enumerate(sent) if c["answers"] != 0)
        assert all(c["answers"] == 0 for c in sent[:first]) and all(c["answers"] in target.sent for c in sent[first:])

        # channels: SI = gain x raw + offset; the load cell carries the load vector W (cos, sin)
        s = states[-1]
        assert np.allclose(s.displacement, np.multiply(hw["displacement_gain"], RAW_DISPLACEMENT))
        w = np.multiply(hw["load_gain"], RAW_LOAD)
        assert math.isclose(loads[-1].magnitude, math.hypot(*w))
        assert math.isclose(loads[-1].angle, math.atan2(w[1], w[0]))

        # an undefined flag bit: dropped and counted as a bad layout
        with target.lock:
            seq = target.sequence
            target.sequence += 1
        target.send_now(target.measurement(seq, flags=0x1 | 0x8))
        probe.spin_until(lambda: host.int_value("rejected_bad_layout", 0) >= 1, "the rejection", plant,
                         seen=lambda: host)

        # active: a command answering a fresh sample goes out armed at once; one answering an old sample never
        assert transition(Transition.TRANSITION_ACTIVATE)
        old_stamp = messages.stamp_to_ns(states[-1].header.stamp)
        probe.spin_until(lambda: len(states) > 0 and messages.stamp_to_ns(states[-1].header.stamp) > old_stamp
                         + 120_000_000, "120 ms of newer samples", plant)
        valve.publish(messages.voltage_msg(old_stamp, np.full(4, 7.0)))
        probe.spin_until(lambda: host.int_value("commands_refused_stale_sample", 0)
                         + host.int_value("commands_refused_out_of_order", 0) >= 1, "the refusal", plant,
                         seen=lambda: host)
        for _ in range(200):
            fresh = messages.stamp_to_ns(states[-1].header.stamp)
            valve.publish(messages.voltage_msg(fresh, np.full(4, 4.0)))
            probe.executor.spin_once(timeout_sec=0.005)
        probe.spin_until(lambda: sum(c["flags"] == 1 for c in target.snapshot()) > 20, "armed commands", plant)
        armed = [c for c in target.snapshot() if c["flags"] == 1]
        assert all(c["voltage"] == (4.0, 4.0, 4.0, 4.0) for c in armed)       # never the 7 V of the old sample
        answered = [c["answers"] for c in armed]
        assert all(b != a and (b - a) % 2**32 < 2**31 for a, b in itertools.pairwise(answered))   # strictly newer

        # link loss and resynchronisation: silence, then a target that restarted at sequence 0
        target.sending.clear()
        probe.spin_until(lambda: host.value("lifecycle_state") == "inactive" and host.flag("link_up") is False,
                         "the link loss", plant, seen=lambda: host)
        with target.lock:
            target.sequence = 0
        before = len(states)
        target.sending.set()
        probe.spin_until(lambda: len(states) > before + 50 and host.flag("link_up"), "samples after the restart",
                         plant, seen=lambda: host)
        assert all(c["flags"] == 0 for c in target.snapshot()[-20:])         # inactive: disarmed again
    finally:
        target.close()
        plant.stop()


COMMAND_TIMEOUT = 0.05
FAULT_ALLOWANCE = 0.25
"""s beyond command_timeout the test allows for the trip: the document's two periods, plus the scheduling delay
of a loaded 2-core test machine (a probe that stalls past command_timeout also restarts the host's armed run)"""


def test_hardware_plant_speaks_the_documented_authenticated_layout(tmp_path, probe):
    """Layout 2 from the document: the handshake, tags on every command, the order of the checks, forged,
    replayed and far-ahead datagrams refused without disturbing the genuine target, and a target whose
    flag bit 1 stays clear while the host is armed tripping the host."""
    key_file = tmp_path / "rig.key"
    key_file.write_text("00112233445566778899aabbccddeeff" * 2 + "\n")
    key_file.chmod(0o600)
    key = bytes.fromhex(key_file.read_text().strip())
    target, host_port = DocTarget(key), free_udp_ports(1)[0]
    overrides = tmp_path / "link.yaml"
    overrides.write_text(yaml.safe_dump({"hardware_plant": {"ros__parameters": {
        "local_port": host_port, "target_port": target.port, "target_source_port": target.port,
        "link_timeout": LINK_TIMEOUT, "link_layout_version": 2, "link_key_file": str(key_file),
        "command_timeout": COMMAND_TIMEOUT, "max_sample_age_periods": 40.0, **NO_CONTROLLER}}}))
    files = [config_dir() / "rig.yaml", config_dir() / "hardware.yaml", overrides]
    plant = NodeProcess("hb_plant", "hardware_plant", ros_args(files), log_path=tmp_path / "hardware_plant.log")
    host = DiagnosticsProbe(probe.node).of("/hardware_plant")
    states: list[ShaftState] = []
    probe.node.create_subscription(ShaftState, topics.STATE, states.append, qos.RIG_DATA)
    valve = probe.node.create_publisher(ValveVoltage, topics.VOLTAGE_COMMAND, qos.RIG_DATA)
    lifecycle = probe.node.create_client(ChangeState, "/hardware_plant/change_state")
    lifecycle_state = probe.node.create_client(GetState, "/hardware_plant/get_state")

    def transition(tid: int) -> bool:
        return lifecycle_transition(lambda done, what: probe.spin_until(done, what, plant), lifecycle,
                                    lifecycle_state, tid, "change_state")

    answered = [0]

    def drive_until(done, what: str) -> None:
        """The controller's part: a valve command answering each new sample, until ``done()``."""
        def answer_then_done() -> bool:
            stamp = messages.stamp_to_ns(states[-1].header.stamp) if states else 0
            if stamp > answered[0]:
                valve.publish(messages.voltage_msg(stamp, np.full(4, 4.0)))
                answered[0] = stamp
            return done()
        probe.spin_until(answer_then_done, what, plant, turn=0.001, seen=lambda: host)

    def counts(*keys: str) -> tuple[int, ...]:
        return tuple(host.int_value(k, 0) for k in keys)

    def next_sequences(n: int) -> int:
        with target.lock:
            seq = target.sequence
            target.sequence += n
        return seq

    plant.start()
    try:
        target.start(("127.0.0.1", host_port))
        assert transition(Transition.TRANSITION_CONFIGURE)
        probe.spin_until(lambda: len(states) > 50, "samples after the handshake", plant)
        sent = target.snapshot()
        assert all(c["version"] == 2 for c in sent)                 # every tag verified in command()
        host_nonce = sent[-1]["sender_nonce"]
        assert host_nonce != 0 and {c["sender_nonce"] for c in sent} == {host_nonce}
        assert sent[-1]["peer_nonce"] == target.nonce               # the host answers the target's connection
        # a report from before the first sample says "-" (no flags seen yet): wait for one that has seen them
        probe.spin_until(lambda: host.int_value("handshakes", 0) >= 1 and host.value("target_applying", "-") != "-",
                         "the handshake and the target's flags on /diagnostics", plant)
        assert host.int_value("link_layout_version") == 2
        assert host.value("target_applying") == "False"             # configured: the target applies its own

        # the order of the checks: tag before nonces, flags before nonces, nonces before the sequence
        seq = next_sequences(1)
        foreign = host_nonce ^ 1
        target.send_now(measurement(seq, v2=(b"k" * 32, target.nonce, foreign)))        # forged and foreign
        target.send_now(measurement(seq, flags=0x1 | 0x8, v2=(key, target.nonce, foreign)))   # bad flag, foreign
        target.send_now(measurement(seq, flags=0x1 | 0x8, v2=(key, target.nonce, 0)))   # bad flag, handshake
        target.send_now(measurement(seq - 500, v2=(key, target.nonce, foreign)))        # foreign and stale
        target.send_now(measurement(seq, v2=(key, 0, host_nonce)))                       # sender nonce 0
        keys = ("rejected_unauthenticated", "rejected_bad_layout", "rejected_replayed", "rejected_stale_sequence",
                "rejected_handshake_while_bound")
        probe.spin_until(lambda: sum(counts(*keys)) >= 5, "the five refusals", plant, seen=lambda: host)
        assert counts(*keys) == (1, 3, 1, 0, 0)
        assert host.flag("link_up") and host.int_value("handshakes") >= 1

        # armed, the target applying (flag bit 1): armed commands with the target's nonce
        assert transition(Transition.TRANSITION_ACTIVATE)
        drive_until(lambda: host.value("target_applying") == "True" and host.flag("armed"),
                    "the host to see the target apply its voltages")
        handshakes = host.int_value("handshakes")

        # replayed handshakes while bound: this target's first contact, and another target connection's
        first = len(target.snapshot())
        for k in range(100):
            target.send_now(measurement(1000 + k, v2=(key, target.nonce if k % 2 else 0x0DD0_0000_0000_0001, 0)))
        drive_until(lambda: counts("rejected_handshake_while_bound")[0] >= 100, "the handshakes to be counted")
        drive_until(lambda: sum(c["flags"] == 1 for c in target.snapshot()[first:]) > 50, "armed commands")
        after = target.snapshot()[first:]
        assert {c["peer_nonce"] for c in after} == {target.nonce}            # never the replayed nonce
        assert host.int_value("handshakes") == handshakes and host.value("lifecycle_state") == "active"
        assert host.value("target_applying") == "True"

        # a valid datagram 2^30 ahead: refused, counted, and the genuine stream goes on being accepted
        target.send_now(measurement(next_sequences(1) + 2**30, v2=(key, target.nonce, host_nonce)))
        drive_until(lambda: counts("rejected_sequence_jump")[0] >= 1, "the jump to be counted")
        samples = host.int_value("samples")
        fresh = host.fresh()        # a new report; driving on, so that the host stays armed into the next part
        drive_until(lambda: fresh() and host.int_value("samples") > samples + 100
                    and host.value("target_applying") == "True", "genuine samples after the jump")
        assert counts("rejected_stale_sequence", "rejected_sequence_jump") == (0, 1)
        assert host.flag("link_up") and host.value("lifecycle_state") == "active"

        # a target that stops applying the host's voltages (flag bit 1 clear) while the host is armed: a trip
        with target.lock:
            target.never_apply = True
        drive_until(lambda: host.value("lifecycle_state") == "inactive", "the host to trip")
        probe.spin_until(host.fresh(), "a new /diagnostics report", plant)
        assert host.level == 2 and "flag bit 1" in host.value("fault") and "flag bit 1" in host.message
        assert host.flag("armed") is False and host.flag("link_up")
        with target.lock:
            applied_sent = target.last_applying_sent_ns
            commands = list(target.commands)
        last_armed = max(i for i, c in enumerate(commands) if c["flags"] == 1)
        tripped = commands[last_armed + 1]["arrived_ns"]           # the first of the disarmed ones since
        # (armed, ms since the last measurement saying "applying") where the commands changed: the trip's timing
        runs = [(c["flags"], round((c["arrived_ns"] - applied_sent) / 1e6, 1)) for c in commands
                if c["arrived_ns"] > applied_sent]
        runs = [r for i, r in enumerate(runs) if i == 0 or r[0] != runs[i - 1][0]]
        assert COMMAND_TIMEOUT <= (tripped - applied_sent) / 1e9 <= COMMAND_TIMEOUT + FAULT_ALLOWANCE, (
            host.value("fault"), runs)
        print(f"target not applying -> first disarmed command at the target: {(tripped - applied_sent) / 1e6:.1f} ms "
              f"after the last measurement saying it applied (command_timeout {COMMAND_TIMEOUT * 1e3:g} ms)")
    finally:
        target.close()
        plant.stop()
