"""The rig emulator over real loopback UDP against the host's session core (no ROS)."""

import threading
import time

import numpy as np
from hb_common.testing import wait_until
from hb_core.param_spec import defaults
from hb_plant.hardware_config import HARDWARE_PLANT_PARAMETERS, RIG_EMULATOR_PARAMETERS
from hb_plant.io_layout import Command, LinkKey, encode_command
from hb_plant.io_link import UdpEndpoint
from hb_plant.link_key import load_link_key, write_link_key
from hb_plant.rig_emulator import FaultSettings, emulator_from_parameters
from hb_plant.target_session import TargetSession

TIMEOUT = 20.0


class Rig:
    """Emulator thread + host session on ephemeral loopback ports; the test plays the host loop."""

    def __init__(self, host_overrides=None, **emulator_overrides):
        host_overrides = host_overrides or {}
        p = defaults(RIG_EMULATOR_PARAMETERS, **emulator_overrides)
        self.host = UdpEndpoint(("127.0.0.1", 0), ("127.0.0.1", 0))
        self.emulator = emulator_from_parameters(p, local=("127.0.0.1", 0), host=self.host.address)
        self.host.peer = self.emulator.endpoint.address
        self.host_parameters = defaults(HARDWARE_PLANT_PARAMETERS, target_address="127.0.0.1",
                                        target_source_port=self.emulator.endpoint.address[1], **host_overrides)
        self.session = TargetSession(self.host_parameters)
        self.thread = threading.Thread(target=self.emulator.run, daemon=True)
        self.thread.start()
        self.samples = []

    def serve(self, n, answer=True, command=None):
        """Receive until ``n`` more samples are accepted, answering each (and, while the link is not up,
        every datagram: the node's safe datagrams, which carry the v2 handshake)."""
        want = len(self.samples) + n
        wait_until(lambda: len(self.samples) >= want, f"{n} accepted samples", timeout=TIMEOUT,
                   between=lambda: self._take_one(answer, command),
                   seen=lambda: f"{n - want + len(self.samples)} accepted")

    def _take_one(self, answer, command):
        """One datagram (or 0.05 s without) through the host's session, as the node's I/O loop does."""
        r = self.host.receive(0.05)
        now = time.monotonic_ns()
        if r is None:
            return
        s = self.session.on_datagram(*r, now)
        if s is None:
            if answer and not self.session.link.up(now):     # as the node: keep the target fed while silent
                self.host.send(self.session.command_datagram(now))
            return
        self.samples.append(s)
        if command is not None:
            self.session.gate.command(command(s), now)
        if answer:
            self.host.send(self.session.command_datagram(time.monotonic_ns()))

    def command_now(self, voltage: float) -> None:
        """Send an armed command of ``voltage`` on every valve now, outside ``serve``."""
        now = time.monotonic_ns()
        self.session.gate.command(np.full(4, voltage), now)
        self.host.send(self.session.command_datagram(now))

    def drain(self, n):
        """Receive ``n`` datagrams without answering (the host silent for n periods)."""
        got = 0

        def one_more():
            nonlocal got
            got += self.host.receive(0.05) is not None
            return got >= n
        wait_until(one_more, f"{n} datagrams from the target", timeout=TIMEOUT, seen=lambda: f"{got} received")

    def close(self):
        self.emulator.stop()
        self.thread.join(timeout=2.0)
        self.host.close()


def test_emulator_serves_calibrated_samples_and_applies_armed_commands():
    rig = Rig()
    try:
        rig.serve(20)
        assert np.allclose(rig.samples[-1].pressure, 1.5e6, rtol=1e-9)     # at rest: bias pressure
        assert np.allclose(rig.samples[-1].state, 0.0, atol=1e-12)
        rig.session.gate.arm()
        # push recess 3 (towards +x) up: the shaft must move towards +x
        rig.serve(100, command=lambda s: np.array([2.0, 3.03, 4.0, 3.03]))
        assert rig.samples[-1].state[0] > 1e-7
        assert rig.samples[-1].state[1] > 0.0                               # estimated velocity follows
        s = rig.emulator.summary()
        assert s["armed_commands"] > 50 and s["command_voltage_max"] == 4.0 and s["latency_p50_us"] > 0
    finally:
        rig.close()


def record_steps(emulator, applied: dict, then=lambda: None) -> None:
    """Spy on the emulated rig's steps: ``applied[step index]`` = the voltages it was given, ``then()`` before each."""
    step = emulator.sim.step

    def step_recorded(voltage):
        applied[emulator.sim.step_index] = np.array(voltage)
        then()
        step(voltage)

    emulator.sim.step = step_recorded


