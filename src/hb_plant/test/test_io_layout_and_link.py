"""The I/O target link's cores: datagram layout, filtering, calibration, velocity estimate, output gate."""

import math
import struct
import time
import zlib

import numpy as np
import pytest
from hb_core.param_spec import defaults
from hb_model.errors import ParameterError
from hb_model.valve import ValveModel
from hb_plant.calibration import calibration_from_parameters
from hb_plant.hardware_config import HARDWARE_PLANT_PARAMETERS
from hb_plant.io_layout import (COMMAND_SIZE, COMMAND_SIZE_V2, MEASUREMENT_SIZE, MEASUREMENT_SIZE_V2,
                                AuthenticationError, Command, LayoutError, LinkKey, RawMeasurement, decode_command,
                                decode_measurement, encode_command, encode_measurement, sequence_newer)
from hb_plant.io_link import DatagramFilter, LinkMonitor, PeerBinding, UdpEndpoint, sequence_window
from hb_plant.link_key import load_link_key, write_link_key
from hb_core.output_gate import OutputGate
from hb_plant.target_session import TargetSession
from hb_plant.velocity_estimate import VelocityEstimator

PEER = ("127.0.0.1", 50101)


def sample(seq=7, t_ns=123_456_789_000):
    return RawMeasurement(sequence=seq, target_time_ns=t_ns, displacement=np.array([0.25, -1.5]),
                          pressure=np.array([3.0, 2.9, 3.1, 3.05]), load=np.array([0.8, 0.6]), load_cell=True,
                          target_armed=True)


def test_measurement_round_trip_and_documented_offsets():
    m = sample()
    data = encode_measurement(m)
    assert len(data) == MEASUREMENT_SIZE == 88
    # offsets as documented (little-endian): an independent reading with struct
    assert data[:4] == b"HBM1"
    assert struct.unpack_from("<HHIQ", data, 4) == (1, 0x3, 7, 123_456_789_000)
    assert struct.unpack_from("<8d", data, 20) == (0.25, -1.5, 3.0, 2.9, 3.1, 3.05, 0.8, 0.6)
    assert struct.unpack_from("<I", data, 84)[0] == zlib.crc32(data[:84])
    back = decode_measurement(data)
    assert back.sequence == 7 and back.target_time_ns == m.target_time_ns and back.load_cell and back.target_armed
    assert np.array_equal(back.displacement, m.displacement) and np.array_equal(back.pressure, m.pressure)
    assert np.array_equal(back.load, m.load)


def test_command_round_trip_and_documented_offsets():
    c = Command(sequence=2**32 + 5, answers=9, voltage=np.array([3.0, 2.5, 0.0, 10.0]), armed=True)
    data = encode_command(c)
    assert len(data) == COMMAND_SIZE == 56
    assert data[:4] == b"HBC1" and struct.unpack_from("<HHII4dI", data, 4) == (1, 1, 5, 9, 3.0, 2.5, 0.0, 10.0, 0)
    assert struct.unpack_from("<I", data, 52)[0] == zlib.crc32(data[:52])
    back = decode_command(data)
    assert back.sequence == 5 and back.answers == 9 and back.armed and np.array_equal(back.voltage, c.voltage)


@pytest.mark.parametrize("spoil, why", [
    (lambda d: d[:-1], "bytes"),
    (lambda d: d + b"\0", "bytes"),
    (lambda d: b"XXXX" + d[4:], "magic"),
    (lambda d: d[:4] + struct.pack("<H", 2) + d[6:], "version"),
    (lambda d: d[:30] + bytes([d[30] ^ 1]) + d[31:], "CRC"),
])
def test_malformed_measurements_are_refused_naming_the_reason(spoil, why):
    with pytest.raises(LayoutError, match=why):
        decode_measurement(spoil(encode_measurement(sample())))


def test_version_change_with_a_valid_crc_is_still_refused():
    body = bytearray(encode_measurement(sample())[:84])
    body[4:6] = struct.pack("<H", 2)
    with pytest.raises(LayoutError, match="version 2"):
        decode_measurement(bytes(body) + struct.pack("<I", zlib.crc32(bytes(body))))


