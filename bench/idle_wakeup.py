"""What waking from idle costs a 1 kHz loop on this machine: a bare UDP round trip between two processes, one
every 0.8 ms (the loop's cadence: each end sleeps between datagrams), with the cores free to idle, with
``/dev/cpu_dma_latency`` held at 0 (the kernel's PM QoS request: no idle state with an exit latency above
0 us, as cyclictest asks by default), and with one core kept busy by a spinning process.

    python bench/idle_wakeup.py [--rounds 3000]   (after `source scripts/env.sh`)

No project code on the measured path (the request is held by ``hb_core.realtime.hold_wakeup_latency``):
the figure is the machine's. Prints the load average, each row's p50 and p99 (us) and their
ratios to the idle row, run after run in one process (the echo process is stopped by its pid at the end).
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from typing import Iterator

import numpy as np
from hb_core.realtime import hold_wakeup_latency

GAP_S = 0.0008
"""s between round trips: a 1 kHz loop's idle time between a command and the next sample"""


def echo(port: int) -> None:
    """Send every datagram back until one says b"q"."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    while True:
        data, peer = s.recvfrom(64)
        if data == b"q":
            return
        s.sendto(data, peer)


def round_trips(sock: socket.socket, port: int, rounds: int) -> tuple[float, float]:
    """(p50, p99) of ``rounds`` round trips (us), ``GAP_S`` apart."""
    out = np.empty(rounds)
    for k in range(rounds):
        time.sleep(GAP_S)
        t = time.perf_counter_ns()
        sock.sendto(b"x", ("127.0.0.1", port))
        sock.recvfrom(64)
        out[k] = (time.perf_counter_ns() - t) / 1e3
    return float(np.percentile(out, 50)), float(np.percentile(out, 99))


@contextmanager
def busy_core() -> Iterator[None]:
    spin = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        yield
    finally:
        spin.kill()
        spin.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3000)
    parser.add_argument("--port", type=int, default=47111)
    parser.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.echo:
        echo(args.port)
        return 0
    print(f"load average before: {os.getloadavg()}")
    partner = subprocess.Popen([sys.executable, __file__, "--echo", "--port", str(args.port)])
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(5.0)
    rows: dict[str, tuple[float, float]] = {}
    try:
        time.sleep(0.5)         # the echo process binds its port
        rows["cores free to idle"] = round_trips(sock, args.port, args.rounds)
        hold = hold_wakeup_latency(0.0)       # where refused (not root), the row is left out
        try:
            if hold.held:
                rows["/dev/cpu_dma_latency held at 0"] = round_trips(sock, args.port, args.rounds)
        finally:
            hold.release()
        with busy_core():
            rows["one core kept busy"] = round_trips(sock, args.port, args.rounds)
        rows["cores free to idle, again"] = round_trips(sock, args.port, args.rounds)
    finally:
        sock.sendto(b"q", ("127.0.0.1", args.port))
        try:
            partner.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            partner.kill()
            partner.wait()
    base = rows["cores free to idle"]
    print(f"{'row':34s} {'p50 us':>8s} {'p99 us':>8s} {'p50 ratio':>10s} {'p99 ratio':>10s}")
    for name, (p50, p99) in rows.items():
        print(f"{name:34s} {p50:8.0f} {p99:8.0f} {p50 / base[0]:10.2f} {p99 / base[1]:10.2f}")
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
