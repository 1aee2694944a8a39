"""Scheduling hygiene of the real-time threads (no ROS import).

The ros2_control controller manager's convention: ``thread_priority`` is the SCHED_FIFO
priority of the real-time thread (here: a node's deadline loop or I/O thread, and the
executor thread that runs the topic callbacks of the hot path), ``cpu_affinity`` the CPU
cores it may run on. Both are applied where the operating system permits; where it does
not (no CAP_SYS_NICE / rtprio limit, a core that does not exist), the thread runs with
the default scheduling and the result says why, for /diagnostics.

After start-up a process calls ``freeze_garbage_collector``: every object built while
starting (nodes, message types, numpy arrays of the models) moves to the permanent
generation, so the collections the loop's short-lived objects trigger never walk them.

A real-time process (real-time threads asked for, or started under ``chrt``) also holds the
kernel's CPU wake-up latency request (``hold_wakeup_latency``: ``/dev/cpu_dma_latency``, as
cyclictest does by default) for as long as it runs: with a cpuidle driver an idle core otherwise
sleeps in a state it takes ~100 us to leave, and a loop that waits for a datagram every
millisecond pays that on every wake-up (bench/idle_wakeup.py: 0.32x of the bare round trip's
p50 with the request held here).

Work that holds the interpreter for milliseconds beside a loop in the same process (the
controller's redesign on a parameter change, every node's /diagnostics report) runs under
``interpreter_handed_over_often``:
the loop's thread then waits for the interpreter at most ``HANDOVER_INTERVAL``, not
CPython's 5 ms switch interval.
"""

from __future__ import annotations

import ctypes
import gc
import os
import struct
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

NO_AFFINITY = (-1,)
"""``cpu_affinity`` default: leave the thread on every core."""


@dataclass
class ThreadSettings:
    """What was asked for one thread, and what the operating system allowed."""

    thread: str
    priority: int = 0
    cpus: tuple[int, ...] = NO_AFFINITY
    priority_applied: bool = False
    affinity_applied: bool = False
    problems: list[str] = field(default_factory=list)

    @property
    def fallback(self) -> bool:
        """Something asked for was not applied."""
        return bool(self.problems)

    def values(self) -> dict[str, object]:
        """Key-values for /diagnostics: ``<thread>_priority``, ``<thread>_cpus``, ``<thread>_rt_fallback``."""
        prio = f"SCHED_FIFO {self.priority}" if self.priority_applied else "default"
        cpus = ",".join(map(str, self.cpus)) if self.affinity_applied else "any"
        return {f"{self.thread}_scheduling": prio, f"{self.thread}_cpus": cpus,
                f"{self.thread}_rt_fallback": "; ".join(self.problems) or "-"}


_PR_SET_NAME = 15


def name_this_thread(name: str) -> bool:
    """Give the calling thread an operating-system name (at most 15 bytes), which ``top -H``, ``ps -L``
    and ``perf sched`` show: Python's thread names stay inside Python. Best effort; False where refused."""
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_NAME, name.encode()[:15], 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def requested(p: Mapping[str, Any]) -> tuple[int, tuple[int, ...]]:
    """(thread_priority, cpu_affinity) of a node's parameter values (defaults if absent)."""
    return int(p.get("thread_priority", 0)), tuple(int(c) for c in p.get("cpu_affinity", NO_AFFINITY))


def apply_thread_settings(thread: str, priority: int, cpus: Sequence[int], *,
                          set_scheduler: Callable[[int, int, Any], None] | None = None,
                          set_affinity: Callable[[int, Iterable[int]], None] | None = None) -> ThreadSettings:
    """Give the *calling* thread SCHED_FIFO ``priority`` (0: leave it) and the cores ``cpus`` ((-1,): leave it).

    Linux applies ``sched_setscheduler(0, ...)`` and ``sched_setaffinity(0, ...)`` to the
    calling thread, and threads it starts afterwards inherit both.

    Args:
        thread: name for the report (``loop``, ``executor``, ``target``).
        priority: 1..99, or 0 for the default scheduling.
        cpus: core numbers, or (-1,) for no pinning.
        set_scheduler, set_affinity: the system calls (replaceable in tests).

    Returns:
        What was applied; ``problems`` names what was refused and why.
    """
    set_scheduler = set_scheduler or getattr(os, "sched_setscheduler", None)
    set_affinity = set_affinity or getattr(os, "sched_setaffinity", None)
    result = ThreadSettings(thread, int(priority), tuple(int(c) for c in cpus))
    if priority > 0:
        try:
            if set_scheduler is None:
                raise OSError("sched_setscheduler is not available on this system")
            set_scheduler(0, os.SCHED_FIFO if hasattr(os, "SCHED_FIFO") else 1, os.sched_param(priority))
            result.priority_applied = True
        except (OSError, ValueError) as err:
            result.problems.append(f"thread_priority {priority} not applied ({err}; needs CAP_SYS_NICE or an "
                                   f"rtprio limit, e.g. /etc/security/limits.conf '@realtime - rtprio 99')")
    if tuple(cpus) != NO_AFFINITY:
        try:
            if set_affinity is None:
                raise OSError("sched_setaffinity is not available on this system")
            set_affinity(0, set(result.cpus))
            result.affinity_applied = True
        except (OSError, ValueError) as err:
            result.problems.append(f"cpu_affinity {list(result.cpus)} not applied ({err})")
    return result