def test_filter_rejects_foreign_peer_stale_and_duplicate_sequences_and_counts_gaps():
    f = DatagramFilter(PEER, decode_measurement, lambda m: m.sequence)
    assert f.accept(encode_measurement(sample(10)), PEER, 0) is not None
    assert f.accept(encode_measurement(sample(11)), ("127.0.0.2", 50101), 0) is None       # foreign address
    assert f.accept(encode_measurement(sample(11)), ("127.0.0.1", 4242), 0) is None        # foreign port
    assert f.accept(encode_measurement(sample(10)), PEER, 0) is None                       # duplicate
    assert f.accept(encode_measurement(sample(9)), PEER, 0) is None                        # stale
    assert f.accept(b"garbage", PEER, 0) is None
    assert f.accept(encode_measurement(sample(13)), PEER, 0) is not None                   # 11, 12 lost
    assert dict(f.rejected) == {"foreign peer": 2, "stale sequence": 2, "bad layout": 1}
    assert f.accepted == 2 and f.lost == 2
    assert f.rejected_values("rejected_")["rejected_sequence_jump"] == 0                   # every kind reported
    any_port = DatagramFilter((PEER[0], 0), decode_measurement, lambda m: m.sequence)
    assert any_port.accept(encode_measurement(sample(1)), ("127.0.0.1", 4242), 0) is not None


def test_a_far_ahead_sequence_is_rejected_and_the_stream_goes_on():
    ms = 1_000_000
    f = DatagramFilter(PEER, decode_measurement, lambda m: m.sequence, period_ns=ms)
    assert sequence_window(0, ms) == 100 and sequence_window(2000 * ms, ms) == 4100
    assert f.accept(encode_measurement(sample(10)), PEER, 0) is not None
    assert f.accept(encode_measurement(sample(10 + 2**30)), PEER, 1 * ms) is None          # 2^30 ahead
    assert f.rejected["sequence jump"] == 1 and f.last_sequence == 10
    assert f.accept(encode_measurement(sample(11)), PEER, 1 * ms) is not None              # the genuine stream
    assert f.accept(encode_measurement(sample(11 + 103)), PEER, 2 * ms) is None            # window 2 x 1 + 100
    assert f.accept(encode_measurement(sample(11 + 102)), PEER, 2 * ms) is not None
    # a host that stalled 2 s sees a jump of about 2000: accepted, counted as lost samples
    assert f.accept(encode_measurement(sample(113 + 2000)), PEER, 2 * ms + 2000 * ms) is not None
    assert f.lost == 101 + 1999 and f.rejected_total == 2


def test_sequence_order_wraps_at_32_bits():
    assert sequence_newer(0, 2**32 - 1) and sequence_newer(5, 2**32 - 3)
    assert not sequence_newer(2**32 - 1, 0) and not sequence_newer(4, 4)


def test_link_monitor_times_out():
    link = LinkMonitor(timeout_ns=20_000_000)
    assert not link.up(0)
    link.heard(1_000)
    assert link.up(1_000 + 19_999_999) and not link.up(1_000 + 20_000_000)


def test_calibration_round_trip_and_zero_gain_refused():
    p = defaults(HARDWARE_PLANT_PARAMETERS, displacement_offset=[1e-5, -2e-5])
    c = calibration_from_parameters(p)
    raw = np.array([1.0, -0.5])
    assert np.allclose(c.displacement.to_si(raw), [1e-4 + 1e-5, -0.5e-4 - 2e-5])
    assert np.allclose(c.displacement.to_raw(c.displacement.to_si(raw)), raw)
    with pytest.raises(ParameterError, match="pressure_gain"):
        calibration_from_parameters(defaults(HARDWARE_PLANT_PARAMETERS, pressure_gain=[1.0, 0.0, 1.0, 1.0]))


def test_velocity_estimate_follows_a_ramp_and_uses_target_time():
    est = VelocityEstimator(corner=2000.0)
    v = None
    for k in range(50):
        v = est.update(np.array([2e-6 * k * 1e-3, -1e-6 * k * 1e-3]), k * 1_000_000)
    assert np.allclose(v, [2e-6, -1e-6], rtol=1e-6)
    # a lost sample: the step spans 2 ms, the slope stays the same
    v2 = est.update(np.array([2e-6 * 51e-3, -1e-6 * 51e-3]), 51 * 1_000_000)
    assert np.allclose(v2, [2e-6, -1e-6], rtol=1e-6)
    # first-order lag: after a velocity step the estimate rises by 1 - exp(-corner dt) per sample
    est = VelocityEstimator(corner=1000.0)
    est.update(np.zeros(2), 0)
    v = est.update(np.array([1e-6, 0.0]), 1_000_000)
    assert math.isclose(v[0], 1e-3 * (1 - math.exp(-1.0)), rel_tol=1e-12)


