"""The hardware plant's side of the I/O target link, without ROS or sockets (no ROS import).

``TargetSession`` turns accepted measurement datagrams into SI samples (calibration,
velocity estimate) and builds every command datagram through the ``OutputGate``, so
whatever the node is given, what leaves is checked here. It also watches the link:
``check_link`` reports the moment the link is lost, and ``target_fault`` a target that
does not apply the host's armed commands (measurement flag bit 1 clear) for longer
than ``command_timeout``.

When commands go out: while armed and forwarding, one datagram per valve command, sent
as soon as it arrives and answering the sample whose stamp it carries (so the target
sees the true loop latency); while the outputs are held safe, one safe datagram per
sample received (and once per period while the link is silent), which keeps the
target's own watchdog fed. A valve command is forwarded only if the sample it answers
was taken after activation, is newer than the one the last forwarded command answered,
and is not older than ``command_timeout`` (docs/io_target_protocol.md, "What the host
does"): a queued or late command never reaches the valves.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray

from hb_plant.calibration import calibration_from_parameters
from hb_plant.io_layout import (N_VALVES, Command, RawMeasurement, decode_measurement, encode_command,
                                sequence_newer)
from hb_plant.io_link import Address, DatagramFilter, LinkMonitor, PeerBinding
from hb_plant.link_key import link_key_from_parameters
from hb_plant.sent_commands import SentCommands
from hb_core.output_gate import OutputGate
from hb_core.rig_parameters import safe_voltage, voltage_range_from_parameters
from hb_plant.velocity_estimate import VelocityEstimator

REJECT_WARN_HOLD_NS = 1_000_000_000
"""/diagnostics stays WARN this long after the last rejected datagram (docs/io_target_protocol.md)."""


@dataclass(frozen=True)
class Sample:
    """One accepted sample in SI units."""

    sequence: int
    target_time_ns: int
    state: NDArray[np.float64]
    """[delta_x, v_x, delta_y, v_y] (m, m/s); v estimated from the displacements"""
    pressure: NDArray[np.float64]
    """P_s1..P_s4 (Pa)"""
    load: tuple[float, float]
    """(W (N), theta (rad)) from the load cell's F_x, F_y"""
    target_applying: bool = True
    """flag bit 1 of its measurement: the valves hold the host's voltages from this sample on (else the target's
    own safe ones: no armed command, a stale one, its watchdog)"""


