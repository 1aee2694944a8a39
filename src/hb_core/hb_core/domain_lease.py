"""A ROS domain id of this run's own: no other hbrig run on this machine holds it (no rclpy).

Each domain id has a lock file; a run holds an exclusive ``fcntl.flock`` on it for as
long as it runs. The kernel drops the lock when the holding process ends, however it
ends (exit, exception, SIGKILL), so a crashed run never keeps a domain. The lock files
live in one directory for every user of the machine (DDS ports are machine-wide), by
default ``/tmp/hbrig-domains`` (``HBRIG_DOMAIN_LOCK_DIR`` to change it).

The lock only keeps hbrig runs apart; a process that does not take it (``ros2 run`` by
hand, an older checkout) may still be on a leased domain: the experiment runner checks
the graph for that (``hb_experiments.graph_domain``).

The same lock, on ``link-<port>.lock``, keeps a run that starts and stops a hardware plant on a
link port stage after stage (commissioning) alone on that link: between two of its graphs no
node holds the port, and another run would take it there (``try_lease_link``).
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from typing import Container, Iterable

DOMAIN_IDS: tuple[int, ...] = (*range(1, 102), *range(215, 233))
"""Domain ids a run may lease: Fast DDS's valid ids on Linux (0..101, 215..232, whose ports stay below the
ephemeral range) without 0, the default every unconfigured ROS process joins."""

DEFAULT_LOCK_DIR = Path("/tmp/hbrig-domains")
LOCK_DIR_VARIABLE = "HBRIG_DOMAIN_LOCK_DIR"


class DomainsExhausted(RuntimeError):
    """Every candidate domain id is leased by another run."""


def lock_dir() -> Path:
    """The directory of the lock files: ``$HBRIG_DOMAIN_LOCK_DIR``, else ``/tmp/hbrig-domains``."""
    return Path(os.environ.get(LOCK_DIR_VARIABLE) or DEFAULT_LOCK_DIR)


class FileLease:
    """What the open, flock-ed ``path`` stands for, held; ``release`` (or the process's end) frees it."""

    def __init__(self, path: Path, fd: int) -> None:
        self.path = path
        self._fd: int | None = fd

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Give the domain back (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)      # closing the only descriptor drops the flock
            self._fd = None

    def __enter__(self) -> FileLease:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


class DomainLease(FileLease):
    """Domain ``domain_id`` held."""

    def __init__(self, domain_id: int, path: Path, fd: int) -> None:
        super().__init__(path, fd)
        self.domain_id = domain_id

    def __enter__(self) -> DomainLease:
        return self

    def __repr__(self) -> str:
        return f"DomainLease({self.domain_id}, {'held' if self.held else 'released'})"


class LinkLease(FileLease):
    """The hardware link on local UDP ``port`` held."""

    def __init__(self, port: int, path: Path, fd: int) -> None:
        super().__init__(path, fd)
        self.port = port


def _open_lock_dir(directory: Path) -> None:
    if not directory.is_dir():
        directory.mkdir(parents=True, exist_ok=True)
        try:                        # shared by every user, like /tmp itself
            directory.chmod(0o1777)
        except PermissionError:
            pass


def try_lease(domain_id: int, directory: Path | None = None) -> DomainLease | None:
    """Lease ``domain_id`` if no other process holds it; None if one does.

    Raises:
        OSError: the lock file cannot be created or opened (e.g. the directory is not writable).
    """
    directory = directory or lock_dir()
    path = directory / f"domain-{domain_id}.lock"
    fd = _try_lock(path)
    return None if fd is None else DomainLease(domain_id, path, fd)


def link_lock_path(port: int, directory: Path | None = None) -> Path:
    """The lock file of the hardware link on local UDP ``port``."""
    return (directory or lock_dir()) / f"link-{port}.lock"


def try_lease_link(port: int, directory: Path | None = None) -> LinkLease | None:
    """Hold the hardware link on local UDP ``port`` for this process if no other process holds it; None if one
    does (``holder`` says which).

    Raises:
        OSError: the lock file cannot be created or opened.
    """
    path = link_lock_path(port, directory)
    fd = _try_lock(path)
    return None if fd is None else LinkLease(port, path, fd)


def holder(path: Path) -> str:
    """Who holds the lock of ``path``, as its holder wrote it ("pid N"), or "unknown"."""
    try:
        pid = path.read_text().strip()
    except OSError:
        return "unknown"
    return f"pid {pid}" if pid.isdigit() else "unknown"


def _try_lock(path: Path) -> int | None:
    """An open descriptor of ``path`` holding its exclusive flock, this process's pid written in it; None if
    another process holds it."""
    _open_lock_dir(path.parent)
    # O_CLOEXEC (Python's default): node processes started by the holder do not inherit the lock
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            os.fchmod(fd, 0o666)    # the umask narrowed it: another user must open it too
        except PermissionError:
            pass
    except PermissionError:         # another user's file, not writable for us: a lock needs no write access
        fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    except BaseException:
        os.close(fd)
        raise
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())     # for a person looking: who holds it
    except OSError:
        pass                        # another user's file: the lock is what counts
    return fd


def lease_domain(directory: Path | None = None, candidates: Iterable[int] = DOMAIN_IDS,
                 skip: Container[int] = ()) -> DomainLease:
    """Lease the first of ``candidates`` (not in ``skip``) that no other process holds.

    Args:
        directory: where the lock files are (default ``lock_dir()``).
        candidates: domain ids to try, in order (default ``DOMAIN_IDS``).
        skip: ids not to take (e.g. ones found occupied by a process that does not lease).

    Returns:
        The lease, held until ``release()`` or the end of this process.

    Raises:
        DomainsExhausted: every candidate is held (or skipped).
        OSError: the lock files cannot be created.
    """
    directory = directory or lock_dir()
    tried = 0
    for domain_id in candidates:
        if domain_id in skip:
            continue
        tried += 1
        lease = try_lease(domain_id, directory)
        if lease is not None:
            return lease
    raise DomainsExhausted(f"no free ROS domain: all {tried} candidate ids are leased by other hbrig runs "
                           f"(lock files in {directory}); wait for one to end, or set ROS_DOMAIN_ID")