def test_gate_is_safe_until_armed_with_a_fresh_valid_command():
    gate = OutputGate((0.0, 10.0), 3.0, command_timeout_ns=50_000_000)
    gate.command(np.array([4.0, 4.0, 4.0, 4.0]), 0)
    v, armed, why = gate.output(1)
    assert not armed and why == "not armed" and np.all(v == 3.0)
    gate.arm()
    assert gate.output(2)[2] == "no command yet"            # a command from before arming is not used
    gate.command(np.array([4.0, 12.0, -1.0, 5.0]), 10)
    v, armed, why = gate.output(20)
    assert armed and why == "" and np.array_equal(v, [4.0, 10.0, 0.0, 5.0]) and gate.clamped == 1
    assert gate.output(10 + 50_000_001)[2] == "stale command"
    gate.command(np.array([4.0, np.nan, 4.0, 4.0]), 60_000_000)
    assert gate.output(60_000_001)[2] == "invalid command"
    gate.command(np.array([4.0, 4.0, 4.0, 4.0]), 70_000_000)
    assert gate.output(70_000_001)[1]
    assert gate.output(70_000_001, link_up=False)[2] == "link lost"
    gate.disarm()
    assert gate.output(70_000_002)[2] == "not armed"


def test_session_calibrates_and_answers_the_last_sample():
    p = defaults(HARDWARE_PLANT_PARAMETERS)
    session = TargetSession(p)
    s = session.on_datagram(encode_measurement(sample(3)), PEER, 0)
    assert s is not None
    assert np.allclose(s.state[[0, 2]], [0.25e-4, -1.5e-4]) and np.allclose(s.pressure[0], 1.5e6)
    assert math.isclose(s.load[0], 100.0) and math.isclose(s.load[1], math.atan2(0.6, 0.8))
    c = decode_command(session.command_datagram(1))
    safe = ValveModel().voltage_for_pressure(p["bias_pressure"])
    assert c.answers == 3 and not c.armed and np.allclose(c.voltage, safe)
    assert session.on_datagram(encode_measurement(sample(4)), ("10.0.0.9", 40000), 2) is None
    assert not session.check_link(3) and session.check_link(3 + 20_000_000)


def test_undefined_flag_bits_and_a_non_zero_reserved_field_are_layout_errors():
    good = encode_command(Command(sequence=1, answers=0, voltage=np.full(4, 3.0), armed=True))
    body = bytearray(good[:-4])
    body[6] |= 0x04                                             # an undefined command flag
    with pytest.raises(LayoutError, match="undefined flag bits"):
        decode_command(bytes(body) + zlib.crc32(bytes(body)).to_bytes(4, "little"))
    body = bytearray(good[:-4])
    body[48] = 1                                                # reserved, not 0
    with pytest.raises(LayoutError, match="reserved field 1"):
        decode_command(bytes(body) + zlib.crc32(bytes(body)).to_bytes(4, "little"))
    body = bytearray(encode_measurement(sample(1))[:-4])
    body[6] |= 0x80
    with pytest.raises(LayoutError, match="undefined flag bits"):
        decode_measurement(bytes(body) + zlib.crc32(bytes(body)).to_bytes(4, "little"))


def test_session_resynchronises_after_a_link_loss_and_stamps_rejections():
    session = TargetSession(defaults(HARDWARE_PLANT_PARAMETERS))
    src = PEER
    assert session.on_datagram(encode_measurement(sample(1000)), src, 0) is not None
    assert session.on_datagram(encode_measurement(sample(5)), src, 1_000_000) is None      # older: rejected
    assert session.last_reject_ns == 1_000_000
    lost_at = 1_000_000 + 20_000_000                                                      # link_timeout 20 ms
    assert session.on_datagram(encode_measurement(sample(5)), src, lost_at) is not None   # restarted target
    assert session.filter.last_sequence == 5