CPU_DMA_LATENCY = "/dev/cpu_dma_latency"
"""The kernel's PM QoS device: while a file on it is open with a value written, no core enters an idle state
whose exit latency exceeds the smallest value asked for (Documentation/power/pm_qos_interface.rst)."""


@dataclass
class WakeupLatencyHold:
    """What a process asked of the CPU wake-up latency, and whether the kernel holds it."""

    latency: float
    """s asked for; negative: nothing asked"""
    held: bool = False
    problems: list[str] = field(default_factory=list)
    fd: int | None = None
    """the open request (closing it, or the process ending, releases it)"""

    @property
    def fallback(self) -> bool:
        """Something asked for was not applied."""
        return bool(self.problems)

    def values(self) -> dict[str, object]:
        """Key-values for /diagnostics: ``cpu_wakeup_latency``, ``cpu_wakeup_rt_fallback``."""
        held = f"held at {round(self.latency * 1e6)} us" if self.held else "not held"
        return {"cpu_wakeup_latency": held, "cpu_wakeup_rt_fallback": "; ".join(self.problems) or "-"}

    def release(self) -> None:
        """Close the request (the kernel then forgets it)."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd, self.held = None, False


def hold_wakeup_latency(latency: float, device: str = CPU_DMA_LATENCY) -> WakeupLatencyHold:
    """Ask the kernel that no core take longer than ``latency`` (s; 0: no idle state deeper than polling) to wake,
    for as long as this process runs (negative: ask nothing). Where refused (not root, no such device) the
    result says why; nothing else changes."""
    result = WakeupLatencyHold(float(latency))
    if latency < 0:
        return result
    try:
        fd = os.open(device, os.O_WRONLY)
    except OSError as err:
        result.problems.append(f"cpu_wakeup_latency {latency:g} s not held ({device}: {err.strerror}; "
                               f"needs root or write access to it)")
        return result
    try:
        os.write(fd, struct.pack("i", round(latency * 1e6)))      # the device takes a binary s32 of us
    except OSError as err:
        os.close(fd)
        result.problems.append(f"cpu_wakeup_latency {latency:g} s not held ({device}: {err.strerror})")
        return result
    result.fd, result.held = fd, True
    return result


def runs_real_time() -> bool:
    """The calling thread is under a real-time policy (SCHED_FIFO or SCHED_RR: started under ``chrt``, or set)."""
    policy = getattr(os, "sched_getscheduler", None)
    return policy is not None and policy(0) in (getattr(os, "SCHED_FIFO", 1), getattr(os, "SCHED_RR", 2))


def freeze_garbage_collector() -> None:
    """Collect once, then move every surviving object to the permanent generation (``gc.freeze``)."""
    gc.collect()
    gc.freeze()


HANDOVER_INTERVAL = 1e-4
"""s a thread waiting for the interpreter waits before the holder must hand it over, inside
``interpreter_handed_over_often`` (CPython's default switch interval is 5 ms: 5 samples at 1 kHz)"""


@contextmanager
def interpreter_handed_over_often(interval: float = HANDOVER_INTERVAL) -> Iterator[None]:
    """Within: the interpreter's switch interval is ``interval`` (s), the previous one restored after."""
    previous = sys.getswitchinterval()
    sys.setswitchinterval(interval)
    try:
        yield
    finally:
        sys.setswitchinterval(previous)
