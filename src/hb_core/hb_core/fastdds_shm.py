"""Fast DDS shared-memory files left by processes that died (no ROS import).

Each Fast DDS participant on Linux opens a shared-memory segment in /dev/shm (``fastdds_<16 hex>``) and
ports (``fastdds_port<n>``), each with a lock file (``_el`` or ``_sl``) that it holds with ``flock`` while it
lives. A process killed (SIGKILL, a crash, a runner's kill after a teardown that hung) leaves its files
behind, unlocked: zombies. Measured here (docs/realtime.md, "Zombie shared-memory files"): with 300 of them
the three-process rig under ``chrt`` answered 77 to 78 % of its cycles within the period, against 98.6 %
with none, and once a service request could not be sent at all.

``fastdds shm clean`` (Fast DDS's own tool) removes them, but on a pip-only machine it stops at an
import of ``psutil``, which the wheels do not bring. This is the same check: a lock file that can be
locked exclusively belongs to no live process. A file younger than ``min_age_s`` is left alone, so a
participant of another graph that is starting at that moment (its files created, the lock not yet taken)
is never touched.
"""

from __future__ import annotations

import fcntl
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path

SHM_DIR = Path("/dev/shm")
SEGMENT_LOCK = re.compile(r"^fastdds_[0-9a-z]{16}(_el|_sl)$")
PORT_LOCK = re.compile(r"^fastdds_port\d{1,5}(_el|_sl)$")
MIN_AGE_S = 10.0
"""a lock file younger than this is never taken for a zombie's (s)"""


@dataclass(frozen=True)
class ShmCleaning:
    """What ``remove_zombies`` found."""

    zombie_segments: int
    zombie_ports: int
    kept: int
    """segments and ports left: a live process holds the lock, or the lock file is younger than ``min_age_s``"""

    def summary(self) -> str:
        return (f"removed {self.zombie_segments} zombie Fast DDS shared-memory segments and {self.zombie_ports} "
                f"ports (files of processes that died; {self.kept} kept: held, or too young to tell)")


def _held(lock_file: Path) -> bool:
    """Whether a live process holds ``lock_file`` (an exclusive flock of ours would block)."""
    try:
        with open(lock_file, "ab") as f:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(f, fcntl.LOCK_UN)
    except OSError:
        return True
    return False


def _remove(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass        # gone meanwhile, or not ours to remove


def remove_zombies(shm_dir: Path = SHM_DIR, min_age_s: float = MIN_AGE_S) -> ShmCleaning:
    """Remove the Fast DDS files in ``shm_dir`` whose lock no live process holds and that are older than
    ``min_age_s``: a segment with its lock file; a port with its lock file and its mutex (``sem.<port>_mutex``)."""
    try:
        names = os.listdir(shm_dir)
    except OSError:
        return ShmCleaning(0, 0, 0)
    now = time.time()
    segments = ports = kept = 0
    for name in names:
        segment = SEGMENT_LOCK.match(name)
        if not segment and not PORT_LOCK.match(name):
            continue
        lock = shm_dir / name
        try:
            young = now - lock.stat().st_mtime < min_age_s
        except OSError:
            continue        # removed meanwhile
        if young or _held(lock):
            kept += 1
            continue
        data = shm_dir / name[:-3]
        _remove(data)
        _remove(lock)
        if segment:
            segments += 1
        else:
            _remove(shm_dir / f"sem.{name[:-3]}_mutex")
            ports += 1
    return ShmCleaning(segments, ports, kept)