def test_session_forwards_only_fresh_in_order_commands_answering_samples_after_arming():
    session = TargetSession(defaults(HARDWARE_PLANT_PARAMETERS, command_timeout=0.05))
    src, ms = PEER, 1_000_000
    v = np.full(4, 4.0)

    def publish(seq: int, t: int) -> int:
        assert session.on_datagram(encode_measurement(sample(seq)), src, t) is not None
        session.note_published(t, seq, t)           # stamp = receive time, as the node does
        return t

    before = publish(1, 0)
    session.arm()
    assert not session.command(v, before, 1 * ms)                  # answers a sample from before arming
    assert session.refused["out_of_order"] == 1
    assert not session.command(v, 12345, 1 * ms)                   # no sample has that stamp
    s2, s3 = publish(2, 1 * ms), publish(3, 2 * ms)
    assert session.command(v, s3, 3 * ms)
    assert decode_command(session.command_datagram(3 * ms, s3)).armed
    assert not session.command(v, s2, 4 * ms)                      # overtaken by a newer one
    s4 = publish(4, 5 * ms)
    assert not session.command(v, s4, 5 * ms + 5 * ms + 1)         # sample received > 5 periods ago: would act late
    assert session.refused == {"unknown_sample": 1, "out_of_order": 2, "stale_sample": 1}
    # the gate ages a forwarded command with its sample: stale 50 ms after the sample, not after arrival
    s5 = publish(5, 60 * ms)
    assert session.command(v, s5, 65 * ms)                         # 5 periods old: still forwarded
    assert session.gate.output(100 * ms)[1] and session.gate.output(110 * ms + 1)[2] == "stale command"


KEY = LinkKey(bytes(range(32)))


def test_layout_2_round_trips_and_refuses_forged_or_other_key_datagrams():
    m = sample(9)
    m = RawMeasurement(m.sequence, m.target_time_ns, m.displacement, m.pressure, m.load, True, False, 11, 22)
    data = encode_measurement(m, KEY)
    assert len(data) == MEASUREMENT_SIZE_V2 == 116
    got = decode_measurement(data, KEY)
    assert (got.sequence, got.sender_nonce, got.peer_nonce) == (9, 11, 22) and np.array_equal(got.pressure, m.pressure)
    forged = bytearray(data)
    forged[30] ^= 0x01                                          # a flipped bit anywhere
    with pytest.raises(AuthenticationError, match="HMAC"):
        decode_measurement(bytes(forged), KEY)
    with pytest.raises(AuthenticationError):
        decode_measurement(data, LinkKey(b"another rig's key!"))
    with pytest.raises(LayoutError, match="expected 88"):       # a v1 endpoint does not take v2
        decode_measurement(data)
    c = Command(sequence=3, answers=9, voltage=np.full(4, 3.5), armed=True, sender_nonce=5, peer_nonce=6)
    assert decode_command(encode_command(c, KEY), KEY).voltage.tolist() == [3.5] * 4
    assert len(encode_command(c, KEY)) == COMMAND_SIZE_V2 == 84
    assert "bytes" in repr(KEY) and "\\x00" not in repr(KEY)       # the secret is never printed


def test_peer_binding_acts_only_on_this_connection():
    b = PeerBinding(own=100)
    assert b.check(7, 0, may_rebind=False) == ("handshake", False) and b.echo == 7   # first contact
    assert b.check(7, 100, may_rebind=False) == (None, True) and b.bound == 7
    assert b.check(7, 99, may_rebind=True) == ("replayed", False)       # echoes another connection of ours
    assert b.check(8, 100, may_rebind=False) == ("replayed", False)     # another peer connection, link up
    assert b.check(8, 100, may_rebind=True) == (None, True) and b.bound == 8   # a restarted peer
    assert b.check(7, 100, may_rebind=True) == ("replayed", False)      # never back to a connection seen
    assert b.check(0, 100, may_rebind=True) == ("bad layout", False)    # sender nonce 0
    assert b.check(0, 0, may_rebind=False) == ("bad layout", False) and b.echo == 8


