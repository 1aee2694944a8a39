"""The UDP link to the I/O target: socket, peer filtering, sequence and link-loss checks (no ROS import).

``DatagramFilter`` decides, for every datagram that arrives, whether it is one to act
on: it must come from the configured peer, have the layout (length, magic, version,
CRC-32, or with layout version 2 the HMAC-SHA256 tag), belong to this connection
(version 2: ``PeerBinding``) and carry a sequence number newer than the last one
accepted. Everything else is counted by reason and never acted on. ``LinkMonitor`` says whether
the link is up (a sample accepted within ``timeout``). ``UdpEndpoint`` is the socket.
"""

from __future__ import annotations

import secrets
import socket
import struct
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable, Generic, TypeVar

from hb_plant.io_layout import AuthenticationError, LayoutError, sequence_gap, sequence_newer

Address = tuple[str, int]
T = TypeVar("T")

SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
"""Linux: the kernel stamps each datagram on arrival (struct timespec, CLOCK_REALTIME); Python names no constant."""
_TIMESPEC = struct.Struct("@qq")


def new_nonce() -> int:
    """A connection nonce: 64 random bits, never 0 (0 means "none yet" on the wire)."""
    return secrets.randbits(64) or 1


@dataclass
class PeerBinding:
    """Layout version 2: which connection a datagram belongs to.

    Each end draws its own nonce per connection (``own``) and puts it in every datagram
    it sends, with the peer's nonce as last seen (``echo``). A received datagram is acted
    on only if it echoes ``own`` (nothing recorded before this connection began can) and
    comes from the bound peer nonce; the binding moves to a new peer nonce (a restarted
    peer) only when the caller allows it (after a link loss or watchdog timeout), and
    never back to one seen before in this connection. A datagram echoing 0 is the peer's
    first contact: it only tells whom to answer.
    """

    own: int = field(default_factory=new_nonce)
    echo: int = 0
    bound: int | None = None
    seen: set[int] = field(default_factory=set)

    def check(self, sender: int, peer: int, may_rebind: bool) -> tuple[str | None, bool]:
        """(why it is not acted on, or None; whether the binding moved to ``sender``)."""
        if sender == 0:
            return "bad layout", False
        if peer == 0:
            self.echo = sender
            return "handshake", False
        if peer != self.own:
            return "replayed", False
        if sender == self.bound:
            return None, False
        if self.bound is None or (may_rebind and sender not in self.seen):
            self.bound = self.echo = sender
            self.seen.add(sender)
            return None, True
        return "replayed", False


@dataclass
class DatagramFilter(Generic[T]):
    """Accept only well-formed, newer datagrams from ``peer``.

    Args:
        peer: (host, port) the datagrams must come from; port 0 accepts any source port.
        decode: bytes -> datagram; raises LayoutError for a malformed one.
        sequence_of: the datagram's sequence number.
        binding: layout version 2: the connection check, with ``nonces_of`` the datagram's
            (sender, peer) nonces; None for version 1.
    """

    peer: Address
    decode: Callable[[bytes], T]
    sequence_of: Callable[[T], int]
    binding: PeerBinding | None = None
    nonces_of: Callable[[T], tuple[int, int]] | None = None
    accepted: int = 0
    handshakes: int = 0
    """v2: first-contact datagrams (echoing no nonce yet), used only to learn the peer's nonce"""
    lost: int = 0
    """samples missing between accepted ones (sequence gaps)"""
    rejected: Counter[str] = field(default_factory=Counter)
    last_reason: str = ""
    last_sequence: int | None = None
    _resync: bool = False

    def accept(self, data: bytes, source: Address) -> T | None:
        """The datagram if it is to be acted on, else None (counted, reason kept)."""
        if source[0] != self.peer[0] or (self.peer[1] and source[1] != self.peer[1]):
            self._reject("foreign peer", f"datagram from {source[0]}:{source[1]}, expected "
                                         f"{self.peer[0]}:{self.peer[1] or 'any'}")
            return None
        try:
            datagram = self.decode(data)
        except AuthenticationError as err:
            self._reject("unauthenticated", str(err))
            return None
        except LayoutError as err:
            self._reject("bad layout", str(err))
            return None
        if self.binding is not None and self.nonces_of is not None:
            kind, rebound = self.binding.check(*self.nonces_of(datagram), may_rebind=self._resync)
            if kind == "handshake":
                self.handshakes += 1
                return None
            if kind is not None:
                self._reject(kind, f"datagram of another connection (nonces {self.nonces_of(datagram)}, "
                                   f"this one {self.binding.own}, bound to {self.binding.bound})")
                return None
            if rebound:
                self.last_sequence = None
        elif self._resync:
            self.last_sequence = None
        self._resync = False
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
        """Let the next datagram resynchronise: v1, any sequence number (a restarted peer counts
        afresh); v2, a new peer nonce, whose datagrams start a new sequence."""
        self._resync = True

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


def free_udp_ports(n: int, host: str = "127.0.0.1") -> list[int]:
    """``n`` distinct UDP ports free on ``host`` now (for emulated rigs and tests side by side)."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    try:
        for s in socks:
            s.bind((host, 0))
        return [int(s.getsockname()[1]) for s in socks]
    finally:
        for s in socks:
            s.close()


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
        got = self.receive_stamped(timeout)
        return None if got is None else (got[0], got[1])

    def stamp_arrivals(self) -> bool:
        """Have the kernel stamp every datagram as it arrives (``receive_stamped``); False where refused."""
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        except OSError:
            return False
        return True

    def receive_stamped(self, timeout: float) -> tuple[bytes, Address, int] | None:
        """``receive``, with the datagram's arrival on the monotonic clock (ns): the kernel's stamp
        (``stamp_arrivals``) or, without one, the time it was read."""
        self.sock.settimeout(timeout if timeout > 0 else 0.0)
        try:
            data, ancillary, _, source = self.sock.recvmsg(2048, socket.CMSG_SPACE(_TIMESPEC.size))
        except (socket.timeout, BlockingIOError):
            return None
        except OSError:
            return None     # ICMP port unreachable from an earlier send, on Linux
        now = time.monotonic_ns()
        for level, kind, payload in ancillary:
            if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(payload) >= _TIMESPEC.size:
                sec, nsec = _TIMESPEC.unpack_from(payload)
                arrived = sec * 1_000_000_000 + nsec - (time.time_ns() - now)
                if 0 <= now - arrived < 1_000_000_000:     # a stamp from before the stamping began: not one
                    return data, source, arrived
        return data, source, now

    def close(self) -> None:
        self.sock.close()
