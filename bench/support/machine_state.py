"""The machine state a timing benchmark runs in, the same for its baselines and the project's rows.

``--idle held`` (the default) holds ``/dev/cpu_dma_latency`` at 0 for the whole run, as the project's
real-time processes do themselves (``cpu_wakeup_latency``) and cyclictest does: then a baseline with no
project code wakes as fast as a row whose process holds the request. ``--idle free`` leaves the cores
free to idle (the processes under ``chrt`` still hold it while they run).

Either way the run starts without the zombie Fast DDS shared-memory files of processes that died
(``hb_core.fastdds_shm``): the rig's processes remove them as they start, and the baselines, which are
no project code, would otherwise pay for them alone (docs/realtime.md, "Zombie shared-memory files").
"""

from __future__ import annotations

import argparse
import sys

from hb_core.fastdds_shm import remove_zombies
from hb_core.realtime import WakeupLatencyHold, hold_wakeup_latency


def add_idle_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--idle", choices=("held", "free"), default="held",
                        help="held: /dev/cpu_dma_latency at 0 for the whole run; free: the cores may idle")


def hold_for_run(idle: str, bench: str) -> WakeupLatencyHold:
    """Hold the request for as long as the benchmark's process runs (``idle`` "held"); exit naming the reason
    where the kernel refuses. Zombie shared-memory files are removed first, and said so."""
    cleaning = remove_zombies()
    if cleaning.zombie_segments or cleaning.zombie_ports:
        print(f"{bench}: {cleaning.summary()}", flush=True)
    hold = hold_wakeup_latency(0.0 if idle == "held" else -1.0)
    if hold.fallback:
        sys.exit(f"{bench}: {hold.problems[0]} (or --idle free)")
    return hold