def test_a_handshake_never_replaces_the_bound_nonce_without_rebinding():
    b = PeerBinding(own=100)
    # before the first binding the last handshake is answered (a target restarted before binding)
    assert b.check(5, 0, may_rebind=False) == ("handshake", False) and b.echo == 5
    assert b.check(6, 0, may_rebind=False) == ("handshake", False) and b.echo == 6
    assert b.check(6, 100, may_rebind=False) == (None, True) and b.bound == b.echo == 6
    # bound, link up: a recorded handshake (of this or an earlier target connection) changes nothing
    for old in (5, 6, 4):
        assert b.check(old, 0, may_rebind=False) == ("handshake while bound", False) and b.echo == 6
    # rebinding allowed: a nonce never bound here is answered; the bound one stays bound until it is replaced
    assert b.check(6, 0, may_rebind=True) == ("handshake while bound", False) and b.echo == 6
    assert b.check(9, 0, may_rebind=True) == ("handshake", False) and b.echo == 9 and b.bound == 6
    assert b.check(6, 100, may_rebind=True) == (None, False) and b.echo == 6     # the bound peer was alive
    assert b.check(9, 0, may_rebind=True) == ("handshake", False)
    assert b.check(9, 100, may_rebind=True) == (None, True) and b.bound == b.echo == 9
    assert b.check(6, 0, may_rebind=True) == ("handshake while bound", False) and b.echo == 9   # seen: never


def test_a_replayed_handshake_is_counted_and_the_session_keeps_answering_the_target(tmp_path):
    key_file = tmp_path / "rig.key"
    write_link_key(key_file)
    key = load_link_key(key_file)
    session = TargetSession(defaults(HARDWARE_PLANT_PARAMETERS, link_layout_version=2, link_key_file=str(key_file)))
    own = session.binding.own

    def meas(seq, sender, echo):
        s = sample(seq)
        return encode_measurement(RawMeasurement(seq, s.target_time_ns, s.displacement, s.pressure, s.load,
                                                 sender_nonce=sender, peer_nonce=echo), key)
    recorded = meas(1, 555, 0)                                   # the genuine target's first contact
    assert session.on_datagram(recorded, PEER, 0) is None and session.filter.handshakes == 1
    assert session.on_datagram(meas(2, 555, own), PEER, 1_000_000) is not None
    for t in range(2, 10):                                       # replayed (this connection's and an earlier one's)
        assert session.on_datagram(recorded if t % 2 else meas(1, 444, 0), PEER, t * 1_000_000) is None
        assert decode_command(session.command_datagram(t * 1_000_000), key).peer_nonce == 555
    assert session.filter.rejected["handshake while bound"] == 8 and session.filter.handshakes == 1
    assert session.on_datagram(meas(3, 555, own), PEER, 10_000_000) is not None


def test_the_session_faults_a_target_that_does_not_apply_armed_commands():
    ms = 1_000_000
    session = TargetSession(defaults(HARDWARE_PLANT_PARAMETERS, command_timeout=0.05, link_timeout=0.02))
    v = np.full(4, 4.0)

    def receive(seq: int, t: int, applying: bool) -> None:
        s = sample(seq)
        raw = RawMeasurement(seq, s.target_time_ns, s.displacement, s.pressure, s.load, target_armed=applying)
        got = session.on_datagram(encode_measurement(raw), PEER, t)
        assert got is not None and got.target_applying is applying      # each sample says what the valves held
        session.note_published(t, seq, t)

    def armed_command(t: int) -> bool:
        """A valve command answering the sample published at ``t`` arrives at once; is the datagram armed?"""
        assert session.command(v, t, t)
        return decode_command(session.command_datagram(t, t)).armed

    receive(1, 0, False)
    assert session.target_applying is False and session.target_fault(100 * ms) is None    # not armed: no fault
    session.arm()
    assert session.not_applying_ns(10 * ms) == 0                                          # nothing armed sent yet
    receive(2, 10 * ms, False)
    assert armed_command(10 * ms)                                                         # the armed run begins
    for k in range(3, 12):                                                                # every 5 ms to 55 ms
        receive(k, (k - 1) * 5 * ms, False)
        assert armed_command((k - 1) * 5 * ms)
    assert session.not_applying_ns(60 * ms) == 50 * ms and session.target_fault(60 * ms) is None   # not longer
    reason = session.target_fault(60 * ms + 1)
    assert reason is not None and "flag bit 1" in reason and "50 ms" in reason
    # a target that applies them: the time counts from its last measurement saying so
    receive(60, 61 * ms, True)
    assert session.target_fault(200 * ms) is None and session.not_applying_ns(200 * ms) == 0
    receive(61, 62 * ms, False)
    assert session.not_applying_ns(100 * ms) == 39 * ms and session.target_fault(111 * ms + 1) is not None
    # a safe command ends the armed run (the target rightly applies its safe voltages then)
    session.gate.command(None, 113 * ms)
    assert not decode_command(session.command_datagram(113 * ms)).armed
    assert session.not_applying_ns(300 * ms) == 0 and session.target_fault(300 * ms) is None
    session.gate.disarm()
    assert session.target_fault(400 * ms) is None


