"""The UDP link to the I/O target: socket, peer filtering, sequence and link-loss checks (no ROS import).

``DatagramFilter`` decides, for every datagram that arrives, whether it is one to act
on: it must come from the configured peer, have the layout (length, magic, version,
CRC-32, or with layout version 2 the HMAC-SHA256 tag), belong to this connection
(version 2: ``PeerBinding``) and carry a sequence number newer than the last one
accepted but not further ahead than ``sequence_window`` allows. Everything else is
counted by reason (``REJECT_KINDS``) and never acted on. ``LinkMonitor`` says whether
the link is up (a sample accepted within ``timeout``). ``UdpEndpoint`` is the socket.
The order of the checks is docs/io_target_protocol.md's "Checks on receipt".
"""

from __future__ import annotations

import secrets
import select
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


REJECT_KINDS = ("foreign peer", "bad layout", "unauthenticated", "replayed", "handshake while bound",
                "stale sequence", "sequence jump")
"""Why a datagram is not acted on; each is reported as ``rejected_<kind with _>`` (docs/io_target_protocol.md)."""

SEQUENCE_WINDOW_MARGIN = 100
"""sequence numbers a datagram may be ahead of the last accepted one beyond twice the elapsed periods"""


def sequence_window(elapsed_ns: int, period_ns: int) -> int:
    """How far ahead of the last accepted sequence number the next may be: 2 elapsed / T + 100.

    Args:
        elapsed_ns: time since the last accepted datagram arrived (ns, >= 0).
        period_ns: the peer's nominal period T between sequence numbers (ns, > 0).

    Returns:
        The largest acceptable gap (1 = the next number). Twice the elapsed periods allows a
        host or target that stalled (2 s stalled: a gap of about 2000) and a clock off by a
        factor of two; the margin covers a backlog read at once.
    """
    return 2 * max(elapsed_ns, 0) // period_ns + SEQUENCE_WINDOW_MARGIN


def new_nonce() -> int:
    """A connection nonce: 64 random bits, never 0 (0 means "none yet" on the wire)."""
    return secrets.randbits(64) or 1


