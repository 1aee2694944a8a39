"""The bare UDP round trip: what the hardware path's loop can get on this machine with no project code.

    python bench/support/udp_baseline.py [--duration 60] [--work-us 0]   (after `source scripts/env.sh`)

Two Python processes under ``chrt -f 50`` on loopback, no rclpy: a "target" that at every
1 ms deadline (absolute, ``time.sleep``, like ``rig_emulator``) sends a numbered 96-byte
datagram, and a "host" that blocks in ``recv``, spins ``--work-us`` of pure Python (0: an
echo; the hardware path's host side takes about 250 us at the median) and sends the number
back. The target times each answer from the datagram out to the kernel's arrival stamp
(``SO_TIMESTAMPNS``), as the emulated target does; ``--target-work-us`` has the target spin
that long after each send, as the emulator steps its rig. bench/realtime_loop.py prints these rows
beside the hardware path's: the share within the period a loop of two processes gets here.
"""

from __future__ import annotations

import argparse
import json
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ring_baseline import figures, stop_all  # bench/support is no package

PERIOD_NS = 1_000_000
HOST_WORK_US = 250.0
"""The host work of the baseline the hardware path is held against (issue 26): about the hardware path's host
side at the median when it was chosen (bench/realtime_loop.py, bench/hop_budget.py)."""
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)     # Linux; Python names it from 3.13 on
SIZE = 96


def _spin(ns: int) -> None:
    end = time.perf_counter_ns() + ns
    while time.perf_counter_ns() < end:
        pass


def _target(port: int, host_port: int, duration: float, out: Path, work_us: float) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    sock.setblocking(False)
    sent: dict[int, int] = {}
    latency: list[int] = []
    padding = bytes(SIZE - 8)
    k = missed = 0
    while True:     # the host may start later: send until it answers once
        sock.sendto(struct.pack("<q", -1) + padding, ("127.0.0.1", host_port))
        time.sleep(0.01)
        try:
            sock.recv(SIZE)
            break
        except BlockingIOError:
            pass
    t0 = deadline = time.monotonic_ns()
    while time.monotonic_ns() - t0 < duration * 1e9:
        while True:     # the answers that arrived while the loop slept, each with its kernel stamp
            try:
                data, anc, _, _ = sock.recvmsg(SIZE, 64)
            except BlockingIOError:
                break
            (seq,) = struct.unpack_from("<q", data)
            sec, nsec = struct.unpack("<qq", anc[0][2]) if anc else divmod(time.time_ns(), 10**9)
            if (t := sent.pop(seq, None)) is not None:
                latency.append(sec * 10**9 + nsec - t)
        if len(sent) > 1000:
            sent.pop(next(iter(sent)))
        sent[k] = time.time_ns()        # the kernel's stamps are CLOCK_REALTIME
        sock.sendto(struct.pack("<q", k) + padding, ("127.0.0.1", host_port))
        _spin(round(work_us * 1e3))     # the target's own step, after the send (as rig_emulator's)
        k += 1
        deadline += PERIOD_NS
        now = time.monotonic_ns()
        if now - deadline >= PERIOD_NS:     # a whole period late: count the skipped deadlines, do not burst
            skipped = (now - deadline) // PERIOD_NS
            missed += skipped
            deadline += skipped * PERIOD_NS
        if deadline > now:
            time.sleep((deadline - now) / 1e9)
    sock.sendto(struct.pack("<q", -2), ("127.0.0.1", host_port))     # the host's stop
    out.write_text(json.dumps({"cycles": k, "missed_deadlines": int(missed), "latency_ns": latency}))


def _host(port: int, target_port: int, work_us: float) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    while True:
        data = sock.recv(SIZE)
        if struct.unpack_from("<q", data)[0] == -2:
            return
        _spin(round(work_us * 1e3))
        sock.sendto(data[:8], ("127.0.0.1", target_port))


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_udp(duration: float, work_us: float = 0.0, target_work_us: float = 0.0,
            prefix: tuple[str, ...] = ("chrt", "-f", "50")) -> dict[str, float]:
    """One round-trip run: p50/p99/max (us), share answered within the period, the target loop's missed deadlines."""
    target_port, host_port = _free_port(), _free_port()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "udp.json"
        me = [*prefix, sys.executable, str(Path(__file__).resolve())]
        roles = ["host", "target"]
        procs = [subprocess.Popen([*me, "--role", "host", "--port", str(host_port), "--peer", str(target_port),
                                   "--work-us", str(work_us)], stdin=subprocess.DEVNULL),
                 subprocess.Popen([*me, "--role", "target", "--port", str(target_port), "--peer", str(host_port),
                                   "--duration", str(duration), "--out", str(out), "--target-work-us",
                                   str(target_work_us)], stdin=subprocess.DEVNULL)]
        try:
            procs[1].wait(timeout=duration + 60)
            procs[0].wait(timeout=10)
        finally:
            stop_all(procs, roles)
        return figures(json.loads(out.read_text()), PERIOD_NS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of the run")
    parser.add_argument("--work-us", type=float, default=0.0, help="pure-Python work of the host per datagram (us)")
    parser.add_argument("--target-work-us", type=float, default=0.0,
                        help="pure-Python work of the target per cycle, after its send (us)")
    parser.add_argument("--role", choices=("host", "target"), help=argparse.SUPPRESS)
    parser.add_argument("--port", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--peer", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role == "target":
        _target(args.port, args.peer, args.duration, args.out, args.target_work_us)
    elif args.role == "host":
        _host(args.port, args.peer, args.work_us)
    else:
        f = run_udp(args.duration, args.work_us, args.target_work_us)
        print(f"bare UDP round trip, host work {args.work_us:g} us, target {args.target_work_us:g} us: "
              f"p50 {f['p50_us']:.0f} us, p99 {f['p99_us']:.0f} us, max {f['max_us']:.0f} us, "
              f"{100 * f['on_time']:.2f} % within 1 ms, {f['missed']} missed")


if __name__ == "__main__":
    main()
