"""What an executor timer costs a 1 kHz loop in the same process: a loop thread that wakes every 1 ms and does
50 us of Python (the hardware plant's I/O thread, reduced), beside rclpy's EventsExecutor spinning a timer,
with no timer (the baseline), with a bound-method callback and with the same callback made by
``hb_common.timer_callback``; each timer at 5 ms and 1 ms.

    python bench/timer_cost.py [--seconds 5] [--idle held|free]   (after `source scripts/env.sh`)

The process runs as the rig's real-time processes do: under SCHED_FIFO 50 where permitted (its threads
inherit it) and with ``/dev/cpu_dma_latency`` held (``--idle``, bench/support/machine_state.py).

Prints the load average, and per row: the executor thread's CPU per timer event, and the loop's lateness
(from its deadline to the end of its work) at p50 / p99 / max with the share of cycles over 300 us, and the
ratio of its p99 to the baseline's in the same run. One process, no DDS peer: the figure is the executor's.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from hb_core.realtime import apply_thread_settings
from hb_common.node_main import make_executor
from hb_common.timer_callback import timer_callback
from rclpy.node import Node
from rclpy.task import Future

sys.path.insert(0, str(Path(__file__).resolve().parent / "support"))
from machine_state import add_idle_option, hold_for_run  # bench/ is no package: support/ on the path

PERIOD_NS = 1_000_000
WORK_NS = 50_000


class Loop:
    """A 1 kHz thread: sleep to the deadline, then WORK_NS of Python; its lateness per cycle."""

    def __init__(self) -> None:
        self.late: list[int] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        deadline = time.monotonic_ns() + PERIOD_NS
        while not self._stop.is_set():
            left = deadline - time.monotonic_ns()
            if left > 0:
                time.sleep(left / 1e9)
            end = time.monotonic_ns() + WORK_NS
            while time.monotonic_ns() < end:
                pass
            self.late.append(time.monotonic_ns() - deadline)
            deadline += PERIOD_NS

    def __enter__(self) -> Loop:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


class Ticker:
    def __init__(self) -> None:
        self.events = 0

    def tick(self) -> None:
        self.events += 1


def row(context: rclpy.context.Context, seconds: float, period: float | None, wrapped: bool) -> dict[str, float]:
    node = Node(f"timer_cost_{time.monotonic_ns()}", context=context)
    executor = make_executor(context)
    ticker = Ticker()
    if period is not None:
        node.create_timer(period, timer_callback(ticker.tick) if wrapped else ticker.tick)
    done = Future()
    node.create_timer(seconds, timer_callback(lambda: done.set_result(True)))
    executor.add_node(node)
    try:
        with Loop() as loop:
            cpu = time.thread_time_ns()
            executor.spin_until_future_complete(done, timeout_sec=seconds + 5.0)
            cpu = time.thread_time_ns() - cpu
    finally:
        executor.shutdown()
        node.destroy_node()
    late = np.array(loop.late[100:]) / 1e3        # the first 100 ms: start-up
    return {"cpu_per_event_us": cpu / 1e3 / ticker.events if ticker.events else float("nan"),
            "p50": float(np.percentile(late, 50)), "p99": float(np.percentile(late, 99)), "max": float(late.max()),
            "over_300": float(np.mean(late > 300.0))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    add_idle_option(parser)
    args = parser.parse_args()
    hold = hold_for_run(args.idle, "timer_cost")
    fifo = apply_thread_settings("bench", 50, (-1,))      # before rclpy: its threads inherit it
    print(f"load average before: {os.getloadavg()}; SCHED_FIFO 50: {'yes' if fifo.priority_applied else 'no'}; "
          f"/dev/cpu_dma_latency: {'held' if hold.held else 'free'}")
    rclpy.init()
    context = rclpy.get_default_context()
    rows = {"no timer (baseline)": (None, False)}
    for period in (0.005, 0.001):
        rows[f"{period * 1e3:g} ms timer, bound method"] = (period, False)
        rows[f"{period * 1e3:g} ms timer, timer_callback"] = (period, True)
    results = {name: row(context, args.seconds, period, wrapped) for name, (period, wrapped) in rows.items()}
    rclpy.shutdown()
    base = results["no timer (baseline)"]["p99"]
    print(f"{'row':34s} {'CPU/event us':>12s} {'late p50':>9s} {'p99':>7s} {'max':>7s} {'>300us':>8s} "
          f"{'p99 ratio':>9s}")
    for name, r in results.items():
        print(f"{name:34s} {r['cpu_per_event_us']:12.0f} {r['p50']:9.0f} {r['p99']:7.0f} {r['max']:7.0f} "
              f"{r['over_300'] * 100:7.2f}% {r['p99'] / base:9.2f}")
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