@dataclass
class PeerBinding:
    """Layout version 2: which connection a datagram belongs to (docs/io_target_protocol.md).

    Each end draws its own nonce per connection (``own``) and puts it in every datagram
    it sends, with ``echo`` as peer nonce. A received datagram is acted on only if it
    echoes ``own`` (nothing recorded before this connection began can) and comes from the
    bound peer nonce; the binding moves to a new peer nonce (a restarted peer) only when
    the caller allows it (``may_rebind``: after a link loss or watchdog timeout), and never
    back to one bound before in this connection (``seen``). A datagram echoing 0 is a
    handshake (the peer's first contact): it only tells whom to answer, and only while
    nothing is bound or rebinding is allowed, and never for a nonce in ``seen``: a recorded
    handshake replayed while bound changes nothing. ``echo`` is the sender nonce of the
    last handshake taken or datagram acted on, whichever came later (0 before either).
    """

    own: int = field(default_factory=new_nonce)
    echo: int = 0
    bound: int | None = None
    seen: set[int] = field(default_factory=set)
    """every peer nonce bound in this connection"""

    def check(self, sender: int, peer: int, may_rebind: bool) -> tuple[str | None, bool]:
        """Classify a datagram carrying (``sender``, ``peer``) nonces.

        Returns:
            (why it is not acted on: "bad layout" (sender nonce 0), "handshake" (taken: ``echo``
            is now ``sender``), "handshake while bound", "replayed"; or None to go on to the
            sequence check; whether the binding moved to ``sender``, so its sequence starts afresh).
        """
        if sender == 0:
            return "bad layout", False
        if peer == 0:
            if sender in self.seen or (self.bound is not None and not may_rebind):
                return "handshake while bound", False
            self.echo = sender
            return "handshake", False
        if peer != self.own:
            return "replayed", False
        if sender == self.bound:
            self.echo = sender      # undoes a handshake taken while rebinding was allowed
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
        period_ns: the peer's period between sequence numbers (ns): a datagram further ahead of
            the last accepted than ``sequence_window`` is rejected as "sequence jump" and leaves
            ``last_sequence`` where it was; None: no window.
    """

    peer: Address
    decode: Callable[[bytes], T]
    sequence_of: Callable[[T], int]
    binding: PeerBinding | None = None
    nonces_of: Callable[[T], tuple[int, int]] | None = None
    period_ns: int | None = None
    accepted: int = 0
    handshakes: int = 0
    """v2: first-contact datagrams (echoing no nonce yet), used only to learn the peer's nonce"""
    lost: int = 0
    """samples missing between accepted ones (sequence gaps)"""
    rejected: Counter[str] = field(default_factory=Counter)
    last_reason: str = ""
    last_sequence: int | None = None
    last_accepted_ns: int | None = None
    """arrival of the last accepted datagram (the caller's clock, ns)"""
    _resync: bool = False

    def accept(self, data: bytes, source: Address, now_ns: int) -> T | None:
        """The datagram ``data`` from ``source``, arrived at ``now_ns`` (steady clock, ns), if it is to
        be acted on, else None (counted by reason, the reason in words kept in ``last_reason``)."""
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
                sender, peer = self.nonces_of(datagram)
                why = {"bad layout": "sender nonce 0",
                       "handshake while bound": f"handshake from nonce {sender} while bound to "
                                                f"{self.binding.bound}: ignored, still answering {self.binding.echo}"}
                self._reject(kind, why.get(kind, f"datagram of another connection (nonces {sender}, {peer}; "
                                                 f"this one {self.binding.own}, bound to {self.binding.bound})"))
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
            gap = sequence_gap(seq, self.last_sequence)
            if self.period_ns is not None and self.last_accepted_ns is not None:
                window = sequence_window(now_ns - self.last_accepted_ns, self.period_ns)
                if gap > window:
                    self._reject("sequence jump", f"sequence {seq} is {gap} ahead of {self.last_sequence}, "
                                                  f"more than the {window} the time since it allows")
                    return None
            self.lost += gap - 1
        self.last_sequence = seq
        self.last_accepted_ns = now_ns
        self.accepted += 1
        return datagram

    def restart(self) -> None:
        """Let the next datagram resynchronise: v1, any sequence number (a restarted peer counts
        afresh); v2, a new peer nonce, whose datagrams start a new sequence."""
        self._resync = True

    def _reject(self, kind: str, reason: str) -> None:
        self.rejected[kind] += 1
        self.last_reason = reason

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def rejected_values(self, prefix: str) -> dict[str, int]:
        """Every reason of ``REJECT_KINDS`` as ``prefix + kind`` (spaces as _) -> count, 0 included."""
        return {prefix + k.replace(" ", "_"): self.rejected[k] for k in REJECT_KINDS}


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

    The socket is non-blocking from the start and a wait is a ``poll`` on it: a receive then makes no
    ``settimeout`` system call (an ``ioctl`` each, letting go of the interpreter lock), and finding nothing
    waiting is an empty ``poll``, not a failed ``recvmsg`` raising ``BlockingIOError`` (0.75 against 2.8 us
    back to back; the I/O thread looks once a cycle, on the command's path).

    Args:
        local: (host, port) to bind; port 0 picks a free one (see ``address``).
        peer: where ``send`` goes.
    """

    def __init__(self, local: Address, peer: Address) -> None:
        self.peer = peer
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(local)
        self.sock.setblocking(False)
        self._poll = select.poll()
        self._poll.register(self.sock, select.POLLIN)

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
        if not self._poll.poll(timeout * 1e3 if timeout > 0 else 0):    # ms, rounded up
            return None
        try:
            data, ancillary, _, source = self.sock.recvmsg(2048, socket.CMSG_SPACE(_TIMESPEC.size))
        except BlockingIOError:
            return None     # readable, yet nothing to read (a datagram with a bad checksum, dropped)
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