def test_a_command_that_arrives_while_the_target_samples_acts_from_that_sample():
    """The latch is at the measurement's send: the host, seeing only its arrival, credits the sample with every
    command sent before then (hb_plant.sent_commands), so one that came while the target sampled must act from
    that sample, not a sample later."""
    rig = Rig()
    applied: dict[int, np.ndarray] = {}
    fired: list[int] = []
    try:
        rig.session.gate.arm()
        rig.serve(30, command=lambda s: np.full(4, 3.0))
        emulator, sample_channels = rig.emulator, rig.emulator._channels

        def channels_then_command():        # a spy: the host's command lands while the target samples
            raw = sample_channels()
            if not fired:
                rig.command_now(3.5)
                fired.append(emulator.sim.step_index)
            return raw

        record_steps(emulator, applied)
        emulator._channels = channels_then_command
        wait_until(lambda: fired and fired[0] + 1 in applied, "the step after the command", timeout=TIMEOUT)
        assert np.all(applied[fired[0]] == 3.5), (fired, applied)
    finally:
        rig.close()


def test_a_command_that_arrives_while_the_target_builds_its_measurement_acts_from_that_sample():
    """The latch is the send, by the kernel's arrival stamps: a command that reached the target after it last took
    its socket but before its measurement left acts from that sample (the host credits it so), however long the
    target took to build the datagram; one that arrives after the send acts from the next sample."""
    # the host reads nothing while the spies send: its link and command timeouts must outlast a slow cycle
    rig = Rig(host_overrides={"link_timeout": 1.0, "command_timeout": 1.0}, command_timeout=1.0)
    applied: dict[int, np.ndarray] = {}
    fired: list[int] = []
    try:
        rig.session.gate.arm()
        rig.serve(30, command=lambda s: np.full(4, 3.0))
        emulator, raw_sample = rig.emulator, rig.emulator._raw_sample

        def after_the_send():               # in the step, after the latch: from the next sample
            if len(fired) == 1:
                rig.command_now(3.25)
                fired.append(emulator.sim.step_index)

        def command_while_building(raw):    # a spy: the host's command lands as the target packs the datagram
            if not fired:
                rig.command_now(3.5)
                fired.append(emulator.sim.step_index)
            return raw_sample(raw)

        record_steps(emulator, applied, then=after_the_send)
        emulator._raw_sample = command_while_building
        wait_until(lambda: len(fired) == 2 and fired[1] + 1 in applied, "the step after the commands",
                   timeout=TIMEOUT)
        assert fired[0] == fired[1], fired
        assert np.all(applied[fired[0]] == 3.5) and np.all(applied[fired[0] + 1] == 3.25), (fired, applied)
        assert emulator.summary()["latched_while_sending"] >= 1
    finally:
        rig.close()


def test_injected_faults_are_seen_by_the_host_filter():
    rig = Rig()
    try:
        rig.serve(10)
        f = rig.session.filter
        rig.emulator.set_fault(FaultSettings("corrupt", probability=0.5))
        rig.serve(20)
        assert f.rejected["bad layout"] > 0
        rig.emulator.set_fault(FaultSettings("duplicate"))
        rig.serve(20)
        assert f.rejected["stale sequence"] >= 19
        lost = f.lost
        rig.emulator.set_fault(FaultSettings("drop", probability=0.5))
        rig.serve(20)
        assert f.lost > lost
        rig.emulator.set_fault(FaultSettings("stuck", channel=2))
        rig.session.gate.arm()
        rig.serve(50, command=lambda s: np.array([3.5, 3.03, 3.03, 3.03]))
        p1 = [s.pressure[0] for s in rig.samples[-40:]]     # (the first few were in flight before the fault)
        p2 = [s.pressure[1] for s in rig.samples[-40:]]
        assert len(set(p1)) == 1 and len(set(p2)) > 1                       # pressure 1 stuck, 2 moves
        rig.emulator.set_fault(FaultSettings("delay", delay=0.003))
        rig.serve(20)
        assert rig.emulator.summary()["latency_p99_us"] > 3000
        rig.emulator.set_fault(FaultSettings("stop"))
        # what was sent before the stop drains; then nothing comes
        wait_until(lambda: rig.host.receive(0.05) is None, "the target to fall silent", timeout=TIMEOUT)
        assert rig.host.receive(0.1) is None
    finally:
        rig.close()


def test_target_watchdog_falls_back_to_safe_voltages():
    rig = Rig()
    try:
        rig.session.gate.arm()
        rig.serve(30, command=lambda s: np.array([4.0, 4.0, 4.0, 4.0]))
        rig.serve(40, answer=False)                     # the host stops answering
        assert rig.emulator.summary()["watchdog_trips"] == 1
        assert np.allclose(rig.emulator._held, rig.emulator.safe_voltage)
    finally:
        rig.close()