class TargetSession:
    """Host side of the link, configured from the hardware plant's parameters ``p``.

    Raises:
        ParameterError: inconsistent parameters (voltage_min >= voltage_max, a zero gain).
    """

    def __init__(self, p: Mapping[str, Any]) -> None:
        self.calibration = calibration_from_parameters(p)
        self.gate = OutputGate(voltage_range_from_parameters(p), safe_voltage(p), round(p["command_timeout"] * 1e9),
                               N_VALVES)
        self.velocity = VelocityEstimator(p["velocity_filter_corner"])
        self.key = link_key_from_parameters(p)
        self.binding = PeerBinding() if self.key is not None else None
        key = self.key
        self.filter = DatagramFilter[RawMeasurement]((p["target_address"], p["target_source_port"]),
                                                     lambda data: decode_measurement(data, key), lambda m: m.sequence,
                                                     binding=self.binding,
                                                     nonces_of=lambda m: (m.sender_nonce, m.peer_nonce),
                                                     period_ns=round(p["control_period"] * 1e9))
        self.link = LinkMonitor(round(p["link_timeout"] * 1e9))
        self.max_sample_age_ns = round(p["max_sample_age_periods"] * p["control_period"] * 1e9)
        """a command answering a sample received longer ago than this is not forwarded: it would act late"""
        self.last_sample: Sample | None = None
        self.safe_reason = "not armed"
        self.link_losses = 0
        self._was_up = False
        self._command_sequence = 0
        self.sent = SentCommands(N_VALVES) if p["publish_held_voltage"] else None
        """the commands sent lately: what the valves hold at a sample (``SentCommands``); kept only when the
        hardware plant publishes it (``publish_held_voltage``), so no command pays for it otherwise"""
        self._sample_of_stamp: dict[int, tuple[int, int]] = {}
        """published stamp -> (sequence, steady-clock receive time) of the sample, the last 1000"""
        self._last_answered: int | None = None
        """sequence of the sample the last forwarded command answered (or the newest at arming)"""
        self.refused: dict[str, int] = {"unknown_sample": 0, "out_of_order": 0, "stale_sample": 0}
        """valve commands not forwarded, by reason"""
        self.last_reject_ns: int | None = None
        self.command_timeout_ns = round(p["command_timeout"] * 1e9)
        self.target_applying: bool | None = None
        """flag bit 1 of the last accepted measurement (None before one)"""
        self._applying_ns: int | None = None
        """arrival of the last accepted measurement with flag bit 1 set (steady clock, ns)"""
        self._armed_since_ns: int | None = None
        """when the first armed command of the current run of armed ones was built (None: the last was safe)"""
        self._lock = threading.Lock()

    def on_datagram(self, data: bytes, source: Address, now_ns: int) -> Sample | None:
        """The SI sample of an accepted datagram received at ``now_ns`` (steady clock); None if rejected."""
        if not self.link.up(now_ns):
            self.filter.restart()           # resynchronise: a restarted target counts afresh
        rejected = self.filter.rejected_total
        raw = self.filter.accept(data, source, now_ns)
        if raw is None:
            if self.filter.rejected_total != rejected:
                self.last_reject_ns = now_ns
            return None
        if not self.link.up(now_ns):
            self.velocity.reset()           # no derivative across a gap in the link
        self.link.heard(now_ns)
        with self._lock:
            self.target_applying = raw.target_armed
            if raw.target_armed:
                self._applying_ns = now_ns
        si = self.calibration.apply(raw)
        d = si.displacement
        v = self.velocity.update(d, raw.target_time_ns)
        fx, fy = si.load_force
        self.last_sample = Sample(raw.sequence, raw.target_time_ns, np.array([d[0], v[0], d[1], v[1]]),
                                  si.pressure, (math.hypot(fx, fy), math.atan2(fy, fx)), bool(raw.target_armed))
        return self.last_sample

    def check_link(self, now_ns: int) -> bool:
        """True exactly once when the link goes from up to lost."""
        up = self.link.up(now_ns)
        lost = self._was_up and not up
        self._was_up = up
        if lost:
            self.link_losses += 1
        return lost

    def not_applying_ns(self, now_ns: int) -> int:
        """How long the target has not been applying the host's voltages while armed commands go out (ns):
        from the later of the first armed command of the current run and the last measurement saying
        it applied them, to ``now_ns``; 0 while no armed command goes out or the last measurement says
        it applies them."""
        with self._lock:
            if self._armed_since_ns is None or not self.gate.armed or self.target_applying:
                return 0
            since = self._armed_since_ns if self._applying_ns is None else max(self._armed_since_ns,
                                                                                  self._applying_ns)
            return max(now_ns - since, 0)

    def target_fault(self, now_ns: int) -> str | None:
        """The fault of a target ignoring the host's armed commands at ``now_ns`` (steady clock, ns): why,
        if ``not_applying_ns`` exceeds ``command_timeout``; else None. The caller trips (safe voltages)."""
        late = self.not_applying_ns(now_ns)
        if late <= self.command_timeout_ns:
            return None
        return (f"target not applying the host's voltages for {late / 1e6:.0f} ms (measurement flag bit 1 "
                f"clear) while armed commands go out; command_timeout {self.command_timeout_ns / 1e6:g} ms")

    def note_published(self, stamp_ns: int, sequence: int, received_ns: int) -> None:
        """The sample ``sequence``, received at ``received_ns`` (steady clock), went out stamped
        ``stamp_ns``: a command with that stamp answers it."""
        with self._lock:
            self._sample_of_stamp[stamp_ns] = (sequence, received_ns)
            if len(self._sample_of_stamp) > 1000:
                self._sample_of_stamp.pop(next(iter(self._sample_of_stamp)))

    def arm(self) -> None:
        """Forward commands from now on, but only those answering samples published after this."""
        with self._lock:
            self._last_answered = self.filter.last_sequence
            self._armed_since_ns = None
            self.gate.arm()

    def command(self, voltage: NDArray[np.float64] | None, stamp_ns: int, now_ns: int) -> bool:
        """A valve command stamped ``stamp_ns`` arrived at ``now_ns``: hand it to the gate if it may be forwarded.

        An invalid command (None) goes to the gate at once (safe at once). A valid one is
        refused, and counted by reason, if no published sample has its stamp, if that sample
        is not newer than the one the last forwarded command answered (a queued or reordered
        command), or if the sample was received more than ``max_sample_age_periods`` ago (it
        came through a stalled chain: forwarded it would act late, and the target would count
        it stale). The gate's freshness clock is the sample's receive time, so a command ages
        with the sample it answers: without a forwarded one for ``command_timeout``, safe.

        Returns:
            True if the gate took the command (the caller sends it while armed).
        """
        if voltage is None:
            self.gate.command(None, now_ns)
            return True
        with self._lock:
            sample = self._sample_of_stamp.get(stamp_ns)
            if sample is None:
                reason = "unknown_sample"
            elif self._last_answered is not None and not sequence_newer(sample[0], self._last_answered):
                reason = "out_of_order"
            elif now_ns - sample[1] > self.max_sample_age_ns:
                reason = "stale_sample"
            else:
                self._last_answered = sample[0]
                self.gate.command(voltage, sample[1])
                return True
            self.refused[reason] += 1
            return False

    def command_datagram(self, now_ns: int, stamp_ns: int | None = None) -> bytes:
        """The next command datagram: gated voltages, answering the sample stamped ``stamp_ns``
        (a valve command's stamp) or, without one, the last accepted sample."""
        voltage, armed, reason = self.gate.output(now_ns, link_up=self.link.up(now_ns))
        with self._lock:
            self._command_sequence += 1
            if not armed:
                self._armed_since_ns = None
            elif self._armed_since_ns is None:
                self._armed_since_ns = now_ns
            sample = self._sample_of_stamp.get(stamp_ns) if stamp_ns is not None else None
            answers = sample[0] if sample is not None else (self.filter.last_sequence or 0)
            self.safe_reason = reason
            b = self.binding
            if self.sent is not None:
                self.sent.sending(now_ns, voltage if armed else None)
            return encode_command(Command(sequence=self._command_sequence, answers=answers, voltage=voltage,
                                          armed=armed, sender_nonce=b.own if b else 0, peer_nonce=b.echo if b else 0),
                                  self.key)

    def went_out(self, after_ns: int) -> None:
        """The datagram ``command_datagram`` last built has been sent (its ``sendto`` returned before ``after_ns``)."""
        if self.sent is not None:
            self.sent.went_out(after_ns)

    def safe_datagram(self, now_ns: int) -> bytes | None:
        """A command datagram if the gate holds the outputs safe now (else None: commands go out as they come)."""
        if self.gate.output(now_ns, link_up=self.link.up(now_ns))[1]:
            return None
        return self.command_datagram(now_ns)

    def sequence_answered(self, stamp_ns: int) -> int | None:
        """The sequence number of the published sample stamped ``stamp_ns`` (a valve command's stamp), if known."""
        with self._lock:
            sample = self._sample_of_stamp.get(stamp_ns)
        return None if sample is None else sample[0]
