"""The UDP link to the I/O target: socket, peer filtering, sequence and link-loss checks (no ROS import).

``DatagramFilter`` decides, for every datagram that arrives, whether it is a sample to
act on: it must come from the configured peer, have the measurement layout (length,
magic, version, CRC-32) and a sequence number newer than the last one accepted.
Everything else is counted by reason and never acted on. ``LinkMonitor`` says whether
the link is up (a sample accepted within ``timeout``). ``UdpEndpoint`` is the socket.
"""

from __future__ import annotations

import socket
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable, Generic, TypeVar

from hb_plant.io_layout import LayoutError, sequence_gap, sequence_newer

Address = tuple[str, int]
T = TypeVar("T")


@dataclass
class DatagramFilter(Generic[T]):
    """Accept only well-formed, newer datagrams from ``peer``.

    Args:
        peer: (host, port) the datagrams must come from; port 0 accepts any source port.
        decode: bytes -> datagram; raises LayoutError for a malformed one.
        sequence_of: the datagram's sequence number.
    """

    peer: Address
    decode: Callable[[bytes], T]
    sequence_of: Callable[[T], int]
    accepted: int = 0
    lost: int = 0
    """samples missing between accepted ones (sequence gaps)"""
    rejected: Counter[str] = field(default_factory=Counter)
    last_reason: str = ""
    last_sequence: int | None = None

    def accept(self, data: bytes, source: Address) -> T | None:
        """The datagram if it is to be acted on, else None (counted, reason kept)."""
        if source[0] != self.peer[0] or (self.peer[1] and source[1] != self.peer[1]):
            self._reject("foreign peer", f"datagram from {source[0]}:{source[1]}, expected "
                                         f"{self.peer[0]}:{self.peer[1] or 'any'}")
            return None
        try:
            datagram = self.decode(data)
        except LayoutError as err:
            self._reject("bad layout", str(err))
            return None
        seq = self.sequence_of(datagram)
        if self.last_sequence is not None and not sequence_newer(seq, self.last_sequence):
            self._reject("stale sequence", f"sequence {seq} is not newer than {self.last_sequence}")
            return None
        if self.last_sequence is not None:
            self.lost += sequence_gap(seq, self.last_sequence) - 1
        self.last_sequence = seq
        self.accepted += 1
        return datagram

    def restart(self) -> None:
        """Accept any sequence number next (a target that restarted counts from 0 again)."""
        self.last_sequence = None

    def _reject(self, kind: str, reason: str) -> None:
        self.rejected[kind] += 1
        self.last_reason = reason
        return

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


@dataclass
class LinkMonitor:
    """The link is up while a sample was accepted less than ``timeout_ns`` ago (steady clock)."""

    timeout_ns: int
    last_ns: int | None = None

    def heard(self, now_ns: int) -> None:
        self.last_ns = now_ns

    def up(self, now_ns: int) -> bool:
        return self.last_ns is not None and now_ns - self.last_ns < self.timeout_ns

    def silence_ns(self, now_ns: int) -> int | None:
        return None if self.last_ns is None else now_ns - self.last_ns


class UdpEndpoint:
    """A bound UDP socket with a receive timeout.

    Args:
        local: (host, port) to bind; port 0 picks a free one (see ``address``).
        peer: where ``send`` goes.
    """

    def __init__(self, local: Address, peer: Address) -> None:
        self.peer = peer
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(local)

    @property
    def address(self) -> Address:
        host, port = self.sock.getsockname()
        return str(host), int(port)

    def send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.peer)
        except OSError:
            pass    # no route / peer port closed (ICMP): the link monitor sees the loss

    def receive(self, timeout: float) -> tuple[bytes, Address] | None:
        """One datagram, or None after ``timeout`` seconds (0: do not wait)."""
        self.sock.settimeout(timeout if timeout > 0 else 0.0)
        try:
            data, source = self.sock.recvfrom(2048)
        except (socket.timeout, BlockingIOError):
            return None
        except OSError:
            return None     # ICMP port unreachable from an earlier send, on Linux
        return data, source

    def close(self) -> None:
        self.sock.close()