def test_a_v2_session_ignores_replays_from_an_earlier_connection(tmp_path):
    key_file = tmp_path / "rig.key"
    write_link_key(key_file)
    p = defaults(HARDWARE_PLANT_PARAMETERS, link_layout_version=2, link_key_file=str(key_file))
    key = load_link_key(key_file)
    src = PEER
    old = TargetSession(p)           # an earlier connection of the host, recorded by an attacker
    new = TargetSession(p)
    assert old.binding.own != new.binding.own

    def meas(seq, echo, target_nonce=555):
        s = sample(seq)
        return encode_measurement(RawMeasurement(seq, s.target_time_ns, s.displacement, s.pressure, s.load,
                                                 sender_nonce=target_nonce, peer_nonce=echo), key)
    recorded = meas(50, old.binding.own)
    assert new.on_datagram(meas(1, 0), src, 0) is None and new.filter.handshakes == 1   # first contact
    assert decode_command(new.command_datagram(1), key).peer_nonce == 555               # answers the target
    assert new.on_datagram(meas(2, new.binding.own), src, 2) is not None
    assert new.on_datagram(recorded, src, 3) is None and new.filter.rejected["replayed"] == 1
    assert new.on_datagram(encode_measurement(sample(3)), src, 4) is None                # v1: not accepted
    assert new.filter.rejected["bad layout"] == 1 and new.filter.accepted == 1


def test_the_link_key_must_be_private_and_is_named_when_wrong(tmp_path):
    key_file = tmp_path / "rig.key"
    write_link_key(key_file)
    assert len(load_link_key(key_file).secret) == 32 and key_file.stat().st_mode & 0o777 == 0o600
    key_file.chmod(0o644)
    with pytest.raises(ValueError, match="accessible to others"):
        load_link_key(key_file)
    with pytest.raises(ParameterError, match="link_key_file"):
        TargetSession(defaults(HARDWARE_PLANT_PARAMETERS, link_layout_version=2, link_key_file=str(key_file)))
    with pytest.raises(ParameterError, match="link_key_file"):
        TargetSession(defaults(HARDWARE_PLANT_PARAMETERS, link_layout_version=2))
    with pytest.raises(FileExistsError):
        write_link_key(key_file)


def test_the_endpoint_waits_at_most_its_timeout_and_reads_every_datagram_in_order_stamped():
    a = UdpEndpoint(("127.0.0.1", 0), ("127.0.0.1", 9))
    b = UdpEndpoint(("127.0.0.1", 0), a.address)
    try:
        assert a.stamp_arrivals()
        assert a.receive_stamped(0.0) is None                  # nothing waiting: at once, no exception
        t0 = time.monotonic_ns()
        assert a.receive_stamped(0.02) is None
        assert time.monotonic_ns() - t0 >= 20_000_000           # waited the timeout
        before = time.monotonic_ns()
        for payload in (b"one", b"two"):
            b.send(payload)
        first = a.receive_stamped(1.0)
        second = a.receive_stamped(0.0)
        assert first is not None and second is not None
        assert (first[0], second[0]) == (b"one", b"two") and first[1] == b.address
        assert before - 1_000_000 <= first[2] <= second[2] <= time.monotonic_ns()   # the kernel's arrival stamps
        assert a.receive_stamped(0.0) is None
    finally:
        a.close()
        b.close()


def test_one_calibration_of_every_channel_equals_each_group_on_its_own():
    rng = np.random.default_rng(5)
    for _ in range(50):
        p = defaults(HARDWARE_PLANT_PARAMETERS, **{f"{g}_{kind}": tuple(float(x) for x in rng.uniform(-1, 1, n))
                                                   for g, n in (("displacement", 2), ("pressure", 4), ("load", 2))
                                                   for kind in ("gain", "offset")})
        c = calibration_from_parameters(p)
        m = sample(3)
        m = type(m)(**{**m.__dict__, "displacement": rng.normal(size=2), "pressure": rng.normal(size=4),
                       "load": rng.normal(size=2)})
        si = c.apply(m)
        for got, group, raw in ((si.displacement, c.displacement, m.displacement),
                                (si.pressure, c.pressure, m.pressure), (si.load_force, c.load, m.load)):
            assert got.shape == raw.shape and np.array_equal(got, group.gain * raw + group.offset)