def test_target_takes_up_a_restarted_host_after_its_watchdog_and_refuses_stale_answers():
    rig = Rig()
    try:
        rig.session.gate.arm()
        rig.serve(30, command=lambda s: np.array([4.0, 4.0, 4.0, 4.0]))
        # the host restarts: a new session counts its commands from 1 again (older than the target's last)
        rig.session = TargetSession(rig.host_parameters)
        rig.serve(40, answer=False)                     # silent for longer than the target's 20 ms watchdog
        rejected = rig.emulator.commands.rejected_total
        armed = rig.emulator.summary()["armed_commands"]
        rig.session.gate.arm()
        rig.serve(30, command=lambda s: np.array([3.5, 3.5, 3.5, 3.5]))
        s = rig.emulator.summary()
        assert rig.emulator.commands.rejected_total == rejected      # sequence 1.. taken up, nothing refused
        assert s["command_voltage_max"] == 4.0 and s["armed_commands"] > armed      # the new host drives
        # an armed command answering a sample 100 periods back is applied as disarmed
        # (numbered a few ahead of the last accepted: within the target's sequence window)
        stale = encode_command(Command(sequence=rig.emulator.commands.last_sequence + 5,
                                       answers=(rig.samples[-1].sequence - 100) % 2**32,
                                       voltage=np.full(4, 5.0), armed=True))
        rig.host.send(stale)
        wait_until(lambda: rig.emulator.summary()["stale_answers"] > 0, "the target to see the stale command",
                   between=lambda: rig.serve(1, answer=False), timeout=TIMEOUT)
        assert not np.allclose(rig.emulator._held, 5.0)
    finally:
        rig.close()


def test_layout_2_forged_replayed_and_wrong_key_commands_change_nothing_at_the_target(tmp_path):
    key_file = tmp_path / "rig.key"
    write_link_key(key_file)
    v2 = {"link_layout_version": 2, "link_key_file": str(key_file)}
    rig = Rig(host_overrides=v2, **v2)
    try:
        rig.serve(20)                                     # handshake, then samples accepted
        assert rig.session.filter.handshakes >= 1 and rig.session.filter.rejected_total == 0
        rig.session.gate.arm()
        recorded = []
        rig.serve(60, command=lambda s: np.array([4.0, 4.0, 4.0, 4.0]))
        first = rig.emulator.summary()
        assert first["armed_commands"] >= 10 and first["command_voltage_max"] == 4.0
        # the host restarts: its new connection's commands are taken, the old one's are replays
        old = rig.session
        recorded = [old.command_datagram(time.monotonic_ns()) for _ in range(3)]   # what an attacker recorded
        rig.session = TargetSession(rig.host_parameters)
        rig.drain(40)                                     # longer than the target's watchdog: safe, rebind allowed
        rig.serve(10)                                     # the new connection's handshake, then its samples
        rig.session.gate.arm()
        rig.serve(40, command=lambda s: np.array([3.5, 3.5, 3.5, 3.5]))
        before = rig.emulator.summary()
        assert before["armed_commands"] > first["armed_commands"]        # the new connection drives the valves
        key = load_link_key(key_file)
        latest = rig.samples[-1].sequence
        forged = bytearray(encode_command(Command(sequence=2**31, answers=latest, voltage=np.full(4, 9.0),
                                                  armed=True, sender_nonce=rig.session.binding.own,
                                                  peer_nonce=rig.session.binding.echo), key))
        forged[20] ^= 0x40                                # tampered voltage
        other_key = encode_command(Command(sequence=2**31, answers=latest, voltage=np.full(4, 9.0), armed=True,
                                           sender_nonce=rig.session.binding.own, peer_nonce=rig.session.binding.echo),
                                   LinkKey(b"not this rig's key at all"))
        for data in [*recorded, bytes(forged), other_key]:
            rig.host.send(data)
        rejected = rig.emulator.commands.rejected
        wait_until(lambda: rejected["replayed"] >= 3 and rejected["unauthenticated"] >= 2,
                   "the target to refuse the 3 replayed and 2 unauthenticated commands", timeout=TIMEOUT,
                   between=lambda: rig.serve(1, command=lambda s: np.array([3.5, 3.5, 3.5, 3.5])),
                   seen=lambda: dict(rejected))
        rig.serve(10, command=lambda s: np.array([3.5, 3.5, 3.5, 3.5]))
        after = rig.emulator.summary()
        assert after["command_voltage_max"] == before["command_voltage_max"] == 4.0     # 9 V never taken
        assert after["armed_commands"] > before["armed_commands"]                     # the real host still does
    finally:
        rig.close()
