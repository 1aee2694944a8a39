"""The hardware plant's side of the I/O target link, without ROS or sockets (no ROS import).

``TargetSession`` turns accepted measurement datagrams into SI samples (calibration,
velocity estimate) and builds every command datagram through the ``OutputGate``, so
whatever the node is given, what leaves is checked here. It also watches the link:
``check_link`` reports the moment the link is lost.

When commands go out: while armed and forwarding, one datagram per valve command, sent
as soon as it arrives and answering the sample whose stamp it carries (so the target
sees the true loop latency); while the outputs are held safe, one safe datagram per
sample received (and once per period while the link is silent), which keeps the
target's own watchdog fed.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray

from hb_plant.calibration import calibration_from_parameters
from hb_plant.hardware_config import safe_voltage, voltage_limits
from hb_plant.io_layout import Command, RawMeasurement, decode_measurement, encode_command
from hb_plant.io_link import Address, DatagramFilter, LinkMonitor
from hb_plant.output_gate import OutputGate
from hb_plant.velocity_estimate import VelocityEstimator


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


class TargetSession:
    """Host side of the link, configured from the hardware plant's parameters ``p``.

    Raises:
        ParameterError: inconsistent parameters (voltage_min >= voltage_max, a zero gain).
    """

    def __init__(self, p: Mapping[str, Any]) -> None:
        self.calibration = calibration_from_parameters(p)
        self.gate = OutputGate(voltage_limits(p), safe_voltage(p), round(p["command_timeout"] * 1e9))
        self.velocity = VelocityEstimator(p["velocity_filter_corner"])
        self.filter = DatagramFilter[RawMeasurement]((p["target_address"], p["target_source_port"]),
                                                     decode_measurement, lambda m: m.sequence)
        self.link = LinkMonitor(round(p["link_timeout"] * 1e9))
        self.last_sample: Sample | None = None
        self.safe_reason = "not armed"
        self.link_losses = 0
        self._was_up = False
        self._command_sequence = 0
        self._sequence_of_stamp: dict[int, int] = {}
        self._lock = threading.Lock()

    def on_datagram(self, data: bytes, source: Address, now_ns: int) -> Sample | None:
        """The SI sample of an accepted datagram received at ``now_ns`` (steady clock); None if rejected."""
        raw = self.filter.accept(data, source)
        if raw is None:
            return None
        if not self.link.up(now_ns):
            self.velocity.reset()           # no derivative across a gap in the link
        self.link.heard(now_ns)
        si = self.calibration.apply(raw)
        d = si.displacement
        v = self.velocity.update(d, raw.target_time_ns)
        fx, fy = si.load_force
        self.last_sample = Sample(raw.sequence, raw.target_time_ns, np.array([d[0], v[0], d[1], v[1]]),
                                  si.pressure, (math.hypot(fx, fy), math.atan2(fy, fx)))
        return self.last_sample

    def check_link(self, now_ns: int) -> bool:
        """True exactly once when the link goes from up to lost."""
        up = self.link.up(now_ns)
        lost = self._was_up and not up
        self._was_up = up
        if lost:
            self.link_losses += 1
        return lost

    def note_published(self, stamp_ns: int, sequence: int) -> None:
        """The sample ``sequence`` went out stamped ``stamp_ns``: a command with that stamp answers it."""
        with self._lock:
            self._sequence_of_stamp[stamp_ns] = sequence
            if len(self._sequence_of_stamp) > 1000:
                self._sequence_of_stamp.pop(next(iter(self._sequence_of_stamp)))

    def command_datagram(self, now_ns: int, stamp_ns: int | None = None) -> bytes:
        """The next command datagram: gated voltages, answering the sample stamped ``stamp_ns``
        (a valve command's stamp) or, without one, the last accepted sample."""
        voltage, armed, reason = self.gate.output(now_ns, link_up=self.link.up(now_ns))
        with self._lock:
            self._command_sequence += 1
            answers = self._sequence_of_stamp.pop(stamp_ns, None) if stamp_ns is not None else None
            if answers is None:
                answers = self.filter.last_sequence or 0
            self.safe_reason = reason
            return encode_command(Command(sequence=self._command_sequence, answers=answers, voltage=voltage,
                                          armed=armed))

    def safe_datagram(self, now_ns: int) -> bytes | None:
        """A command datagram if the gate holds the outputs safe now (else None: commands go out as they come)."""
        if self.gate.output(now_ns, link_up=self.link.up(now_ns))[1]:
            return None
        return self.command_datagram(now_ns)
